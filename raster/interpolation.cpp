// The attribute interpolation kernel (R6), compiled once per Highway target (D25) through the
// foreach_target re-inclusion pattern (STYLE C2), with its scalar reference below.
//
// Lanes are pixels: lane k of a vector holds pixel i + k. Each lane converts its three edge
// values, forms den and the two numerators with separate Mul and Add in the header's order,
// divides (IEEE Div) and quantises, so every lane does exactly what the scalar reference does for
// that pixel, whatever the lane count (R9). Only ConvertTo, Mul, Add, Div, Eq, IfThenElseZero,
// Min and Max (on NaN-free data only) and NearestInt are used: nothing R21 bans, and all of it
// exists on HWY_SCALAR (the g++ 12 fallback) and EMU128. QuadPixelEdges (below) has quads for
// lanes and uses only integer ops: uint32 Mul and Add, BitCast, LoadU and StoreInterleaved4.
#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "raster/interpolation.cpp"
#include <hwy/foreach_target.h>  // IWYU pragma: keep
#include <hwy/highway.h>

#include "raster/interpolation.h"

#ifndef SOFTCAM_RASTER_INTERPOLATION_CONSTANTS
#define SOFTCAM_RASTER_INTERPOLATION_CONSTANTS
namespace softcam::raster {
namespace {
// u * 256 and v * 256 are clamped to [-kQuantLimit, kQuantLimit] before rounding (header).
constexpr float kQuantScale = 256.0f;
constexpr float kQuantLimit = 1073741824.0f;  // 2^30
}  // namespace
}  // namespace softcam::raster
#endif

