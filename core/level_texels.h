// Random access to the texels of a pyramid's levels: what the exact renderer samples. One
// interface over an in-memory mip chain and over tiles held by the tile cache, so both paths run
// the same filter code and give the same bits (issue 3: "sampling a pyramid is bit-identical to
// sampling the same level held as one big image").
#pragma once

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

/// LevelTexels over a fixed set of resident tiles (a frame's working set, D1). A texel whose tile
/// is absent (failed, or not loaded yet in progressive mode) comes from the finest resident
/// ancestor that covers it; with none, transparent black.
class TileSetTexels final : public LevelTexels {
public:
    using TileMap = std::unordered_map<TileKey, std::shared_ptr<const ImageRGBA>, TileKeyHash>;
    TileSetTexels(const PyramidInfo& info, TileMap tiles);
    int LevelCount() const override { return info_.LevelCount(); }
    int Width(int level) const override { return info_.Width(level); }
    int Height(int level) const override { return info_.Height(level); }
    const float* Texel(int level, int x, int y) const override;
    void Footprint(int level, int x0, int x1, int y0, int y1, const float* out[4]) const override;
    /// How many texel fetches fell back to an ancestor (or to black) so far.
    size_t FallbackCount() const;

private:
    const ImageRGBA* Find(const TileKey& key) const;
    const float* Fallback(int level, int x, int y) const;

    const PyramidInfo& info_;
    TileMap tiles_;
    mutable std::atomic<size_t> fallbacks_{0};
    uint64_t memoOwner_;  // identifies this object in each thread's last-lookup memo
};

/// A LevelTexels that records which tiles (of a pyramid with this geometry) a render touches and
/// returns black: the first pass of a complete-mode frame (D1).
class TileRecorder final : public LevelTexels {
public:
    explicit TileRecorder(const PyramidInfo& info);
    ~TileRecorder() override;
    int LevelCount() const override { return info_.LevelCount(); }
    int Width(int level) const override { return info_.Width(level); }
    int Height(int level) const override { return info_.Height(level); }
    const float* Texel(int level, int x, int y) const override;
    void Footprint(int level, int x0, int x1, int y0, int y1, const float* out[4]) const override;
    /// Every tile touched, in a deterministic order (level, row, column).
    std::vector<TileKey> Touched() const;

private:
    struct PerThread;
    void Record(const TileKey& key) const;
    const PyramidInfo& info_;
    std::unique_ptr<PerThread> perThread_;
    uint64_t memoOwner_;  // identifies this object in each thread's last-recorded memo
};

}  // namespace softcam
