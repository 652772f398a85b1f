// The tiled triangle rasterizer (ALGORITHMS §3.6 path B; RASTER_RULES R4-R9; docs/rasterizer.md).
//
// Triangles (already set up, raster/setup.h) are binned into screen tiles in submission order;
// oneTBB processes the tiles in parallel; inside a tile, each triangle in turn walks the 2x2 quads
// (aligned to even framebuffer coordinates) of its bounding box, tests the pixel centres against
// its exact integer edge functions, and hands the covered quads to a QuadSink, which shades them.
// Since a tile sees its triangles in submission order and only its own thread touches its
// pixels, the last triangle to cover a pixel wins, for any thread count and tile size (R7, D1).
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "raster/setup.h"

namespace softcam::raster {

/// A 2x2 quad with at least one covered pixel. Pixels: P0 (x, y), P1 (x+1, y), P2 (x, y+1),
/// P3 (x+1, y+1); x and y are even (R8).
struct QuadFragment {
    int x = 0, y = 0;
    /// Bit p is set when Pp is covered (inside the triangle by the top-left rule, and inside the
    /// tile). Uncovered pixels are helpers: their edge values are still exact (R8), for
    /// derivatives.
    uint8_t mask = 0;
    /// E_i at Pp's centre, exact: Edge(t, 0, p) + Edge(t, 1, p) + Edge(t, 2, p) equals the
    /// triangle's doubleArea, and Edge(t, i, p) / doubleArea is vertex[i]'s barycentric weight.
    /// `t` is the triangle the quad was rasterized for.
    int64_t Edge(const TriangleSetup& t, int i, int p) const {
        return t.edge[size_t(i)].AtPixel(x + (p & 1), y + (p >> 1));
    }
};

/// The covered quads of one triangle in one tile, in row-major order, as parallel arrays: quad k
/// is (x[k], y[k], mask[k]). The rasterizer writes them in this form (CompactQuads,
/// quad_coverage.h) so that a sink's SIMD kernels read them as they are; a quad of positions
/// and masks is 9 bytes, where one with its edge values was 40. Past `count`, each array has
/// kMaxQuadsPerVector more readable elements (of no meaning), so kernels may load whole vectors.
struct QuadList {
    const int32_t* x = nullptr;
    const int32_t* y = nullptr;
    const uint8_t* mask = nullptr;
    size_t count = 0;

    size_t size() const { return count; }
    bool empty() const { return count == 0; }
    QuadFragment operator[](size_t k) const { return {x[k], y[k], mask[k]}; }
};

/// Receives the covered quads. Shade is called once per (tile, triangle) pair that covers a
/// pixel, with all of that pair's quads in row-major order; within a tile the calls follow
/// submission order. Calls for different tiles may run concurrently on different threads, and
/// every quad of a call lies inside `tile` (tiles never share pixels), so a sink that writes only
/// the pixels of the quads it is given needs no locking. Helper pixels of a quad can lie outside
/// the tile only where the framebuffer's width or height is odd; they are never covered.
class QuadSink {
public:
    virtual ~QuadSink() = default;
    /// Called once for every tile of the grid, covered or not, on the thread that shades it,
    /// before that tile's Shade calls: a sink that clears its pixels here writes each tile while
    /// it is in cache, instead of the whole frame in a pass of its own.
    virtual void BeginTile(const PixelRect& /*tile*/) {}
    /// Called after a tile's last Shade call, on the same thread: its pixels are final (the
    /// frame's other tiles may still be drawing).
    virtual void EndTile(const PixelRect& /*tile*/) {}
    virtual void Shade(const TriangleSetup& triangle, const QuadList& quads, const PixelRect& tile) = 0;
};

/// The default screen tile side. Frames are the same for any size (D1); 128 was the fastest of
/// 32-256 at 1920x1080 on the reference machine (a sixth fewer bin entries and per-tile
/// calls than 64, and a tile's 256 KB of float pixels still in L2; docs/benchmarks.md, 2026-12-22).
inline constexpr int kDefaultTileSize = 128;

struct RasterOptions {
    /// Side of the square screen tiles in pixels: even, at least 2 (R8), e.g. 16 to 256.
    int tileSize = kDefaultTileSize;
    /// Worker threads; 0 = oneTBB's default (all cores).
    int threads = 0;
    /// Rasterize every triangle with the int64 kernel, even those that fit int32 (R4's test).
    bool forceInt64 = false;
};

/// Integer counts, identical for any thread count (R18 style: merged by addition).
struct RasterStats {
    size_t triangles = 0;        ///< triangles submitted
    size_t int32Triangles = 0;   ///< of them, how many used the int32 kernel
    size_t binEntries = 0;       ///< (tile, triangle) pairs after binning
    size_t quads = 0;            ///< quads handed to the sink
    size_t coveredPixels = 0;    ///< covered pixels handed to the sink (with repeats)
};

/// The tile grid over a width x height framebuffer: tiles in row-major order, each tileSize
/// square, clipped at the right and bottom edges.
struct TileGrid {
    int width = 0, height = 0, tileSize = 0, tilesX = 0, tilesY = 0;
    TileGrid(int width, int height, int tileSize);
    int Count() const { return tilesX * tilesY; }
    PixelRect Tile(int index) const;
};

/// Order-preserving binning (R7): bins[t] lists, in increasing order, the indices into
/// `triangles` of those whose bounds meet tile t and that are not outside one of their edges
/// over the whole tile (an exact test, so it never drops a covered pixel).
std::vector<std::vector<uint32_t>> BinTriangles(std::span<const TriangleSetup> triangles, const TileGrid& grid);

/// Rasterizes the triangles (set up for this width x height) in order and shades them through
/// `sink`. Runs under ScopedFpEnvironment on every worker (R23). Deterministic (D1).
/// `binMs` (optional) receives the wall-clock time binning took, for reports only.
RasterStats Rasterize(std::span<const TriangleSetup> triangles, int width, int height,
                      const RasterOptions& options, QuadSink& sink, double* binMs = nullptr);

}  // namespace softcam::raster