HWY_BEFORE_NAMESPACE();
namespace softcam::raster {
namespace HWY_NAMESPACE {
namespace hn = hwy::HWY_NAMESPACE;

// The per-triangle constants, broadcast once per call.
template <class DF>
struct PlaneVectors {
    hn::Vec<DF> r0, r1, r2, pu0, pu1, pu2, pv0, pv1, pv2;
    hn::Vec<DF> scale, low, high;
};

// x * 256, made defined, clamped and rounded to nearest even (NearestInt rounds in the MXCSR
// mode, which the public entry point fixed to RNE). NaN fails Eq(x, x) and becomes 0 *before*
// Min/Max see it, since their NaN results differ across targets (R21); +-Inf is clamped to
// +-2^30 like any other large value. HWY_SCALAR's and EMU128's NearestInt is emulated
// (trunc(x +- 0.5) with a ties-to-even fix); checked exhaustively, it equals cvtss2si for every
// float in [-2^30, 2^30] under RNE, including ties and the floats next to +-0.5.
template <class DF>
HWY_INLINE hn::Vec<hn::RebindToSigned<DF>> Quantise(const PlaneVectors<DF>& c, hn::Vec<DF> x) {
    const hn::Vec<DF> scaled = hn::Mul(x, c.scale);
    const hn::Vec<DF> defined = hn::IfThenElseZero(hn::Eq(scaled, scaled), scaled);
    return hn::NearestInt(hn::Min(hn::Max(defined, c.low), c.high));
}

// The header's formulas on one vector of pixels, every product and sum a separate operation.
// int32 -> float rounds in the MXCSR mode (RNE here), exactly as float(e) does.
template <class DF, class VI = hn::Vec<hn::RebindToSigned<DF>>>
HWY_INLINE void Interpolate(DF df, const PlaneVectors<DF>& c, VI e0, VI e1, VI e2, VI* qu, VI* qv) {
    const hn::Vec<DF> f0 = hn::ConvertTo(df, e0);
    const hn::Vec<DF> f1 = hn::ConvertTo(df, e1);
    const hn::Vec<DF> f2 = hn::ConvertTo(df, e2);
    const hn::Vec<DF> den = hn::Add(hn::Add(hn::Mul(f0, c.r0), hn::Mul(f1, c.r1)), hn::Mul(f2, c.r2));
    const hn::Vec<DF> numU = hn::Add(hn::Add(hn::Mul(f0, c.pu0), hn::Mul(f1, c.pu1)), hn::Mul(f2, c.pu2));
    const hn::Vec<DF> numV = hn::Add(hn::Add(hn::Mul(f0, c.pv0), hn::Mul(f1, c.pv1)), hn::Mul(f2, c.pv2));
    *qu = Quantise(c, hn::Div(numU, den));
    *qv = Quantise(c, hn::Div(numV, den));
}

// A whole vector of pixels starting at offset i.
template <class DF>
HWY_INLINE void InterpolateAt(DF df, const PlaneVectors<DF>& c, const int32_t* e0, const int32_t* e1,
                              const int32_t* e2, size_t i, int32_t* qu, int32_t* qv) {
    const hn::RebindToSigned<DF> di;
    hn::Vec<decltype(di)> u, v;
    Interpolate(df, c, hn::LoadU(di, e0 + i), hn::LoadU(di, e1 + i), hn::LoadU(di, e2 + i), &u, &v);
    hn::StoreU(u, di, qu + i);
    hn::StoreU(v, di, qv + i);
}

template <class DF>
HWY_INLINE PlaneVectors<DF> BroadcastPlanes(DF df, const AttributePlanes& planes) {
    return {hn::Set(df, planes.r[0]),  hn::Set(df, planes.r[1]),  hn::Set(df, planes.r[2]),
            hn::Set(df, planes.pu[0]), hn::Set(df, planes.pu[1]), hn::Set(df, planes.pu[2]),
            hn::Set(df, planes.pv[0]), hn::Set(df, planes.pv[1]), hn::Set(df, planes.pv[2]),
            hn::Set(df, kQuantScale),  hn::Set(df, -kQuantLimit), hn::Set(df, kQuantLimit)};
}

void InterpolateTexcoordsKernel(const AttributePlanes& planes, const int32_t* e0, const int32_t* e1,
                                const int32_t* e2, size_t n, int32_t* qu, int32_t* qv) {
    using DF = hn::ScalableTag<float>;
    const DF df;
    const size_t lanes = hn::Lanes(df);
    const PlaneVectors<DF> c = BroadcastPlanes(df, planes);
    size_t i = 0;
    for (; i + lanes <= n; i += lanes) InterpolateAt(df, c, e0, e1, e2, i, qu, qv);
    if (i == n) return;
    // The partial last vector (Highway 1.0.3 has no LoadN/StoreN), with the same per-lane formulas
    // (R9), reading and writing exactly the remaining n - i elements.
#if !HWY_MEM_OPS_MIGHT_FAULT || HWY_TARGET == HWY_AVX2
    // AVX3, AVX3_DL and AVX2: masked loads and stores, which never access the memory of masked-off
    // lanes. (Highway 1.0.3 leaves HWY_MEM_OPS_MIGHT_FAULT set on AVX2, but its 32-bit MaskedLoad
    // and BlendedStore there are vpmaskmovd, which the architecture guarantees not to touch
    // masked-off elements.) Those lanes load e = 0 (0/0 -> NaN -> 0) and are not stored.
    const hn::RebindToSigned<DF> di;
    const auto valid = hn::FirstN(di, n - i);
    hn::Vec<decltype(di)> u, v;
    Interpolate(df, c, hn::MaskedLoad(valid, di, e0 + i), hn::MaskedLoad(valid, di, e1 + i),
                hn::MaskedLoad(valid, di, e2 + i), &u, &v);
    hn::BlendedStore(u, valid, di, qu + i);
    hn::BlendedStore(v, valid, di, qv + i);
#else
    // SSE4, SSSE3, EMU128: MaskedLoad loads the whole vector and BlendedStore rewrites it, so the
    // rest goes one lane at a time (HWY_SCALAR has one lane and never gets here).
    using D1 = hn::CappedTag<float, 1>;
    const D1 d1;
    const PlaneVectors<D1> c1 = BroadcastPlanes(d1, planes);
    for (; i < n; ++i) InterpolateAt(d1, c1, e0, e1, e2, i, qu, qv);
#endif
}

// QuadPixelEdges: lanes are quads. Each edge's value at the quads' P0 in wrapping uint32 Mul and
// Add (exact where the value fits int32, header), then P1..P3 one step away, interleaved so that
// a quad's four pixels are adjacent. The last partial vector goes quad by quad, the same
// arithmetic in scalar uint32.
void QuadPixelEdgesKernel(const QuadEdgeEquations& equations, const int32_t* HWY_RESTRICT x,
                          const int32_t* HWY_RESTRICT y, size_t quads, int32_t* HWY_RESTRICT e0,
                          int32_t* HWY_RESTRICT e1, int32_t* HWY_RESTRICT e2) {
    const hn::ScalableTag<uint32_t> du;
    const hn::RebindToSigned<decltype(du)> di;
    using V = hn::Vec<decltype(du)>;
    const size_t lanes = hn::Lanes(du);
    uint32_t* const out[3] = {reinterpret_cast<uint32_t*>(e0), reinterpret_cast<uint32_t*>(e1),
                              reinterpret_cast<uint32_t*>(e2)};
    V atOrigin[3], stepX[3], stepY[3], stepXY[3];
    for (int i = 0; i < 3; ++i) {
        atOrigin[i] = hn::Set(du, equations.atOrigin[size_t(i)]);
        stepX[i] = hn::Set(du, equations.stepX[size_t(i)]);
        stepY[i] = hn::Set(du, equations.stepY[size_t(i)]);
        stepXY[i] = hn::Add(stepX[i], stepY[i]);
    }
    size_t q = 0;
    for (; q + lanes <= quads; q += lanes) {
        const V qx = hn::BitCast(du, hn::LoadU(di, x + q));
        const V qy = hn::BitCast(du, hn::LoadU(di, y + q));
        for (int i = 0; i < 3; ++i) {
            const V p0 = hn::Add(hn::Add(hn::Mul(qx, stepX[i]), hn::Mul(qy, stepY[i])), atOrigin[i]);
            hn::StoreInterleaved4(p0, hn::Add(p0, stepX[i]), hn::Add(p0, stepY[i]), hn::Add(p0, stepXY[i]), du,
                                  out[i] + 4 * q);
        }
    }
    for (; q < quads; ++q) {
        for (size_t i = 0; i < 3; ++i) {
            const uint32_t p0 = uint32_t(x[q]) * equations.stepX[i] + uint32_t(y[q]) * equations.stepY[i] +
                                equations.atOrigin[i];
            uint32_t* const pixel = out[i] + 4 * q;
            pixel[0] = p0;
            pixel[1] = p0 + equations.stepX[i];
            pixel[2] = p0 + equations.stepY[i];
            pixel[3] = p0 + equations.stepX[i] + equations.stepY[i];
        }
    }
}

}  // namespace HWY_NAMESPACE
}  // namespace softcam::raster
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
#include <xmmintrin.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdlib>

