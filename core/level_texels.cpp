#include "core/level_texels.h"

#include <tbb/enumerable_thread_specific.h>

#include <algorithm>
#include <atomic>
#include <unordered_set>

namespace softcam {

namespace {
constexpr float kBlack[4] = {0, 0, 0, 0};

/// Every TileSetTexels and TileRecorder gets a process-unique id, so that a thread's memo of the
/// last tile it looked up can never be mistaken for another object's (addresses are reused).
std::atomic<uint64_t> nextMemoOwner{1};

/// A thread's last lookup per level: neighbouring fetches nearly always hit the same tile, and
/// this skips the hash lookup for them. One per level, because trilinear sampling alternates
/// between two levels pixel by pixel (a single memo missed every time). Only a cache: the result
/// is the same with or without it.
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
thread_local LastTiles lastFound;
thread_local LastTiles lastRecorded;
}  // namespace

TileSetTexels::TileSetTexels(const PyramidInfo& info, TileMap tiles)
    : info_(info), tiles_(std::move(tiles)), memoOwner_(nextMemoOwner.fetch_add(1)) {}

const ImageRGBA* TileSetTexels::Find(const TileKey& key) const {
    LastTile& memo = lastFound.For(key.level);
    if (memo.owner == memoOwner_ && memo.key == key) return static_cast<const ImageRGBA*>(memo.value);
    const auto it = tiles_.find(key);
    const ImageRGBA* tile = it == tiles_.end() || !it->second ? nullptr : it->second.get();
    memo = {memoOwner_, key, tile};
    return tile;
}

const float* TileSetTexels::Fallback(int level, int x, int y) const {
    fallbacks_.fetch_add(1, std::memory_order_relaxed);
    // The texel's centre in level-0 units, then the covering texel of each coarser level (D5:
    // coordinates scale as u_l = u_0 W_l / W_0).
    const double u0 = (x + 0.5) * double(info_.Width(0)) / info_.Width(level);
    const double v0 = (y + 0.5) * double(info_.Height(0)) / info_.Height(level);
    for (int l = level + 1; l < info_.LevelCount(); ++l) {
        const int xl = std::clamp(int(u0 * info_.Width(l) / info_.Width(0)), 0, info_.Width(l) - 1);
        const int yl = std::clamp(int(v0 * info_.Height(l) / info_.Height(0)), 0, info_.Height(l) - 1);
        const TileKey key{l, xl / info_.tileWidth, yl / info_.tileHeight};
        if (const ImageRGBA* tile = Find(key)) {
            return tile->Pixel(xl - key.x * info_.tileWidth, yl - key.y * info_.tileHeight);
        }
    }
    return kBlack;
}

const float* TileSetTexels::Texel(int level, int x, int y) const {
    const TileKey key{level, x / info_.tileWidth, y / info_.tileHeight};
    if (const ImageRGBA* tile = Find(key)) {
        return tile->Pixel(x - key.x * info_.tileWidth, y - key.y * info_.tileHeight);
    }
    return Fallback(level, x, y);
}

void TileSetTexels::Footprint(int level, int x0, int x1, int y0, int y1, const float* out[4]) const {
    const int tx = x0 / info_.tileWidth, ty = y0 / info_.tileHeight;
    if (x1 / info_.tileWidth == tx && y1 / info_.tileHeight == ty) {
        if (const ImageRGBA* tile = Find(TileKey{level, tx, ty})) {
            const int ox = tx * info_.tileWidth, oy = ty * info_.tileHeight;
            out[0] = tile->Pixel(x0 - ox, y0 - oy);
            out[1] = tile->Pixel(x1 - ox, y0 - oy);
            out[2] = tile->Pixel(x0 - ox, y1 - oy);
            out[3] = tile->Pixel(x1 - ox, y1 - oy);
            return;
        }
    }
    LevelTexels::Footprint(level, x0, x1, y0, y1, out);
}

size_t TileSetTexels::FallbackCount() const { return fallbacks_.load(); }

struct TileRecorder::PerThread {
    struct KeyHash {
        size_t operator()(const TileKey& k) const { return TileKeyHash{}(k); }
    };
    tbb::enumerable_thread_specific<std::unordered_set<TileKey, KeyHash>> sets;
};

TileRecorder::TileRecorder(const PyramidInfo& info)
    : info_(info), perThread_(std::make_unique<PerThread>()), memoOwner_(nextMemoOwner.fetch_add(1)) {}

void TileRecorder::Record(const TileKey& key) const {
    LastTile& memo = lastRecorded.For(key.level);
    if (memo.owner == memoOwner_ && memo.key == key) return;  // already in this thread's set
    perThread_->sets.local().insert(key);
    memo = {memoOwner_, key, nullptr};
}
TileRecorder::~TileRecorder() = default;

const float* TileRecorder::Texel(int level, int x, int y) const {
    Record(TileKey{level, x / info_.tileWidth, y / info_.tileHeight});
    return kBlack;
}

void TileRecorder::Footprint(int level, int x0, int x1, int y0, int y1, const float* out[4]) const {
    const int tx0 = x0 / info_.tileWidth, tx1 = x1 / info_.tileWidth;
    const int ty0 = y0 / info_.tileHeight, ty1 = y1 / info_.tileHeight;
    Record(TileKey{level, tx0, ty0});
    if (tx1 != tx0) Record(TileKey{level, tx1, ty0});
    if (ty1 != ty0) {
        Record(TileKey{level, tx0, ty1});
        if (tx1 != tx0) Record(TileKey{level, tx1, ty1});
    }
    for (int k = 0; k < 4; ++k) out[k] = kBlack;
}

std::vector<TileKey> TileRecorder::Touched() const {
    std::unordered_set<TileKey, PerThread::KeyHash> all;
    for (const auto& set : perThread_->sets) all.insert(set.begin(), set.end());
    std::vector<TileKey> keys(all.begin(), all.end());
    std::sort(keys.begin(), keys.end(), [](const TileKey& a, const TileKey& b) {
        if (a.level != b.level) return a.level > b.level;  // coarse first: they are needed first
        if (a.y != b.y) return a.y < b.y;
        return a.x < b.x;
    });
    return keys;
}

}  // namespace softcam
