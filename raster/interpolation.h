// Attribute interpolation from exact edge values (RASTER_RULES R6; DECISIONS D4;
// docs/rasterizer.md "Interpolation"), as a Highway SIMD kernel with dynamic dispatch and the
// scalar reference it must equal bit for bit on every target (R9, R22).
//
// For pixel p of a triangle, with the triangle's edge values E_i (int64, exact; E_i / doubleArea
// is vertex i's barycentric weight) shifted right by the triangle's `shift` so that they fit
// int32 (e_i = float(int32(E_i >> shift)): one exact-rounded int32 -> float conversion, the same
// on every target; the shift cancels in the ratio below):
//
//     den = (e0 * r0 + e1 * r1) + e2 * r2
//     u   = ((e0 * pu0 + e1 * pu1) + e2 * pu2) / den        (IEEE division)
//     v   = ((e0 * pv0 + e1 * pv1) + e2 * pv2) / den
//     qu  = NearestInt(u * 256),  qv = NearestInt(v * 256)  (ties to even, under ScopedFpEnvironment)
//
// every product and sum a separate float operation in exactly this order (no FMA). Both entry
// points set ScopedFpEnvironment themselves, so the caller's MXCSR (rounding mode, FTZ/DAZ) does
// not matter (R23). For a pixel inside the triangle (all e_i >= 0, r_i > 0) the result is within
// 0.5 + 256 * 9 * 2^-24 * max|f_i| of 256 times the exact interpolant of these planes (4 roundings
// per sum term, 1 per division; tests/raster/interpolation_test.cpp): at most 1 for |f_i| <= 2^11,
// about 1.07 at D4's 2^12. At a vertex (e = (A, 0, 0)) it is NearestInt(f_i * 256) unless f_i * 256
// lies within about |f_i * 256| * 2^-22 of a half-integer. Perspective-correct
// interpolation uses r_i = 1/w_i and p_i = f_i / w_i; screen-linear interpolation r_i = 1 and
// p_i = f_i (VK [triangle_perspective_interpolation] with the 2·area factor cancelled). The
// attributes f_i are the vertices' float texture-coordinate offsets from the triangle's integer
// origin (D4), so qu, qv are offsets in 1/256 units.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>

#include "raster/setup.h"

namespace softcam::raster {

/// Per-triangle constants of the kernel.
struct AttributePlanes {
    std::array<float, 3> r{1, 1, 1};   ///< 1/w_i, or 1 for screen-linear
    std::array<float, 3> pu{};         ///< u_i * r_i
    std::array<float, 3> pv{};         ///< v_i * r_i
};

/// Interpolates n pixels: e0, e1, e2 are the shifted edge values (SoA), qu/qv receive the
/// quantised offsets. u * 256 and v * 256 are clamped to [-2^30, 2^30] before rounding (so
/// +-Inf, e.g. den = 0 with a nonzero numerator, gives +-2^30), and a NaN (0/0 at e = (0, 0, 0)
/// or where den cancels to 0 together with the numerator, or Inf - Inf from overflowing planes;
/// only helpers far outside a clipped triangle can get there) gives 0, so the result is always
/// defined and the same on every target. Buffers may be unaligned; exactly n elements are read
/// and written (a partial last vector is handled without changing the formulas, R9). No
/// allocation. Dispatches to the best Highway target, or the one tests select.
void InterpolateTexcoords(const AttributePlanes& planes, const int32_t* e0, const int32_t* e1,
                          const int32_t* e2, size_t n, int32_t* qu, int32_t* qv);
/// The scalar reference: the formulas above written directly, one pixel at a time.
void InterpolateTexcoordsScalar(const AttributePlanes& planes, const int32_t* e0, const int32_t* e1,
                                const int32_t* e2, size_t n, int32_t* qu, int32_t* qv);

/// A triangle's edge functions at quad origins, modulo 2^32: E_i at pixel (x, y) is
/// atOrigin_i + x stepX_i + y stepY_i (EdgeFunction::AtPixel: stepX = 256 a, stepY = 256 b,
/// atOrigin = 128 a + 128 b + c). Wrapping uint32 arithmetic gives E_i exactly wherever E_i fits
/// int32, which is what a shift of 0 (EdgeShiftFor) guarantees over the triangle's widened bounds.
struct QuadEdgeEquations {
    std::array<uint32_t, 3> atOrigin{}, stepX{}, stepY{};
};
QuadEdgeEquations QuadEdgeEquationsOf(const TriangleSetup& triangle);
/// The three edge values of every pixel of `quads` quads with P0 at (x[k], y[k]): e_i[4 k + p] =
/// E_i at pixel p of quad k (P0 (x, y), P1 (x+1, y), P2 (x, y+1), P3 (x+1, y+1)), the layout
/// InterpolateTexcoords reads. Only for triangles of shift 0 (above); exact there. Exactly
/// 4 * quads elements of each e_i are written. Dispatches like InterpolateTexcoords.
void QuadPixelEdges(const QuadEdgeEquations& equations, const int32_t* x, const int32_t* y, size_t quads,
                    int32_t* e0, int32_t* e1, int32_t* e2);
/// Its scalar reference: EdgeFunction::AtPixel in int64, narrowed.
void QuadPixelEdgesScalar(const TriangleSetup& triangle, const int32_t* x, const int32_t* y, size_t quads,
                          int32_t* e0, int32_t* e1, int32_t* e2);
/// The smallest right shift s >= 0 with (maxAbsEdge >> s) < 2^30, so that every E of a triangle
/// whose edge values are bounded by maxAbsEdge in magnitude fits int32 with a margin after the
/// (arithmetic, flooring) shift: E >> s lies in [-2^30, 2^30). 0 for maxAbsEdge <= 0.
int EdgeShiftFor(int64_t maxAbsEdge);
/// A triangle's shift: EdgeShiftFor of the largest |E| the shader can meet, at the corners of
/// its bounds widened by the quad alignment (helper pixels), where a linear function takes its
/// extremes. 0 is QuadPixelEdges' condition.
int TriangleEdgeShift(const TriangleSetup& triangle);

}  // namespace softcam::raster
