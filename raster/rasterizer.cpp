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
    std::vector<QuadFragment> quads;
    RasterStats stats;
};

void RasterizeTriangleInTile(const TriangleSetup& t, const PixelRect& tile, bool forceInt64,
                             TileWorker& worker, QuadSink& sink) {
    const PixelRect area = Intersect(tile, t.bounds);
    if (area.Empty()) return;
    // Tile origins are even, so aligning down stays inside the tile.
    const int x0 = area.x0 & ~1, y0 = area.y0 & ~1;
    const size_t quadCount = size_t(area.x1 - x0 + 1) / 2;
    const bool useInt32 = t.fitsInt32 && !forceInt64;

    // Every quad of the area is written to the next free slot and the count advances only for
    // those with a covered pixel: testing each mask instead mispredicted at every edge of a small
    // triangle. The slots grow once per worker (a QuadFragment's members are zeroed on resize).
    const size_t rows = size_t(area.y1 - y0 + 1) / 2;
    QuadFragment* const slots = ScratchOf(worker.quads, rows * quadCount);
    // Every quad row's masks in one call (its constants set up once per triangle and tile).
    const QuadRowEdges<int64_t> first = MakeQuadRowEdges(t, x0, y0);
    const size_t stride = QuadMaskCapacity(quadCount);
    uint8_t* const rowMasks = ScratchOf(worker.masks, rows * stride);
    if (useInt32) {
        QuadRowsCoverage(NarrowQuadRowEdges(first), rows, quadCount, stride, rowMasks);
    } else {
        QuadRowsCoverage(first, rows, quadCount, stride, rowMasks);
    }
    size_t count = 0;
    for (size_t r = 0; r < rows; ++r) {
        const int y = y0 + 2 * int(r);
        // The tile scissor: pixels beyond an odd framebuffer edge belong to no tile.
        const unsigned rowScissor = y + 1 < tile.y1 ? 0b1111u : 0b0011u;
        // P0's edge values as three scalars, not an array: GCC kept the array on the stack and
        // its every step went through memory (perf: a quarter of this loop's time on that load).
        const int64_t down = 2 * int64_t(r);
        int64_t e0 = first.start[0] + down * first.stepY[0], e1 = first.start[1] + down * first.stepY[1],
                e2 = first.start[2] + down * first.stepY[2];
        const int64_t step0 = 2 * first.stepX[0], step1 = 2 * first.stepX[1], step2 = 2 * first.stepX[2];
        const uint8_t* const masks = rowMasks + r * stride;
        size_t covered = 0;
        for (size_t q = 0; q < quadCount; ++q) {
            const int x = x0 + 2 * int(q);
            const unsigned scissor = x + 1 < tile.x1 ? rowScissor : rowScissor & 0b0101u;
            const uint8_t mask = uint8_t(masks[q] & scissor);
            QuadFragment& quad = slots[count];
            quad.x = x;
            quad.y = y;
            quad.mask = mask;
            quad.edgeAtP0 = {e0, e1, e2};
            e0 += step0;
            e1 += step1;
            e2 += step2;
            count += mask != 0;
            // The baseline x86-64 build has no POPCNT: std::popcount would be a libgcc call.
            covered += size_t((mask & 1) + ((mask >> 1) & 1) + ((mask >> 2) & 1) + (mask >> 3));
        }
        worker.stats.coveredPixels += covered;
    }
    if (count == 0) return;
    worker.stats.quads += count;
    sink.Shade(t, std::span<const QuadFragment>(slots, count), tile);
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
