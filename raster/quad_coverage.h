// The coverage kernel: which pixels of a row of 2x2 quads lie inside a triangle (RASTER_RULES
// R4, R5, R8), as a Highway SIMD kernel with dynamic dispatch and the scalar reference it must
// equal bit for bit on every target (R9, R22, STYLE C2/C3). docs/rasterizer.md describes it.
//
// A quad row is two pixel rows y, y+1 (y even) and quads q = 0..count-1 whose top-left pixel P0
// is at x0 + 2q (x0 even). Quad pixels: P0 (x, y), P1 (x+1, y), P2 (x, y+1), P3 (x+1, y+1).
// The mask of quad q has bit p set when pixel Pp is inside all three edges.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>

#include "raster/setup.h"

namespace softcam::raster {

/// The three edge functions along one quad row, in the lane type T (int32 or int64).
template <typename T>
struct QuadRowEdges {
    std::array<T, 3> start{};      ///< E at P0 of quad 0
    std::array<T, 3> stepX{};      ///< E(x+1, y) - E(x, y) = 256 a
    std::array<T, 3> stepY{};      ///< E(x, y+1) - E(x, y) = 256 b
    std::array<T, 3> threshold{};  ///< inside iff E > threshold (-1 on top-left edges, else 0)
};

/// The row's edges for quads starting at pixel (x0, y), exact in int64.
QuadRowEdges<int64_t> MakeQuadRowEdges(const TriangleSetup& triangle, int x0, int y);
/// The same narrowed to int32; only valid when triangle.fitsInt32 and the row lies inside the
/// triangle's quad-aligned bounds (the conditions under which the int32 kernel is exact).
QuadRowEdges<int32_t> NarrowQuadRowEdges(const QuadRowEdges<int64_t>& edges);

/// How many bytes a mask buffer for `quadCount` quads must hold: the kernel stores whole vectors
/// (STYLE C4: padded rows, no tail), up to kMaxQuadsPerVector quads at a time.
constexpr size_t QuadMaskCapacity(size_t quadCount) {
    return (quadCount + kMaxQuadsPerVector - 1) / kMaxQuadsPerVector * kMaxQuadsPerVector;
}

/// Coverage masks of `quadCount` quads into masks[0, quadCount); bytes up to
/// QuadMaskCapacity(quadCount) may be overwritten. Dispatches to the best Highway target (or the
/// one tests select). Thread-safe, no allocation.
void QuadRowCoverage(const QuadRowEdges<int64_t>& edges, size_t quadCount, uint8_t* masks);
/// The int32 kernel: twice the lanes. Only for rows that satisfy NarrowQuadRowEdges' conditions.
void QuadRowCoverage(const QuadRowEdges<int32_t>& edges, size_t quadCount, uint8_t* masks);
/// The same for `rows` quad rows of a triangle at once, two pixel rows apart: row r starts at
/// edges.start + r * 2 * edges.stepY and its masks go to masks + r * stride, stride at least
/// QuadMaskCapacity(quadCount) (each row as QuadRowCoverage writes it). For int32 edges, every
/// row must satisfy NarrowQuadRowEdges' conditions.
void QuadRowsCoverage(const QuadRowEdges<int64_t>& edges, size_t rows, size_t quadCount, size_t stride,
                      uint8_t* masks);
void QuadRowsCoverage(const QuadRowEdges<int32_t>& edges, size_t rows, size_t quadCount, size_t stride,
                      uint8_t* masks);

/// The covered quads of `rows` rows of masks (as QuadRowsCoverage writes them: row r's quad q at
/// masks[r * stride + q], P0 at (x0 + 2q, y0 + 2r)), in row-major order, with the tile scissor
/// applied: a pixel at x >= xLimit or y >= yLimit is cleared (the tile's right and bottom edges;
/// they cut a quad only at an odd framebuffer edge), and quads left with no pixel are dropped.
/// Writes the kept quads' P0 and masks to x, y and quadMasks and returns how many; each array
/// must hold rows * quadCount + kMaxQuadsPerVector elements (whole vectors are stored, and
/// QuadList promises readable elements past the count). Mask bytes up to QuadMaskCapacity of
/// each row are read. `coveredPixels` receives the kept masks' set bits. Dispatches as above.
struct CompactedQuads {
    size_t quads = 0;
    size_t coveredPixels = 0;
};
CompactedQuads CompactQuads(const uint8_t* masks, size_t rows, size_t quadCount, size_t stride, int x0, int y0,
                            int xLimit, int yLimit, int32_t* x, int32_t* y, uint8_t* quadMasks);
/// Its scalar reference: writes exactly the kept quads.
CompactedQuads CompactQuadsScalar(const uint8_t* masks, size_t rows, size_t quadCount, size_t stride, int x0,
                                  int y0, int xLimit, int yLimit, int32_t* x, int32_t* y, uint8_t* quadMasks);

/// The scalar references: the same rule written directly, each pixel's edge values evaluated in
/// int64 from the row's start. Writes exactly masks[0, quadCount).
void QuadRowCoverageScalar(const QuadRowEdges<int64_t>& edges, size_t quadCount, uint8_t* masks);
void QuadRowCoverageScalar(const QuadRowEdges<int32_t>& edges, size_t quadCount, uint8_t* masks);

}  // namespace softcam::raster
