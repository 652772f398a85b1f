// Pyramid sources (issue 3): one interface for every hierarchical tile pyramid softcam reads —
// tiled mip-mapped OpenEXR, Deep Zoom (DZI) folders, an in-memory pyramid built from a plain
// image, and procedural sources of any virtual size (up to a terapixel) for tests and benchmarks.
//
// Conventions: level 0 is the finest; level sizes follow the source's own rounding (D5: OpenEXR
// "round down" = floor chain, "round up" = ceil chain, DZI ceil); tiles are tileWidth x tileHeight
// texels, the last column and row of a level clipped. Coordinates scale as u_l = u_0 W_l / W_0.
// Tiles are decoded to float RGBA, linear, premultiplied (D7), sanitised (D6).
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "core/image.h"
#include "core/image_io.h"
#include "core/mip.h"

namespace softcam {

/// A tile address: level (0 = finest), tile column and tile row.
struct TileKey {
    int level = 0;
    int x = 0;
    int y = 0;
    bool operator==(const TileKey&) const = default;
    std::string ToString() const;
};
struct TileKeyHash {
    size_t operator()(const TileKey& k) const {
        uint64_t h = static_cast<uint64_t>(static_cast<uint32_t>(k.level)) * 0x9E3779B97F4A7C15ULL;
        h ^= static_cast<uint64_t>(static_cast<uint32_t>(k.x)) + 0x7F4A7C159E3779B9ULL + (h << 6) + (h >> 2);
        h ^= static_cast<uint64_t>(static_cast<uint32_t>(k.y)) + 0x94D049BB133111EBULL + (h << 6) + (h >> 2);
        return static_cast<size_t>(h);
    }
};

/// Geometry and metadata of a pyramid.
struct PyramidInfo {
    std::string format;  ///< "openexr", "dzi", "memory", "procedural"
    int tileWidth = 256;
    int tileHeight = 256;
    /// Level sizes, finest first, as the source defines them (D5).
    std::vector<int> levelWidths;
    std::vector<int> levelHeights;
    /// What the file says about itself: path, chromaticities, envmap, "softcam:*" attributes.
    ImageInfo metadata;

    int LevelCount() const { return static_cast<int>(levelWidths.size()); }
    int Width(int level = 0) const { return levelWidths[static_cast<size_t>(level)]; }
    int Height(int level = 0) const { return levelHeights[static_cast<size_t>(level)]; }
    int TilesX(int level) const { return (Width(level) + tileWidth - 1) / tileWidth; }
    int TilesY(int level) const { return (Height(level) + tileHeight - 1) / tileHeight; }
    /// Size of a tile after clipping at the level's right and bottom edges.
    int TileWidthAt(const TileKey& k) const;
    int TileHeightAt(const TileKey& k) const;
    /// Bytes a decoded tile of this key occupies (float RGBA).
    size_t TileBytes(const TileKey& k) const;
    bool Contains(const TileKey& k) const;
    /// The tiles of a coarser `level` that cover tile k's area (u_l = u_0 W_l / W_0, D5): one per
    /// axis, or two where odd level sizes shift the boundaries. Row by row.
    std::vector<TileKey> CoveringTiles(const TileKey& k, int level) const;
    /// The floor chain (softcam's own pyramids, GPU mip semantics) for a level-0 size.
    static std::vector<int> FloorChain(int size0, int levels);
    /// Level count of a full chain down to 1x1 for this level-0 size.
    static int FullChainLength(int width0, int height0);
};

/// A pyramid of tiles. Implementations are thread-safe: ReadTile may run concurrently for
/// different keys on the cache's loader threads.
class TileSource {
public:
    virtual ~TileSource() = default;
    virtual const PyramidInfo& Info() const = 0;
    /// Decodes one tile (float RGBA, TileWidthAt x TileHeightAt texels). Throws IoError or
    /// FormatError (naming the file and the tile) for a missing, corrupt or truncated tile.
    virtual ImageRGBA ReadTile(const TileKey& key) const = 0;
    /// What the cache will ask for next, most wanted first (its queue, replaced on each call). A
    /// source whose tiles come from far away (HTTP, issue 8) starts fetching them in parallel and
    /// cancels fetches of tiles no longer listed, so that ReadTile then finds them fetched.
    /// Local sources ignore it.
    virtual void Prefetch(const std::vector<TileKey>& wanted) const { (void)wanted; }
    /// The cache is closing: a remote source stops its transfers, so that reads in progress fail
    /// at once instead of running to their timeouts. Reads after it may fail.
    virtual void Close() const {}
    /// One line for the viewer's HUD about the source's own I/O (a remote source's requests and
    /// disk cache); empty for sources with nothing to say.
    virtual std::string StatusLine() const { return ""; }
};

/// An in-memory pyramid over a mip chain (plain images, D19 for images within the cache budget).
std::unique_ptr<TileSource> MakeMemoryPyramid(MipChain chain, int tileSize = 256,
                                              ImageInfo metadata = {});

/// The value of a procedural texel: level, texel column and row at that level -> RGBA (alpha 1).
using ProceduralFunction = std::function<void(int level, int64_t x, int64_t y, float rgba[4])>;
/// A procedural pyramid of any virtual size (floor chain): tiles computed on demand, no disk.
std::unique_ptr<TileSource> MakeProceduralPyramid(int64_t width, int64_t height, int tileSize,
                                                  ProceduralFunction f, std::string name = "procedural");

}  // namespace softcam
