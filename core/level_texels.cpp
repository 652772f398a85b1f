#include "core/level_texels.h"

#include <tbb/enumerable_thread_specific.h>

#include <algorithm>
#include <atomic>
#include <bit>
#include <climits>
#include <unordered_set>

namespace softcam {

namespace {
constexpr float kBlack[4] = {0, 0, 0, 0};

/// Every TileRecorder gets a process-unique id, so that a thread's memo of the last tile it
/// recorded can never be mistaken for another object's (addresses are reused).
std::atomic<uint64_t> nextMemoOwner{1};

/// A thread's last hashed record per level (levels too large for a bitmap): neighbouring fetches
/// nearly always hit the same tile, and this skips the hash insert for them. One per level,
/// because trilinear sampling alternates between two levels pixel by pixel (a single memo missed
/// every time). Only a cache: the result is the same with or without it.
struct LastTile {
    uint64_t owner = 0;
    TileKey key;
    const void* value = nullptr;
};
constexpr int kMemoLevels = 32;  // levels beyond share the last slot (pyramids have at most 31)
struct LastTiles {
    LastTile level[kMemoLevels];
    LastTile& For(int l) { return level[l >= 0 && l < kMemoLevels ? l : kMemoLevels - 1]; }
};
thread_local LastTiles lastRecorded;
}  // namespace

TileAxes::TileAxes(const PyramidInfo& info)
    : tileWidth(std::max(1, info.tileWidth)),
      tileHeight(std::max(1, info.tileHeight)),
      divideX(tileWidth),
      divideY(tileHeight) {
    if (std::has_single_bit(unsigned(tileWidth))) shiftX = std::countr_zero(unsigned(tileWidth));
    if (std::has_single_bit(unsigned(tileHeight))) shiftY = std::countr_zero(unsigned(tileHeight));
}

TileSetTexels::TileSetTexels(const PyramidInfo& info, TileMap tiles)
    : info_(info), axes_(info), tiles_(std::move(tiles)), grids_(size_t(std::max(0, info.LevelCount()))) {
    // Each level's bounding box of keys, then its cells.
    struct Box {
        int x0 = INT32_MAX, y0 = INT32_MAX, x1 = INT32_MIN, y1 = INT32_MIN;
    };
    std::vector<Box> boxes(grids_.size());
    for (const auto& [key, tile] : tiles_) {
        if (key.level < 0 || size_t(key.level) >= boxes.size()) continue;
        Box& b = boxes[size_t(key.level)];
        b.x0 = std::min(b.x0, key.x), b.y0 = std::min(b.y0, key.y);
        b.x1 = std::max(b.x1, key.x), b.y1 = std::max(b.y1, key.y);
    }
    for (size_t l = 0; l < grids_.size(); ++l) {
        const Box& b = boxes[l];
        if (b.x0 > b.x1) continue;  // no keys at this level
        Grid& g = grids_[l];
        const uint64_t columns = uint64_t(int64_t(b.x1) - b.x0 + 1), rows = uint64_t(int64_t(b.y1) - b.y0 + 1);
        if (columns * rows > kMaxGridCells) {
            g.hashed = true;
            continue;
        }
        g.x0 = b.x0, g.y0 = b.y0;
        g.columns = unsigned(columns), g.rows = unsigned(rows);
        g.cells.resize(size_t(columns * rows));
    }
    for (const auto& [key, tile] : tiles_) {
        if (!tile || key.level < 0 || size_t(key.level) >= grids_.size()) continue;
        Grid& g = grids_[size_t(key.level)];
        if (g.hashed) continue;
        Cell& cell = g.cells[size_t(key.y - g.y0) * g.columns + size_t(key.x - g.x0)];
        cell.tile = tile.get();
        cell.data = tile->Data();
        cell.width = tile->Width();
    }
}

const ImageRGBA* TileSetTexels::Find(const TileKey& key) const {
    if (key.level < 0 || size_t(key.level) >= grids_.size()) return nullptr;
    if (grids_[size_t(key.level)].hashed) {
        const auto it = tiles_.find(key);
        return it == tiles_.end() || !it->second ? nullptr : it->second.get();
    }
    const Cell* cell = CellAt(key.level, key.x, key.y);
    return cell ? cell->tile : nullptr;
}

namespace {

// The index of the texel of a coarser level (size `coarse`, k levels up) that covers texel i of
// a level of size `size` (D5: coordinates scale as u_l = u_0 W_l / W_0): floor((i + 1/2) coarse /
// size), exactly, in integers. Where the coarser size is this one halved k times exactly
// (power-of-two floor chains), that is i >> k: (2i + 1) / 2^(k+1) lies in [i >> k, (i >> k) + 1).
int CoveringIndex(int64_t i, int64_t size, int64_t coarse, int k) {
    if (k < 31 && (coarse << k) == size) return int(i >> k);
    return int(std::clamp<int64_t>((2 * i + 1) * coarse / (2 * size), 0, coarse - 1));
}

}  // namespace

void TileSetTexels::FallBack(int level, const int xs[2], const int ys[2], unsigned missing, const float* out[4]) const {
    AddFallbacks(unsigned(std::popcount(missing)));
    // The covering texels of each coarser level, finest first; the second column and row only
    // where a texel there is still missing.
    const bool secondColumn = missing & 0b1010u, secondRow = missing & 0b1100u;
    const int64_t w = info_.Width(level), h = info_.Height(level);
    for (int l = level + 1; l < info_.LevelCount() && missing; ++l) {
        const int64_t wl = info_.Width(l), hl = info_.Height(l);
        const int k = l - level;
        const int xl[2] = {CoveringIndex(xs[0], w, wl, k), secondColumn ? CoveringIndex(xs[1], w, wl, k) : 0};
        const int yl[2] = {CoveringIndex(ys[0], h, hl, k), secondRow ? CoveringIndex(ys[1], h, hl, k) : 0};
        for (unsigned t = 0; t < 4; ++t) {
            if (!(missing & (1u << t))) continue;
            if (const float* texel = ResidentTexelAnyLevel(l, xl[t & 1], yl[t >> 1])) {
                out[t] = texel;
                missing &= ~(1u << t);
            }
        }
    }
    for (unsigned t = 0; t < 4; ++t) {
        if (missing & (1u << t)) out[t] = kBlack;
    }
}

const float* TileSetTexels::ResidentTexelAnyLevel(int level, int x, int y) const {
    if (!grids_[size_t(level)].hashed) return ResidentTexel(level, x, y);
    const TileKey key{level, axes_.TileX(x), axes_.TileY(y)};
    const ImageRGBA* tile = Find(key);
    return tile ? tile->Pixel(x - key.x * axes_.tileWidth, y - key.y * axes_.tileHeight) : nullptr;
}

const float* TileSetTexels::Texel(int level, int x, int y) const {
    if (level < 0 || size_t(level) >= grids_.size()) return kBlack;
    if (const float* texel = ResidentTexelAnyLevel(level, x, y)) return texel;
    const int xs[2] = {x, x}, ys[2] = {y, y};
    const float* out[4];
    FallBack(level, xs, ys, 1u, out);
    return out[0];
}

void TileSetTexels::Footprint(int level, int x0, int x1, int y0, int y1, const float* out[4]) const {
    // A hashed level has no grid cells: FootprintInOneTile declines and the texels are looked up.
    if (level >= 0 && size_t(level) < grids_.size() && FootprintInOneTile(level, x0, x1, y0, y1, out)) return;
    FootprintTexelByTexel(level, x0, x1, y0, y1, out);
}

void TileSetTexels::FootprintTexelByTexel(int level, int x0, int x1, int y0, int y1, const float* out[4]) const {
    if (level < 0 || size_t(level) >= grids_.size()) {
        for (int k = 0; k < 4; ++k) out[k] = kBlack;
        return;
    }
    // Straddling tiles, or in a tile not in the set: while tiles stream in, whole frames of
    // footprints come this way.
    const int xs[2] = {x0, x1}, ys[2] = {y0, y1};
    unsigned missing = 0;
    for (unsigned k = 0; k < 4; ++k) {
        out[k] = ResidentTexelAnyLevel(level, xs[k & 1], ys[k >> 1]);
        if (!out[k]) missing |= 1u << k;
    }
    if (missing) FallBack(level, xs, ys, missing, out);
}

bool TileSetTexels::AbsentTileFallback(int level, int x, int y, FallbackWindow* out) const {
    if (level < 0 || size_t(level) >= grids_.size()) return false;
    const int tx = axes_.TileX(x), ty = axes_.TileY(y);
    const Grid& grid = grids_[size_t(level)];
    if (grid.hashed) return false;
    if (const Cell* cell = CellAt(level, tx, ty); cell && cell->data) return false;  // resident
    // Where the levels halve exactly from this one up, texel x has its covering texel k levels
    // up at x >> k (CoveringIndex), in tile floor((x >> k) / T) = floor(x / (2^k T)) = tx >> k
    // for tiles of any T texels (nested floors): every texel of the absent tile meets the same
    // tiles on the way up, and has the same finest resident ancestor, the one FallBack finds
    // per texel. (So DZI's 254-texel tiles have windows too.) A level that holds no tile of the
    // set cannot hold the ancestor, however its size relates.
    const int64_t w = info_.Width(level), h = info_.Height(level);
    out->absent = {tx * axes_.tileWidth, ty * axes_.tileHeight, unsigned(axes_.tileWidth), unsigned(axes_.tileHeight),
                   nullptr, 0};
    for (int l = level + 1; l < info_.LevelCount(); ++l) {
        const Grid& coarser = grids_[size_t(l)];
        if (!coarser.hashed && coarser.columns == 0) continue;  // empty level
        const int k = l - level;
        if (k >= 31 || (int64_t(info_.Width(l)) << k) != w || (int64_t(info_.Height(l)) << k) != h) return false;
        if (coarser.hashed) return false;
        TileWindow ancestor;
        if (!ResidentWindow(l, x >> k, y >> k, &ancestor)) continue;
        out->shift = k;
        out->ancestor = ancestor;
        return true;
    }
    // No resident ancestor: transparent black, the one texel every texel of the tile reads
    // (x >> 31 = 0). The first frame of a session, before any tile is in, is all such windows
    // (it took 350 ms texel by texel at 1280x720).
    out->shift = 31;
    out->ancestor = {0, 0, 1, 1, kBlack, 0};
    return true;
}

void TileSetTexels::AddFallbacks(size_t n) const {
    if (n == 0) return;
    // Counted on one of a few cache lines chosen per thread: threads falling back pixel by pixel
    // (progressive frames while tiles stream in) would otherwise contend for one counter.
    static std::atomic<unsigned> nextStripe{0};
    thread_local const unsigned stripe = nextStripe.fetch_add(1, std::memory_order_relaxed) % kFallbackStripes;
    fallbacks_[stripe].count.fetch_add(n, std::memory_order_relaxed);
}

size_t TileSetTexels::FallbackCount() const {
    size_t total = 0;
    for (const FallbackStripe& s : fallbacks_) total += s.count.load(std::memory_order_relaxed);
    return total;
}

struct TileRecorder::PerThread {
    struct KeyHash {
        size_t operator()(const TileKey& k) const { return TileKeyHash{}(k); }
    };
    tbb::enumerable_thread_specific<std::unordered_set<TileKey, KeyHash>> sets;
};

TileRecorder::TileRecorder(const PyramidInfo& info)
    : info_(info),
      axes_(info),
      bitmaps_(size_t(std::max(0, info.LevelCount()))),
      perThread_(std::make_unique<PerThread>()),
      memoOwner_(nextMemoOwner.fetch_add(1)) {
    for (int l = 0; l < info.LevelCount(); ++l) {
        const uint64_t columns = uint64_t(std::max(0, info.TilesX(l))), rows = uint64_t(std::max(0, info.TilesY(l)));
        if (columns * rows == 0 || columns * rows > kMaxBitmapTiles) continue;
        Bitmap& b = bitmaps_[size_t(l)];
        b.columns = int(columns), b.rows = int(rows);
        const size_t words = size_t((columns * rows + 63) / 64);
        b.words = std::make_unique<std::atomic<uint64_t>[]>(words);
        for (size_t w = 0; w < words; ++w) b.words[w].store(0, std::memory_order_relaxed);
    }
}

void TileRecorder::RecordHashed(const TileKey& key) const {
    LastTile& memo = lastRecorded.For(key.level);
    if (memo.owner == memoOwner_ && memo.key == key) return;  // already in this thread's set
    perThread_->sets.local().insert(key);
    memo = {memoOwner_, key, nullptr};
}
TileRecorder::~TileRecorder() = default;

const float* TileRecorder::Texel(int level, int x, int y) const {
    RecordTexel(level, x, y);
    return kBlack;
}

void TileRecorder::Footprint(int level, int x0, int x1, int y0, int y1, const float* out[4]) const {
    RecordFootprint(level, x0, x1, y0, y1);
    for (int k = 0; k < 4; ++k) out[k] = kBlack;
}

std::vector<TileKey> TileRecorder::Touched() const {
    std::unordered_set<TileKey, PerThread::KeyHash> all;
    for (const auto& set : perThread_->sets) all.insert(set.begin(), set.end());
    std::vector<TileKey> keys(all.begin(), all.end());
    for (size_t l = 0; l < bitmaps_.size(); ++l) {
        const Bitmap& b = bitmaps_[l];
        if (b.columns == 0) continue;
        const uint64_t bits = uint64_t(b.columns) * uint64_t(b.rows);
        for (uint64_t w = 0; w < (bits + 63) / 64; ++w) {
            for (uint64_t word = b.words[w].load(std::memory_order_relaxed); word != 0; word &= word - 1) {
                const uint64_t bit = w * 64 + uint64_t(std::countr_zero(word));
                keys.push_back(TileKey{int(l), int(bit % uint64_t(b.columns)), int(bit / uint64_t(b.columns))});
            }
        }
    }
    std::sort(keys.begin(), keys.end(), [](const TileKey& a, const TileKey& b) {
        if (a.level != b.level) return a.level > b.level;  // coarse first: they are needed first
        if (a.y != b.y) return a.y < b.y;
        return a.x < b.x;
    });
    return keys;
}

}  // namespace softcam
