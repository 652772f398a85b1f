#include "core/tile_source.h"

#include <algorithm>
#include <sstream>

#include "core/error.h"
#include "core/mip.h"

namespace softcam {

std::string TileKey::ToString() const {
    std::ostringstream s;
    s << "tile (level " << level << ", " << x << ", " << y << ")";
    return s.str();
}

int PyramidInfo::TileWidthAt(const TileKey& k) const {
    return std::min(tileWidth, Width(k.level) - k.x * tileWidth);
}
int PyramidInfo::TileHeightAt(const TileKey& k) const {
    return std::min(tileHeight, Height(k.level) - k.y * tileHeight);
}
size_t PyramidInfo::TileBytes(const TileKey& k) const {
    return static_cast<size_t>(TileWidthAt(k)) * static_cast<size_t>(TileHeightAt(k)) * 4 * sizeof(float);
}
bool PyramidInfo::Contains(const TileKey& k) const {
    return k.level >= 0 && k.level < LevelCount() && k.x >= 0 && k.y >= 0 && k.x < TilesX(k.level) &&
           k.y < TilesY(k.level);
}

std::vector<int> PyramidInfo::FloorChain(int size0, int levels) {
    std::vector<int> sizes;
    for (int l = 0; l < levels; ++l) sizes.push_back(std::max(1, size0 >> std::min(l, 30)));
    return sizes;
}

std::vector<TileKey> PyramidInfo::CoveringTiles(const TileKey& k, int level) const {
    // Texel range [a, b) of k at its level maps to [a W_l / W_k, b W_l / W_k) at `level`; the
    // covering tiles are those holding its first and last texel. Integer arithmetic (int64).
    auto range = [](int first, int end, int64_t sizeK, int64_t sizeL, int tile, int tiles, int* t0, int* t1) {
        const int64_t lo = int64_t(first) * sizeL / sizeK;
        const int64_t hi = std::max<int64_t>(lo, (int64_t(end) * sizeL + sizeK - 1) / sizeK - 1);
        *t0 = int(std::min<int64_t>(tiles - 1, lo / tile));
        *t1 = int(std::min<int64_t>(tiles - 1, hi / tile));
    };
    int x0, x1, y0, y1;
    range(k.x * tileWidth, k.x * tileWidth + TileWidthAt(k), Width(k.level), Width(level), tileWidth, TilesX(level),
          &x0, &x1);
    range(k.y * tileHeight, k.y * tileHeight + TileHeightAt(k), Height(k.level), Height(level), tileHeight,
          TilesY(level), &y0, &y1);
    std::vector<TileKey> keys;
    for (int y = y0; y <= y1; ++y)
        for (int x = x0; x <= x1; ++x) keys.push_back(TileKey{level, x, y});
    return keys;
}

int PyramidInfo::FullChainLength(int width0, int height0) {
    int levels = 1;
    for (int s = std::max(width0, height0); s > 1; s >>= 1) ++levels;
    return levels;
}

namespace {

class MemoryPyramid final : public TileSource {
public:
    MemoryPyramid(MipChain chain, int tileSize, ImageInfo metadata) : chain_(std::move(chain)) {
        info_.format = "memory";
        info_.tileWidth = info_.tileHeight = tileSize;
        for (int l = 0; l < chain_.LevelCount(); ++l) {
            info_.levelWidths.push_back(chain_.Width(l));
            info_.levelHeights.push_back(chain_.Height(l));
        }
        info_.metadata = std::move(metadata);
    }
    const PyramidInfo& Info() const override { return info_; }
    ImageRGBA ReadTile(const TileKey& key) const override {
        if (!info_.Contains(key)) throw FormatError("memory pyramid: no " + key.ToString());
        const int w = info_.TileWidthAt(key), h = info_.TileHeightAt(key);
        ImageRGBA tile = ImageStoragePool::ForTiles().Make(w, h);
        const ImageRGBA& level = chain_.Level(key.level);
        for (int y = 0; y < h; ++y) {
            const float* src = level.Pixel(key.x * info_.tileWidth, key.y * info_.tileHeight + y);
            std::copy(src, src + 4 * static_cast<size_t>(w), tile.Row(y));
        }
        return tile;
    }

private:
    MipChain chain_;
    PyramidInfo info_;
};

class ProceduralPyramid final : public TileSource {
public:
    ProceduralPyramid(int64_t width, int64_t height, int tileSize, ProceduralFunction f, std::string name)
        : f_(std::move(f)) {
        if (width < 1 || height < 1 || width > (int64_t{1} << 30) || height > (int64_t{1} << 30) || tileSize < 1 ||
            tileSize > 4096) {
            throw UsageError("procedural pyramid: unsupported size");
        }
        info_.format = "procedural";
        info_.tileWidth = info_.tileHeight = tileSize;
        const int levels = PyramidInfo::FullChainLength(int(width), int(height));
        info_.levelWidths = PyramidInfo::FloorChain(int(width), levels);
        info_.levelHeights = PyramidInfo::FloorChain(int(height), levels);
        info_.metadata.path = name;
        info_.metadata.format = "procedural";
        info_.metadata.width = int(width);
        info_.metadata.height = int(height);
    }
    const PyramidInfo& Info() const override { return info_; }
    ImageRGBA ReadTile(const TileKey& key) const override {
        if (!info_.Contains(key)) throw FormatError(info_.metadata.path + ": no " + key.ToString());
        const int w = info_.TileWidthAt(key), h = info_.TileHeightAt(key);
        ImageRGBA tile = ImageStoragePool::ForTiles().Make(w, h);
        for (int y = 0; y < h; ++y)
            for (int x = 0; x < w; ++x)
                f_(key.level, int64_t(key.x) * info_.tileWidth + x, int64_t(key.y) * info_.tileHeight + y,
                   tile.Pixel(x, y));
        return tile;
    }

private:
    ProceduralFunction f_;
    PyramidInfo info_;
};

}  // namespace

std::unique_ptr<TileSource> MakeMemoryPyramid(MipChain chain, int tileSize, ImageInfo metadata) {
    return std::make_unique<MemoryPyramid>(std::move(chain), tileSize, std::move(metadata));
}

std::unique_ptr<TileSource> MakeProceduralPyramid(int64_t width, int64_t height, int tileSize, ProceduralFunction f,
                                                  std::string name) {
    return std::make_unique<ProceduralPyramid>(width, height, tileSize, std::move(f), std::move(name));
}

}  // namespace softcam
