// Random access to the texels of a pyramid's levels: what the exact renderer samples. One
// interface over an in-memory mip chain and over tiles held by the tile cache, so both paths run
// the same filter code and give the same bits (issue 3: "sampling a pyramid is bit-identical to
// sampling the same level held as one big image").
#pragma once

#include <array>
#include <atomic>
#include <cstdint>
#include <memory>
#include <unordered_map>
#include <vector>

#include "core/mip.h"
#include "core/tile_source.h"

namespace softcam {

class LevelTexels {
public:
    virtual ~LevelTexels() = default;
    virtual int LevelCount() const = 0;
    virtual int Width(int level) const = 0;
    virtual int Height(int level) const = 0;
    /// The texel's float RGBA (premultiplied). x, y are already wrapped or clamped into the level.
    /// Thread-safe; never blocks.
    virtual const float* Texel(int level, int x, int y) const = 0;
    /// The four texels of a bilinear footprint (columns x0, x1, rows y0, y1, in range), in the
    /// order (x0,y0), (x1,y0), (x0,y1), (x1,y1). Implementations may look a tile up once.
    virtual void Footprint(int level, int x0, int x1, int y0, int y1, const float* out[4]) const {
        out[0] = Texel(level, x0, y0);
        out[1] = Texel(level, x1, y0);
        out[2] = Texel(level, x0, y1);
        out[3] = Texel(level, x1, y1);
    }
};

/// LevelTexels over an in-memory mip chain (not owned).
class MipChainTexels final : public LevelTexels {
public:
    explicit MipChainTexels(const MipChain& chain) : chain_(chain) {}
    int LevelCount() const override { return chain_.LevelCount(); }
    int Width(int level) const override { return chain_.Width(level); }
    int Height(int level) const override { return chain_.Height(level); }
    const float* Texel(int level, int x, int y) const override { return chain_.Level(level).Pixel(x, y); }
    const MipChain& Chain() const { return chain_; }

private:
    const MipChain& chain_;
};

/// x / d (C++'s truncating division) for a fixed divisor d >= 1, without a division instruction
/// for x >= 0: with M = floor((2^64 - 1) / d) + 1, floor(x / d) = (M x) >> 64 for every x below
/// 2^32 (D. Lemire, O. Kaser, N. Kurz, "Faster remainder by direct computation", 2019, Theorem 1).
/// The sampler finds each texel's tile this way when the tile side is not a power of two (Deep
/// Zoom's 254): the four integer divisions of a footprint were 7% of the sampler's time on a DZI
/// (perf annotate).
class ConstantDivider {
public:
    explicit ConstantDivider(int d) : d_(d < 1 ? 1 : d), m_(d_ == 1 ? 0 : UINT64_MAX / uint64_t(d_) + 1) {}
    int operator()(int x) const {
        if (x < 0 || d_ == 1) return x / d_;
        return int(uint64_t((static_cast<unsigned __int128>(m_) * uint32_t(x)) >> 64));
    }

private:
    int d_;
    uint64_t m_;
};

/// One pyramid level's tile geometry, for turning a texel index into its tile and the offset in
/// it: shifts when the tile side is a power of two (every pyramid softcam builds), else a
/// ConstantDivider.
struct TileAxes {
    int tileWidth = 1, tileHeight = 1;
    int shiftX = -1, shiftY = -1;  ///< log2 of the tile side, or -1
    ConstantDivider divideX{1}, divideY{1};
    explicit TileAxes(const PyramidInfo& info);
    int TileX(int x) const { return shiftX >= 0 ? x >> shiftX : divideX(x); }
    int TileY(int y) const { return shiftY >= 0 ? y >> shiftY : divideY(y); }
};

/// LevelTexels over a fixed set of resident tiles (a frame's working set, D1). A texel whose tile
/// is absent (failed, or not loaded yet in progressive mode) comes from the finest resident
/// ancestor that covers it; with none, transparent black.
///
/// Lookups do not hash: each level's tiles sit in a dense grid over the bounding box of the
/// set's keys at that level (a frame touches a screenful of tiles per level, so the box is small;
/// a level whose box would exceed kMaxGridCells falls back to the hash map). The rasterizer's
/// sampler calls FootprintInOneTile inline, without a virtual call.
class TileSetTexels final : public LevelTexels {
public:
    using TileMap = std::unordered_map<TileKey, std::shared_ptr<const ImageRGBA>, TileKeyHash>;
    static constexpr size_t kMaxGridCells = size_t(1) << 22;
    TileSetTexels(const PyramidInfo& info, TileMap tiles);
    const PyramidInfo& Info() const { return info_; }
    int LevelCount() const override { return info_.LevelCount(); }
    int Width(int level) const override { return info_.Width(level); }
    int Height(int level) const override { return info_.Height(level); }
    const float* Texel(int level, int x, int y) const override;
    void Footprint(int level, int x0, int x1, int y0, int y1, const float* out[4]) const override;
    /// Footprint where FootprintInOneTile declined: each texel as Texel finds it (its tile's, or
    /// its finest resident ancestor's covering texel), the coarser levels walked once for all four.
    void FootprintTexelByTexel(int level, int x0, int x1, int y0, int y1, const float* out[4]) const;
    /// The common case of Footprint: all four texels in one resident tile. False (out untouched)
    /// when they straddle tiles, the tile is absent, or the level has no grid; then Footprint.
    bool FootprintInOneTile(int level, int x0, int x1, int y0, int y1, const float* out[4]) const {
        const int tx = axes_.TileX(x0), ty = axes_.TileY(y0);
        if (axes_.TileX(x1) != tx || axes_.TileY(y1) != ty) return false;
        const Cell* cell = CellAt(level, tx, ty);
        if (!cell || !cell->data) return false;
        const int ox = tx * axes_.tileWidth, oy = ty * axes_.tileHeight;
        const size_t row0 = size_t(y0 - oy) * size_t(cell->width), row1 = size_t(y1 - oy) * size_t(cell->width);
        out[0] = cell->data + 4 * (row0 + size_t(x0 - ox));
        out[1] = cell->data + 4 * (row0 + size_t(x1 - ox));
        out[2] = cell->data + 4 * (row1 + size_t(x0 - ox));
        out[3] = cell->data + 4 * (row1 + size_t(x1 - ox));
        return true;
    }
    /// A resident tile as a window of its level: the texel (x, y) for x in [x0, x0 + width) and
    /// y in [y0, y0 + height) (coordinates within the level) is Texel(x, y), the same pointer
    /// FootprintInOneTile gives. The sampler keeps the last one per level, so that the footprints
    /// of a run of quads (which mostly share a tile) skip the tile lookup and its recording.
    struct TileWindow {
        int x0 = 0, y0 = 0;
        unsigned width = 0, height = 0;  ///< 0: the empty window, which contains nothing
        const float* data = nullptr;
        size_t rowLength = 0;            ///< texels per row of the tile (clipped at the level's edge)
        bool Contains(int x, int y) const { return unsigned(x - x0) < width && unsigned(y - y0) < height; }
        const float* Texel(int x, int y) const { return data + 4 * (size_t(y - y0) * rowLength + size_t(x - x0)); }
    };
    /// The window of the resident tile that holds texel (x, y) of the level (in range); false
    /// (out untouched) when the tile is absent or the level has no grid.
    bool ResidentWindow(int level, int x, int y, TileWindow* out) const {
        const int tx = axes_.TileX(x), ty = axes_.TileY(y);
        const Cell* cell = CellAt(level, tx, ty);
        if (!cell || !cell->data) return false;
        // x and y are inside the level, so a tile clipped at its edge needs no smaller window.
        *out = {tx * axes_.tileWidth, ty * axes_.tileHeight, unsigned(axes_.tileWidth), unsigned(axes_.tileHeight),
                cell->data, size_t(cell->width)};
        return true;
    }
    /// An absent tile whose texels all come from one resident ancestor tile: texel (x, y) of the
    /// absent tile reads the ancestor's (x >> shift, y >> shift), as Texel and Footprint find it.
    /// While tiles stream in, whole screens of footprints lie in absent tiles; the sampler keeps
    /// the last such window per level instead of walking the coarser levels per footprint.
    struct FallbackWindow {
        TileWindow absent;    ///< the absent tile's texels (nothing is read through it)
        int shift = 0;        ///< levels from the absent tile's up to the ancestor's
        TileWindow ancestor;  ///< the finest resident ancestor tile
        const float* Texel(int x, int y) const { return ancestor.Texel(x >> shift, y >> shift); }
    };
    /// The fallback window of texel (x, y)'s tile (x, y in range) when that tile is absent and
    /// the answer is the same for all its texels: levels that halve exactly from this one up to
    /// the ancestor (every pyramid softcam builds; tiles of any size, DZI's 254 too) or hold no
    /// tile of the set, and grids on those levels. With no resident ancestor the window reads
    /// transparent black for all its texels. False otherwise (then Footprint). Fetches read
    /// through it are fallbacks: count them with AddFallbacks.
    bool AbsentTileFallback(int level, int x, int y, FallbackWindow* out) const;
    /// Adds n texel fetches to FallbackCount (FallBack's, and what the sampler read through a
    /// FallbackWindow).
    void AddFallbacks(size_t n) const;
    /// Texel's common case: the texel when its tile is resident, else null (then Texel).
    const float* ResidentTexel(int level, int x, int y) const {
        const int tx = axes_.TileX(x), ty = axes_.TileY(y);
        const Cell* cell = CellAt(level, tx, ty);
        if (!cell || !cell->data) return nullptr;
        return cell->data + 4 * (size_t(y - ty * axes_.tileHeight) * size_t(cell->width) + size_t(x - tx * axes_.tileWidth));
    }
    /// How many texel fetches fell back to an ancestor (or to black) so far.
    size_t FallbackCount() const;

private:
    struct Cell {
        const ImageRGBA* tile = nullptr;
        const float* data = nullptr;  ///< the tile's texels; null: not in the set (or failed)
        int width = 0;                ///< the tile's row length (clipped at the level's edge)
    };
    struct Grid {
        int x0 = 0, y0 = 0;
        unsigned columns = 0, rows = 0;  ///< 0: no grid (empty level, or the box is too large)
        bool hashed = false;             ///< the level's keys are looked up in tiles_ instead
        std::vector<Cell> cells;
    };
    const Cell* CellAt(int level, int tx, int ty) const {
        const Grid& g = grids_[size_t(level)];
        const unsigned cx = unsigned(tx - g.x0), cy = unsigned(ty - g.y0);
        if (cx >= g.columns || cy >= g.rows) return nullptr;
        return &g.cells[size_t(cy) * g.columns + cx];
    }
    const ImageRGBA* Find(const TileKey& key) const;
    /// Fills out[k] (k = 0..3: (xs[0], ys[0]), (xs[1], ys[0]), (xs[0], ys[1]), (xs[1], ys[1])) for
    /// each bit k of `missing` with the covering texel of the finest coarser level that holds it,
    /// or black; counts them as fallbacks.
    void FallBack(int level, const int xs[2], const int ys[2], unsigned missing, const float* out[4]) const;
    const float* ResidentTexelAnyLevel(int level, int x, int y) const;  ///< grid or hashed level