#include "core/fp_env.h"

namespace softcam::raster {

HWY_EXPORT(InterpolateTexcoordsKernel);
HWY_EXPORT(QuadPixelEdgesKernel);

void InterpolateTexcoords(const AttributePlanes& planes, const int32_t* e0, const int32_t* e1,
                          const int32_t* e2, size_t n, int32_t* qu, int32_t* qv) {
    if (n == 0) return;
    const ScopedFpEnvironment fpEnvironment;  // RNE and no FTZ/DAZ, whatever the caller set (R23)
    HWY_DYNAMIC_DISPATCH(InterpolateTexcoordsKernel)(planes, e0, e1, e2, n, qu, qv);
}

namespace {
// NaN -> 0, clamp to [-2^30, 2^30], round to nearest even (cvtss2si in the RNE mode that
// ScopedFpEnvironment set: the instruction the x86 targets' NearestInt uses).
int32_t QuantiseScalar(float x) {
    float scaled = x * kQuantScale;
    if (std::isnan(scaled)) scaled = 0.0f;
    scaled = std::clamp(scaled, -kQuantLimit, kQuantLimit);
    return _mm_cvtss_si32(_mm_set_ss(scaled));
}
}  // namespace

void InterpolateTexcoordsScalar(const AttributePlanes& planes, const int32_t* e0, const int32_t* e1,
                                const int32_t* e2, size_t n, int32_t* qu, int32_t* qv) {
    const ScopedFpEnvironment fpEnvironment;
    const auto& r = planes.r;
    const auto& pu = planes.pu;
    const auto& pv = planes.pv;
    for (size_t i = 0; i < n; ++i) {
        const float f0 = float(e0[i]), f1 = float(e1[i]), f2 = float(e2[i]);
        const float den = (f0 * r[0] + f1 * r[1]) + f2 * r[2];
        const float u = ((f0 * pu[0] + f1 * pu[1]) + f2 * pu[2]) / den;
        const float v = ((f0 * pv[0] + f1 * pv[1]) + f2 * pv[2]) / den;
        qu[i] = QuantiseScalar(u);
        qv[i] = QuantiseScalar(v);
    }
}

int TriangleEdgeShift(const TriangleSetup& t) {
    int64_t m = 0;
    const int xs[2] = {t.bounds.x0 - 2, t.bounds.x1 + 1}, ys[2] = {t.bounds.y0 - 2, t.bounds.y1 + 1};
    for (const EdgeFunction& e : t.edge)
        for (const int x : xs)
            for (const int y : ys) m = std::max(m, std::abs(e.AtPixel(x, y)));
    return EdgeShiftFor(m);
}

QuadEdgeEquations QuadEdgeEquationsOf(const TriangleSetup& triangle) {
    QuadEdgeEquations equations;
    for (size_t i = 0; i < 3; ++i) {
        const EdgeFunction& e = triangle.edge[i];
        // int64 (exact), then reduced modulo 2^32.
        equations.atOrigin[i] = uint32_t(uint64_t(e.AtPixel(0, 0)));
        equations.stepX[i] = uint32_t(uint64_t(e.StepX()));
        equations.stepY[i] = uint32_t(uint64_t(e.StepY()));
    }
    return equations;
}

void QuadPixelEdges(const QuadEdgeEquations& equations, const int32_t* x, const int32_t* y, size_t quads,
                    int32_t* e0, int32_t* e1, int32_t* e2) {
    if (quads == 0) return;
    HWY_DYNAMIC_DISPATCH(QuadPixelEdgesKernel)(equations, x, y, quads, e0, e1, e2);
}

void QuadPixelEdgesScalar(const TriangleSetup& triangle, const int32_t* x, const int32_t* y, size_t quads,
                          int32_t* e0, int32_t* e1, int32_t* e2) {
    int32_t* const out[3] = {e0, e1, e2};
    for (size_t q = 0; q < quads; ++q) {
        for (int p = 0; p < 4; ++p) {
            for (size_t i = 0; i < 3; ++i) {
                out[i][4 * q + size_t(p)] = int32_t(triangle.edge[i].AtPixel(x[q] + (p & 1), y[q] + (p >> 1)));
            }
        }
    }
}

int EdgeShiftFor(int64_t maxAbsEdge) {
    // (m >> s) < 2^30 iff m has at most 30 + s significant bits.
    if (maxAbsEdge <= 0) return 0;
    return std::max(0, int(std::bit_width(uint64_t(maxAbsEdge))) - 30);
}

}  // namespace softcam::raster
#endif  // HWY_ONCE
