#include "raster/rasterizer.h"

#include <chrono>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <bit>

#include "core/check.h"
#include "core/fp_env.h"
#include "raster/arena.h"
#include "raster/quad_coverage.h"
#include "raster/scratch.h"

namespace softcam::raster {

TileGrid::TileGrid(int w, int h, int size) : width(w), height(h), tileSize(size) {
    SOFTCAM_CHECK(w >= 1 && w <= kMaxFramebufferSide && h >= 1 && h <= kMaxFramebufferSide);
    // Even tile sizes keep every tile origin even, so quads never straddle tiles (R8).
    SOFTCAM_CHECK(size >= 2 && size % 2 == 0);
    tilesX = (w + size - 1) / size;
    tilesY = (h + size - 1) / size;
}

PixelRect TileGrid::Tile(int index) const {
    const int tx = index % tilesX, ty = index / tilesX;
    return {tx * tileSize, ty * tileSize, std::min(width, (tx + 1) * tileSize), std::min(height, (ty + 1) * tileSize)};
}

namespace {

// Whether some pixel centre of `rect` may be inside every edge: for each edge, the largest value
// over the rectangle is at the corner the edge's gradient points to. Exact, so a triangle is only
// rejected where it covers nothing.
bool MayCover(const TriangleSetup& t, const PixelRect& rect) {
    for (const EdgeFunction& e : t.edge) {
        const int x = e.a > 0 ? rect.x1 - 1 : rect.x0;
        const int y = e.b > 0 ? rect.y1 - 1 : rect.y0;
        if (!e.Covers(e.AtPixel(x, y))) return false;
    }
    return true;
}

PixelRect Intersect(const PixelRect& a, const PixelRect& b) {
    return {std::max(a.x0, b.x0), std::max(a.y0, b.y0), std::min(a.x1, b.x1), std::min(a.y1, b.y1)};
}

// Per-tile work: reusable buffers and the counts this tile contributes.
struct TileWorker {
    std::vector<uint8_t> masks;
    std::vector<int32_t> quadX, quadY;
    std::vector<uint8_t> quadMasks;
    RasterStats stats;
};

void RasterizeTriangleInTile(const TriangleSetup& t, const PixelRect& tile, bool forceInt64,
                             TileWorker& worker, QuadSink& sink) {
    const PixelRect area = Intersect(tile, t.bounds);
    if (area.Empty()) return;
    // Tile origins are even, so aligning down stays inside the tile.
    const int x0 = area.x0 & ~1, y0 = area.y0 & ~1;
    const size_t quadCount = size_t(area.x1 - x0 + 1) / 2;
    const size_t rows = size_t(area.y1 - y0 + 1) / 2;
    const bool useInt32 = t.fitsInt32 && !forceInt64;

    // Every quad row's masks in one call (its constants set up once per triangle and tile), then
    // the covered quads gathered from them into the sink's arrays with the tile scissor: both
    // SIMD kernels. (The gathering was a scalar loop that wrote a 40-byte record for every quad
    // of the area, covered or not; it and its reading back in the sink took as long as the
    // texture filter.)
    const QuadRowEdges<int64_t> first = MakeQuadRowEdges(t, x0, y0);
    const size_t stride = QuadMaskCapacity(quadCount);
    uint8_t* const rowMasks = ScratchOf(worker.masks, rows * stride);
    if (useInt32) {
        QuadRowsCoverage(NarrowQuadRowEdges(first), rows, quadCount, stride, rowMasks);
    } else {
        QuadRowsCoverage(first, rows, quadCount, stride, rowMasks);
    }
    const size_t capacity = rows * quadCount + kMaxQuadsPerVector;
    int32_t* const x = ScratchOf(worker.quadX, capacity);
    int32_t* const y = ScratchOf(worker.quadY, capacity);
    uint8_t* const masks = ScratchOf(worker.quadMasks, capacity);
    const CompactedQuads kept = CompactQuads(rowMasks, rows, quadCount, stride, x0, y0, tile.x1, tile.y1, x, y, masks);
    if (kept.quads == 0) return;
    worker.stats.quads += kept.quads;
    worker.stats.coveredPixels += kept.coveredPixels;
    sink.Shade(t, QuadList{x, y, masks, kept.quads}, tile);
}

}  // namespace

std::vector<std::vector<uint32_t>> BinTriangles(std::span<const TriangleSetup> triangles, const TileGrid& grid) {
    std::vector<std::vector<uint32_t>> bins(size_t(grid.Count()));
    for (size_t i = 0; i < triangles.size(); ++i) {
        const TriangleSetup& t = triangles[i];
        if (t.bounds.Empty()) continue;
        const int tx0 = t.bounds.x0 / grid.tileSize, tx1 = (t.bounds.x1 - 1) / grid.tileSize;
        const int ty0 = t.bounds.y0 / grid.tileSize, ty1 = (t.bounds.y1 - 1) / grid.tileSize;
        for (int ty = ty0; ty <= ty1; ++ty) {
            for (int tx = tx0; tx <= tx1; ++tx) {
                const int tile = ty * grid.tilesX + tx;
                // Appending in triangle order is what preserves submission order (R7).
                if (MayCover(t, Intersect(grid.Tile(tile), t.bounds))) bins[size_t(tile)].push_back(uint32_t(i));
            }
        }
    }
    return bins;
}

RasterStats Rasterize(std::span<const TriangleSetup> triangles, int width, int height,
                      const RasterOptions& options, QuadSink& sink, double* binMs) {
    ScopedFpEnvironment fp;
    const TileGrid grid(width, height, options.tileSize);
    for (const TriangleSetup& t : triangles) {
        SOFTCAM_CHECK(t.bounds.x1 <= width && t.bounds.y1 <= height);  // set up for this framebuffer
    }
    const auto binStart = std::chrono::steady_clock::now();
    const std::vector<std::vector<uint32_t>> bins = BinTriangles(triangles, grid);
    if (binMs) *binMs = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - binStart).count();

    std::vector<RasterStats> tileStats(size_t(grid.Count()));
    const auto run = [&] {
        tbb::parallel_for(tbb::blocked_range<int>(0, grid.Count(), 1), [&](const tbb::blocked_range<int>& range) {
            ScopedFpEnvironment workerFp;
            // One per thread, kept across tiles and frames: a worker per range (often one tile)
            // allocated and zero-filled its buffers anew for every tile.
            thread_local TileWorker worker;
            for (int tile = range.begin(); tile < range.end(); ++tile) {
                worker.stats = {};
                const PixelRect rect = grid.Tile(tile);
                sink.BeginTile(rect);
                for (const uint32_t index : bins[size_t(tile)]) {
                    RasterizeTriangleInTile(triangles[index], rect, options.forceInt64, worker, sink);
                }
                // The tile's counts first: should EndTile start TBB work, this thread may take
                // another tile meanwhile, which resets the worker.
                tileStats[size_t(tile)] = worker.stats;
                sink.EndTile(rect);
            }
        });
    };
    RunWithThreads(options.threads, run);

    RasterStats stats;
    stats.triangles = triangles.size();
    for (const TriangleSetup& t : triangles) stats.int32Triangles += (t.fitsInt32 && !options.forceInt64) ? 1 : 0;
    for (const std::vector<uint32_t>& bin : bins) stats.binEntries += bin.size();
    for (const RasterStats& s : tileStats) {
        stats.quads += s.quads;
        stats.coveredPixels += s.coveredPixels;
    }
    return stats;
}

}  // namespace softcam::raster