    const PyramidInfo& info_;
    TileAxes axes_;
    TileMap tiles_;
    std::vector<Grid> grids_;
    static constexpr unsigned kFallbackStripes = 8;
    struct alignas(64) FallbackStripe {
        std::atomic<size_t> count{0};
    };
    mutable std::array<FallbackStripe, kFallbackStripes> fallbacks_{};
};

/// A LevelTexels that records which tiles (of a pyramid with this geometry) a render touches and
/// returns black: the first pass of a complete-mode frame (D1). Each level up to kMaxBitmapTiles
/// tiles records into a bitmap of its tiles (set with relaxed atomic ORs; a bit already set costs
/// one load), larger levels (beyond 4 million tiles: a terapixel pyramid's finest level) into
/// per-thread hash sets. The sampler calls RecordFootprint inline.
class TileRecorder final : public LevelTexels {
public:
    static constexpr uint64_t kMaxBitmapTiles = uint64_t(1) << 22;
    explicit TileRecorder(const PyramidInfo& info);
    ~TileRecorder() override;
    const PyramidInfo& Info() const { return info_; }
    int LevelCount() const override { return info_.LevelCount(); }
    int Width(int level) const override { return info_.Width(level); }
    int Height(int level) const override { return info_.Height(level); }
    const float* Texel(int level, int x, int y) const override;
    void Footprint(int level, int x0, int x1, int y0, int y1, const float* out[4]) const override;
    /// Footprint's recording, without the black texels.
    void RecordFootprint(int level, int x0, int x1, int y0, int y1) const {
        const int tx0 = axes_.TileX(x0), tx1 = axes_.TileX(x1);
        const int ty0 = axes_.TileY(y0), ty1 = axes_.TileY(y1);
        Record(level, tx0, ty0);
        if (tx1 != tx0) Record(level, tx1, ty0);
        if (ty1 != ty0) {
            Record(level, tx0, ty1);
            if (tx1 != tx0) Record(level, tx1, ty1);
        }
    }
    /// Texel's recording, without the black texel.
    void RecordTexel(int level, int x, int y) const { Record(level, axes_.TileX(x), axes_.TileY(y)); }
    /// Every tile touched, in a deterministic order (coarse levels first, then row, column).
    std::vector<TileKey> Touched() const;

private:
    struct PerThread;
    struct Bitmap {
        int columns = 0, rows = 0;  ///< 0: the level records into the hash sets
        std::unique_ptr<std::atomic<uint64_t>[]> words;
    };
    void Record(int level, int tx, int ty) const {
        const Bitmap& b = bitmaps_[size_t(level)];
        if (unsigned(tx) >= unsigned(b.columns) || unsigned(ty) >= unsigned(b.rows)) {
            return RecordHashed(TileKey{level, tx, ty});  // a level without a bitmap (or a stray key)
        }
        const uint64_t bit = uint64_t(ty) * uint64_t(b.columns) + uint64_t(tx);
        std::atomic<uint64_t>& word = b.words[bit >> 6];
        const uint64_t mask = uint64_t(1) << (bit & 63);
        if (!(word.load(std::memory_order_relaxed) & mask)) word.fetch_or(mask, std::memory_order_relaxed);
    }
    void RecordHashed(const TileKey& key) const;
    const PyramidInfo& info_;
    TileAxes axes_;
    std::vector<Bitmap> bitmaps_;
    std::unique_ptr<PerThread> perThread_;
    uint64_t memoOwner_;  // identifies this object in each thread's last-recorded memo
};

/// A TileSetTexels that also records, into a TileRecorder, every tile the render touches: one
/// pass both draws a progressive frame from the resident tiles it was given and learns which
/// tiles it needed (residency.h checks afterwards that it had them all). The sampler reads
/// Tiles() and Recorder() inline.
class RecordingTileTexels final : public LevelTexels {
public:
    RecordingTileTexels(const TileSetTexels& tiles, const TileRecorder& recorder) : tiles_(tiles), recorder_(recorder) {}
    int LevelCount() const override { return tiles_.LevelCount(); }
    int Width(int level) const override { return tiles_.Width(level); }
    int Height(int level) const override { return tiles_.Height(level); }
    const float* Texel(int level, int x, int y) const override {
        recorder_.RecordTexel(level, x, y);
        return tiles_.Texel(level, x, y);
    }
    void Footprint(int level, int x0, int x1, int y0, int y1, const float* out[4]) const override {
        recorder_.RecordFootprint(level, x0, x1, y0, y1);
        tiles_.Footprint(level, x0, x1, y0, y1, out);
    }
    const TileSetTexels& Tiles() const { return tiles_; }
    const TileRecorder& Recorder() const { return recorder_; }

private:
    const TileSetTexels& tiles_;
    const TileRecorder& recorder_;
};

}  // namespace softcam
