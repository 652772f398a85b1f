// The display-encode kernel (display_kernel.h), compiled once per Highway target (D25) through
// the foreach_target re-inclusion pattern (STYLE C2). Lanes are pixels. Operations: float Mul,
// Add, Sub, Div, Floor, compares, IfThenElse, ConvertTo, integer ops and the curve's S[e] by
// GatherIndex or TableLookupLanes; Min/Max only after NaN has been replaced (RASTER_RULES R21).
// Every result is a correctly rounded IEEE operation in a fixed order, so every target and the
// scalar reference give the same bits.
#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "tonemap/display_kernel.cpp"
#include <hwy/foreach_target.h>  // IWYU pragma: keep
#include <hwy/highway.h>

#include <type_traits>

#include "tonemap/display_kernel.h"

#ifndef SOFTCAM_TONEMAP_DISPLAY_KERNEL_CONSTANTS
#define SOFTCAM_TONEMAP_DISPLAY_KERNEL_CONSTANTS
namespace softcam::tonemap::detail {
inline constexpr float kHuge = 1e30f;          // |colour| clamp before the matrix: keeps it finite
inline constexpr uint32_t kChannelSeed = 0x9e3779b9U;
// Pixels per vector, at most (AVX-512 floats): the tail buffer's size, and how far the dither
// tile's rows run past kDitherPeriod.
inline constexpr size_t kMaxLanes = 16;
/// Hash(y ^ Hash(channel + seed)): the per-row part of the noise's seed.
inline uint32_t RowSeed(uint32_t y, uint32_t channel) { return DitherHash(y ^ DitherHash(channel + kChannelSeed)); }
/// The dither tile's row y mod kDitherPeriod of a channel: DitherNoiseFloat(x, y, channel) at x =
/// 0 .. kDitherPeriod + kMaxLanes - 1 (built once, thread-safe).
const float* DitherTileRow(uint32_t y, uint32_t channel);
}  // namespace softcam::tonemap::detail
#endif

HWY_BEFORE_NAMESPACE();
namespace softcam::tonemap {
namespace HWY_NAMESPACE {
namespace hn = hwy::HWY_NAMESPACE;

using DF = hn::ScalableTag<float>;
using DI = hn::RebindToSigned<DF>;
using VF = hn::Vec<DF>;
using VI = hn::Vec<DI>;

// The noise of the lanes from pixel x on: DitherNoiseFloat's tile row, loaded (the tile's rows
// run kMaxLanes values past kDitherPeriod, repeating its start, so any vector is one load).
HWY_INLINE VF Noise(DF df, const float* HWY_RESTRICT tileRow, uint32_t x) {
    return hn::LoadU(df, tileRow + (x & (kDitherPeriod - 1)));
}

// The kernel's constants, broadcast once per row, as locals the compiler need not reload after
// each store (an 8-bit output may alias the tables and flags). With the channels' interleaved
// Horner steps (Curve3): display_encode_rgba8 1% faster on AVX3, 6% on AVX2, 8% on SSE4
// (docs/benchmarks.md, 2026-12-22).
struct KernelVectors {
    VF matrix[9];
    VF power[kPowerDegree + 1];
    VF window[2];  // S[kScaleWindowBase ..+ 15], in one or two vectors (Scale)
    VF breakLinear, slope, offset, maxCode;
    VI maxCodeI;
    const float* scale;
    bool scaleWindow, linearToe, dither;
};

// kDegree: G's degree, kPowerDegree, or kPowerDegree8 where codes have at most 8 bits.
template <int kDegree>
HWY_INLINE KernelVectors MakeKernelVectors(DF df, const DisplayKernel& k) {
    const CurveTables& t = *k.tables;
    KernelVectors v;
    for (size_t i = 0; i < 9; ++i) v.matrix[i] = hn::Set(df, k.matrix[i]);
    const float* const power = t.Power(kDegree);
    for (size_t i = 0; i <= size_t(kDegree); ++i) v.power[i] = hn::Set(df, power[i]);
    constexpr size_t kLanes = hn::MaxLanes(DF());
    v.scaleWindow = (kLanes == 16 || kLanes == 8) && t.scaleWindow;
    v.window[0] = v.window[1] = hn::Zero(df);
    if (v.scaleWindow) {
        v.window[0] = hn::LoadU(df, t.scale.data() + kScaleWindowBase);
        if constexpr (kLanes == 8) v.window[1] = hn::LoadU(df, t.scale.data() + kScaleWindowBase + 8);
    }
    v.breakLinear = hn::Set(df, t.breakLinear);
    v.slope = hn::Set(df, t.slope);
    v.offset = hn::Set(df, t.offset);
    v.maxCode = hn::Set(df, float(k.maxCode));
    v.maxCodeI = hn::Set(DI(), k.maxCode);
    v.scale = t.scale.data();
    v.linearToe = t.linearToe;
    v.dither = k.dither;
    return v;
}

// S[e]. Where the curve has a linear toe that starts above 2^(kScaleWindowBase - 127) (sRGB,
// Display P3), every value the power segment applies to has e among the window's 16 exponents:
// vectors of 8 or 16 lanes take S from registers by permutes (an exponent below the window
// takes S[base], for a value the toe replaces) instead of a gather. The same S[e] wherever it
// counts; 5% faster on AVX3 and AVX2 (docs/benchmarks.md).
HWY_INLINE VF Scale(DF df, const KernelVectors& kv, VI e) {
    const DI di;
    constexpr size_t kLanes = hn::MaxLanes(DF());
    if constexpr (kLanes == 16 || kLanes == 8) {
        if (kv.scaleWindow) {
            const VI base = hn::Set(di, kScaleWindowBase);
            const VI w = hn::Sub(hn::Max(e, base), base);  // 0..15: e <= 127
            if constexpr (kLanes == 16) {
                return hn::TableLookupLanes(kv.window[0], hn::IndicesFromVec(df, w));
            } else {
                const auto low = hn::IndicesFromVec(df, hn::And(w, hn::Set(di, 7)));
                const VF fromLow = hn::TableLookupLanes(kv.window[0], low);
                const VF fromHigh = hn::TableLookupLanes(kv.window[1], low);
                return hn::IfThenElse(hn::RebindMask(df, hn::Gt(w, hn::Set(di, 7))), fromHigh, fromLow);
            }
        }
    }
    return hn::GatherIndex(df, kv.scale, e);
}

// The curve of the three channels' v in [0, 1], +0 not -0 (the caller adds +0). The channels'
// Horner steps interleave: three independent chains of dependent Mul and Add.
template <int kDegree>
HWY_INLINE void Curve3(DF df, const KernelVectors& kv, const VF v[3], VF out[3]) {
    const DI di;
    VI e[3];
    VF x[3], g[3];
    for (int c = 0; c < 3; ++c) {
        const VI bits = hn::BitCast(di, v[c]);
        e[c] = hn::Min(hn::ShiftRight<23>(bits), hn::Set(di, 127));
        const VF f = hn::Mul(hn::ConvertTo(df, hn::And(bits, hn::Set(di, 0x7FFFFF))), hn::Set(df, 0x1p-23f));
        x[c] = hn::Sub(f, hn::Set(df, 0.5f));
        g[c] = kv.power[kDegree];
    }
#pragma GCC unroll 8
    for (int k = kDegree - 1; k >= 0; --k) {
        for (int c = 0; c < 3; ++c) g[c] = hn::Add(kv.power[k], hn::Mul(x[c], g[c]));
    }
    const VF one = hn::Set(df, 1.0f);
    for (int c = 0; c < 3; ++c) {
        VF p = hn::Mul(Scale(df, kv, e[c]), g[c]);
        if (kv.linearToe) {
            p = hn::Sub(p, kv.offset);
            p = hn::IfThenElse(hn::Le(v[c], kv.breakLinear), hn::Mul(v[c], kv.slope), p);
        }
        out[c] = hn::IfThenElse(hn::Eq(v[c], one), one, p);
    }
}

// One vector of pixels: the clipped linear values c[3], the encoded values enc[3], alpha.
struct Encoded {
    VF clipped[3];
    VF encoded[3];
    VF alpha;
};

template <int kDegree>
HWY_INLINE Encoded EncodeVector(DF df, const KernelVectors& kv, const float* HWY_RESTRICT rgba) {
    VF r, g, b, a;
    hn::LoadInterleaved4(df, rgba, r, g, b, a);
    const VF zero = hn::Zero(df), one = hn::Set(df, 1.0f);
    a = hn::IfThenElse(hn::IsNaN(a), zero, a);
    a = hn::Add(hn::Min(hn::Max(a, zero), one), zero);
    // Un-premultiply. Division by 1 is exact, so an opaque vector (the usual case) skips the
    // three divisions and gives the same bits.
    VF in[3] = {r, g, b};
    if (!hn::AllTrue(df, hn::Eq(a, one))) {
        const VF denominator = hn::IfThenElse(hn::Gt(a, zero), a, one);
        for (VF& c : in) c = hn::Div(c, denominator);
    }
    const VF huge = hn::Set(df, detail::kHuge), minusHuge = hn::Set(df, -detail::kHuge);
    for (VF& c : in) {
        c = hn::IfThenElse(hn::IsNaN(c), zero, c);
        c = hn::Min(hn::Max(c, minusHuge), huge);
    }
    Encoded out;
    out.alpha = a;
    for (int row = 0; row < 3; ++row) {
        const VF lin = hn::Add(hn::Add(hn::Mul(kv.matrix[3 * row], in[0]), hn::Mul(kv.matrix[3 * row + 1], in[1])),
                               hn::Mul(kv.matrix[3 * row + 2], in[2]));
        out.clipped[row] = hn::Add(hn::Min(hn::Max(lin, zero), one), zero);
    }
    Curve3<kDegree>(df, kv, out.clipped, out.encoded);
    return out;
}

// One vector of pixels' codes (0..maxCode): colour channels dithered where D15 allows, alpha.
struct Codes {
    VI colour[3];
    VI alpha;
};

template <int kDegree>
HWY_INLINE Codes CodesOf(DF df, const KernelVectors& kv, const float* HWY_RESTRICT rgba, uint32_t x,
                         const float* const noiseRows[3]) {
    const DI di;
    const Encoded e = EncodeVector<kDegree>(df, kv, rgba);
    const VF half = hn::Set(df, 0.5f), zero = hn::Zero(df), one = hn::Set(df, 1.0f);
    const VI maxCodeI = kv.maxCodeI, zeroI = hn::Zero(di);
    const auto visible = hn::Gt(e.alpha, zero);
    Codes codes;
    for (int c = 0; c < 3; ++c) {
        VF q = hn::Add(hn::Mul(e.encoded[c], kv.maxCode), half);
        if (kv.dither) {
            const auto noisy = hn::And(visible, hn::And(hn::Ne(e.clipped[c], zero), hn::Ne(e.clipped[c], one)));
            q = hn::Add(q, hn::IfThenElseZero(noisy, Noise(df, noiseRows[c], x)));
        }
        codes.colour[c] = hn::Min(hn::Max(hn::ConvertTo(di, hn::Floor(q)), zeroI), maxCodeI);
    }
    const VI ai = hn::ConvertTo(di, hn::Floor(hn::Add(hn::Mul(e.alpha, kv.maxCode), half)));
    codes.alpha = hn::Min(hn::Max(ai, zeroI), maxCodeI);
    return codes;
}

template <int kDegree>
HWY_INLINE void CodesVector(DF df, const KernelVectors& kv, const float* HWY_RESTRICT rgba, uint32_t x,
                            const float* const noiseRows[3], uint16_t* HWY_RESTRICT out) {
    const hn::Rebind<uint16_t, DI> d16;
    const Codes c = CodesOf<kDegree>(df, kv, rgba, x, noiseRows);
    hn::StoreInterleaved4(hn::DemoteTo(d16, c.colour[0]), hn::DemoteTo(d16, c.colour[1]), hn::DemoteTo(d16, c.colour[2]),
                          hn::DemoteTo(d16, c.alpha), d16, out);
}

// The window's pixels: the colour codes' top 8 bits (codes >> shift), alpha 255; red first, or
// blue first (bgra).
template <int kDegree>
HWY_INLINE void Rgba8Vector(DF df, const KernelVectors& kv, const float* HWY_RESTRICT rgba, uint32_t x,
                            const float* const noiseRows[3], int shift, bool bgra, uint8_t* HWY_RESTRICT out) {
    const hn::Rebind<uint8_t, DI> d8;
    const Codes c = CodesOf<kDegree>(df, kv, rgba, x, noiseRows);
    const auto narrow = [&](VI v) { return hn::DemoteTo(d8, hn::ShiftRightSame(v, shift)); };
    const auto first = narrow(c.colour[bgra ? 2 : 0]), third = narrow(c.colour[bgra ? 0 : 2]);
    hn::StoreInterleaved4(first, narrow(c.colour[1]), third, hn::Set(d8, uint8_t{255}), d8, out);
}

HWY_INLINE void FloatVector(DF df, const KernelVectors& kv, const float* HWY_RESTRICT rgba, float* HWY_RESTRICT out) {
    const Encoded e = EncodeVector<kPowerDegree>(df, kv, rgba);
    hn::StoreInterleaved4(e.encoded[0], e.encoded[1], e.encoded[2], e.alpha, df, out);
}

// vector(in, x, out) over a row of n pixels: whole vectors in place, the tail through padded
// copies (STYLE C4: zeros beyond the row, the results beyond it not stored). Out: the output
// element type, four per pixel.
template <typename Out, typename Vector>
HWY_INLINE void ForEachVector(const float* rgba, size_t n, uint32_t x0, Out* out, const Vector& vector) {
    const size_t lanes = hn::Lanes(DF());
    size_t i = 0;
    for (; i + lanes <= n; i += lanes) vector(rgba + 4 * i, uint32_t(x0 + i), out + 4 * i);
    if (i < n) {
        HWY_ALIGN float in[4 * detail::kMaxLanes] = {};
        HWY_ALIGN Out padded[4 * detail::kMaxLanes];
        const size_t rest = n - i;
        for (size_t j = 0; j < 4 * rest; ++j) in[j] = rgba[4 * i + j];
        vector(in, uint32_t(x0 + i), padded);
        for (size_t j = 0; j < 4 * rest; ++j) out[4 * i + j] = padded[j];
    }
}

// f(std::integral_constant<int, degree>) with G's degree for k's codes (CodesDegree), as a
// constant the kernels are compiled for.
template <typename F>
HWY_INLINE void WithCodesDegree(const DisplayKernel& k, const F& f) {
    if (k.CodesDegree() == kPowerDegree8) return f(std::integral_constant<int, kPowerDegree8>());
    f(std::integral_constant<int, kPowerDegree>());
}

// Row y's rows of the three channels' dither tiles.
struct NoiseRows {
    explicit NoiseRows(uint32_t y)
        : rows{detail::DitherTileRow(y, 0), detail::DitherTileRow(y, 1), detail::DitherTileRow(y, 2)} {}
    const float* rows[3];
};

void EncodeRowCodesKernel(const DisplayKernel& k, const float* rgba, size_t n, uint32_t x0, uint32_t y,
                          uint16_t* out) {
    const DF df;
    const NoiseRows noise(y);
    WithCodesDegree(k, [&](auto degree) {
        constexpr int kDegree = decltype(degree)::value;
        const KernelVectors kv = MakeKernelVectors<kDegree>(df, k);
        ForEachVector(rgba, n, x0, out, [&](const float* in, uint32_t x, uint16_t* codes) {
            CodesVector<kDegree>(df, kv, in, x, noise.rows, codes);
        });
    });
}

void EncodeRowRgba8Kernel(const DisplayKernel& k, const float* rgba, size_t n, uint32_t x0, uint32_t y, int shift,
                          bool bgra, uint8_t* out) {
    const DF df;
    const NoiseRows noise(y);
    WithCodesDegree(k, [&](auto degree) {
        constexpr int kDegree = decltype(degree)::value;
        const KernelVectors kv = MakeKernelVectors<kDegree>(df, k);
        ForEachVector(rgba, n, x0, out, [&](const float* in, uint32_t x, uint8_t* pixels) {
            Rgba8Vector<kDegree>(df, kv, in, x, noise.rows, shift, bgra, pixels);
        });
    });
}

void EncodeRowFloatKernel(const DisplayKernel& k, const float* rgba, size_t n, float* out) {
    const DF df;
    const KernelVectors kv = MakeKernelVectors<kPowerDegree>(df, k);
    ForEachVector(rgba, n, 0, out, [&](const float* in, uint32_t, float* encoded) { FloatVector(df, kv, in, encoded); });
}

}  // namespace HWY_NAMESPACE
}  // namespace softcam::tonemap
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
#include <algorithm>
#include <cmath>
#include <cstring>

#include <tbb/parallel_for.h>

#include "core/fp_env.h"
#include "core/math.h"

namespace softcam::tonemap {

HWY_EXPORT(EncodeRowCodesKernel);
HWY_EXPORT(EncodeRowFloatKernel);
HWY_EXPORT(EncodeRowRgba8Kernel);

static_assert(HWY_MAX_BYTES / sizeof(float) <= detail::kMaxLanes, "kMaxLanes must cover the widest vector");

namespace {

constexpr double kGamma = 2.4;
constexpr double kOffset = 0.055;

// The moncurve's linear toe (OCIO ExponentWithLinearTransform): the encoded break point is
// offset / (gamma - 1); the linear break is where the power segment reaches it.
double MoncurveBreakEncoded() { return kOffset / (kGamma - 1.0); }
double MoncurveBreakLinear() {
    const double b = MoncurveBreakEncoded();
    return dmath::Exp2(kGamma * dmath::Log2((b + kOffset) / (1.0 + kOffset)));
}

// G (display_kernel.h): the Chebyshev interpolant of (1.5 + t)^(1/gamma) on t in [-1/2, 1/2] at
// the kDegree + 1 Chebyshev nodes, in double, as monomial coefficients rounded to float.
template <int kDegree>
std::array<float, kDegree + 1> PowerPolynomial() {
    constexpr int n = kDegree + 1;
    const auto g = [](double t) { return dmath::Exp2(dmath::Log2(1.5 + t) / kGamma); };
    // Chebyshev coefficients a_j of g(x / 2), x in [-1, 1].
    std::array<double, n> a{};
    for (int j = 0; j < n; ++j) {
        for (int k = 0; k < n; ++k) {
            const double theta = dmath::kPi * (k + 0.5) / n;
            a[size_t(j)] += g(0.5 * dmath::Cos(theta)) * dmath::Cos(j * theta);
        }
        a[size_t(j)] *= (j == 0 ? 1.0 : 2.0) / n;
    }
    // sum a_j T_j(2t) in powers of t: T_0 = 1, T_1 = 2t, T_{j+1} = 4t T_j - T_{j-1}.
    std::array<double, n> mono{}, previous{}, current{}, next{};
    previous[0] = 1;
    current[1] = 2;
    for (int i = 0; i < n; ++i) mono[size_t(i)] = a[0] * previous[size_t(i)] + a[1] * current[size_t(i)];
    for (int j = 2; j < n; ++j) {
        for (int i = 0; i < n; ++i) next[size_t(i)] = (i > 0 ? 4 * current[size_t(i - 1)] : 0.0) - previous[size_t(i)];
        for (int i = 0; i < n; ++i) mono[size_t(i)] += a[size_t(j)] * next[size_t(i)];
        previous = current;
        current = next;
    }
    std::array<float, n> c{};
    for (int i = 0; i < n; ++i) c[size_t(i)] = float(mono[size_t(i)]);
    return c;
}

CurveTables MakeTables(EncodingCurve curve) {
    CurveTables t;
    const bool srgb = curve == EncodingCurve::Srgb;
    const double gain = srgb ? 1.0 + kOffset : 1.0;
    t.scale[0] = 0.0f;
    for (int e = 1; e < 128; ++e) t.scale[e] = float(gain * dmath::Exp2(double(e - 127) / kGamma));
    t.power = PowerPolynomial<kPowerDegree>();
    t.power8 = PowerPolynomial<kPowerDegree8>();
    t.linearToe = srgb;
    if (srgb) {
        const double breakLinear = MoncurveBreakLinear();
        t.breakLinear = float(breakLinear);
        t.slope = float(MoncurveBreakEncoded() / breakLinear);
        t.offset = float(kOffset);
        // Every float above the break has a biased exponent of at least kScaleWindowBase.
        t.scaleWindow = t.breakLinear >= std::ldexp(1.0f, kScaleWindowBase - 127);
    }
    return t;
}

// degree: G's, kPowerDegree or kPowerDegree8.
float CurveScalar(const CurveTables& t, float v, int degree) {
    uint32_t bits;
    std::memcpy(&bits, &v, sizeof bits);
    const int e = std::min(int(bits >> 23), 127);
    const float x = float(int(bits & 0x7FFFFF)) * 0x1p-23f - 0.5f;
    const float* const power = t.Power(degree);
    float g = power[degree];
    for (int k = degree - 1; k >= 0; --k) g = power[k] + x * g;
    float p = t.scale[size_t(e)] * g;
    if (t.linearToe) {
        p = p - t.offset;
        if (v <= t.breakLinear) p = v * t.slope;
    }
    return v == 1.0f ? 1.0f : p;
}

float ClampScalar(float v, float lo, float hi) { return v < lo ? lo : (v > hi ? hi : v); }

struct ScalarEncoded {
    float clipped[3], encoded[3], alpha;
};

ScalarEncoded EncodePixelScalar(const DisplayKernel& k, const float* p, int degree) {
    ScalarEncoded out;
    float a = std::isnan(p[3]) ? 0.0f : p[3];
    a = ClampScalar(a, 0.0f, 1.0f) + 0.0f;
    const float denominator = a > 0.0f ? a : 1.0f;
    float in[3];
    for (int c = 0; c < 3; ++c) {
        float v = p[c] / denominator;
        v = std::isnan(v) ? 0.0f : v;
        in[c] = ClampScalar(v, -detail::kHuge, detail::kHuge);
    }
    out.alpha = a;
    for (int row = 0; row < 3; ++row) {
        const float lin = k.matrix[3 * row] * in[0] + k.matrix[3 * row + 1] * in[1] + k.matrix[3 * row + 2] * in[2];
        out.clipped[row] = ClampScalar(lin, 0.0f, 1.0f) + 0.0f;
        out.encoded[row] = CurveScalar(*k.tables, out.clipped[row], degree);
    }
    return out;
}

uint16_t Code(float q, int maxCode) {
    const int v = int(std::floor(q));
    return uint16_t(std::clamp(v, 0, maxCode));
}

}  // namespace

const CurveTables& TablesFor(EncodingCurve curve) {
    static const CurveTables srgb = MakeTables(EncodingCurve::Srgb);
    static const CurveTables gamma = MakeTables(EncodingCurve::Gamma24);
    return curve == EncodingCurve::Srgb ? srgb : gamma;
}

double ExactCurve(EncodingCurve curve, double v) {
    if (!(v > 0)) return 0.0;
    if (curve == EncodingCurve::Srgb) {
        const double breakLinear = MoncurveBreakLinear();
        if (v <= breakLinear) return v * (MoncurveBreakEncoded() / breakLinear);
        return (1.0 + kOffset) * dmath::Exp2(dmath::Log2(v) / kGamma) - kOffset;
    }
    return dmath::Exp2(dmath::Log2(v) / kGamma);
}

float DitherNoiseFloat(uint32_t x, uint32_t y, uint32_t channel) {
    constexpr uint32_t kMask = kDitherPeriod - 1;
    const uint32_t s = DitherHash((x & kMask) ^ detail::RowSeed(y & kMask, channel));
    const int32_t sum = int32_t((s >> 16) + (s & 0xFFFFu)) - ((int32_t{1} << 16) - 1);
    return float(sum) * 0x1p-16f;
}

namespace detail {
const float* DitherTileRow(uint32_t y, uint32_t channel) {
    constexpr size_t kRow = kDitherPeriod + kMaxLanes;
    // Built in place in static storage, and with nothing to destroy at exit: a thread still
    // encoding while the program ends reads valid noise.
    struct Tile {
        float noise[3 * kDitherPeriod * kRow];
        Tile() {
            for (uint32_t c = 0; c < 3; ++c)
                for (uint32_t row = 0; row < kDitherPeriod; ++row)
                    for (uint32_t x = 0; x < kRow; ++x) noise[(c * kDitherPeriod + row) * kRow + x] = DitherNoiseFloat(x, row, c);
        }
    };
    static const Tile tile;
    return tile.noise + (size_t(channel) * kDitherPeriod + (y & (kDitherPeriod - 1))) * kRow;
}
}  // namespace detail

uint16_t QuantiseEncoded(float v, int maxCode, bool dither, uint32_t x, uint32_t y, uint32_t channel) {
    const float clipped = ClampScalar(std::isnan(v) ? 0.0f : v, 0.0f, 1.0f) + 0.0f;
    float q = clipped * float(maxCode) + 0.5f;
    if (dither && clipped != 0.0f && clipped != 1.0f) q = q + DitherNoiseFloat(x, y, channel);
    return Code(q, maxCode);
}

void EncodeRowCodes(const DisplayKernel& k, const float* rgba, size_t n, uint32_t x0, uint32_t y, uint16_t* out) {
    if (n == 0) return;
    HWY_DYNAMIC_DISPATCH(EncodeRowCodesKernel)(k, rgba, n, x0, y, out);
}

void EncodeRowRgba8(const DisplayKernel& k, const float* rgba, size_t n, uint32_t x0, uint32_t y, int shift,
                    uint8_t* out, WindowByteOrder order) {
    if (n == 0) return;
    HWY_DYNAMIC_DISPATCH(EncodeRowRgba8Kernel)(k, rgba, n, x0, y, shift, order == WindowByteOrder::Bgra, out);
}

void EncodeRowFloat(const DisplayKernel& k, const float* rgba, size_t n, float* out) {
    if (n == 0) return;
    HWY_DYNAMIC_DISPATCH(EncodeRowFloatKernel)(k, rgba, n, out);
}

void EncodeImageCodes(const DisplayKernel& k, const ImageRGBA& image, uint16_t* out) {
    const size_t width = size_t(image.Width());
    tbb::parallel_for(0, image.Height(), [&](int y) {
        ScopedFpEnvironment fp;
        EncodeRowCodes(k, image.Row(y), width, 0, uint32_t(y), out + size_t(y) * width * 4);
    });
}

void EncodeImageFloat(const DisplayKernel& k, const ImageRGBA& image, ImageRGBA* out) {
    const size_t width = size_t(image.Width());
    tbb::parallel_for(0, image.Height(), [&](int y) {
        ScopedFpEnvironment fp;
        EncodeRowFloat(k, image.Row(y), width, out->Row(y));
    });
}

void EncodeRowCodesScalar(const DisplayKernel& k, const float* rgba, size_t n, uint32_t x0, uint32_t y,
                          uint16_t* out) {
    const float maxCode = float(k.maxCode);
    for (size_t i = 0; i < n; ++i) {
        const ScalarEncoded e = EncodePixelScalar(k, rgba + 4 * i, k.CodesDegree());
        const uint32_t x = uint32_t(x0 + i);
        for (int c = 0; c < 3; ++c) {
            float q = e.encoded[c] * maxCode + 0.5f;
            if (k.dither) {
                const bool noisy = e.alpha > 0.0f && e.clipped[c] != 0.0f && e.clipped[c] != 1.0f;
                q = q + (noisy ? DitherNoiseFloat(x, y, uint32_t(c)) : 0.0f);
            }
            out[4 * i + size_t(c)] = Code(q, k.maxCode);
        }
        out[4 * i + 3] = Code(e.alpha * maxCode + 0.5f, k.maxCode);
    }
}

void EncodeRowFloatScalar(const DisplayKernel& k, const float* rgba, size_t n, float* out) {
    for (size_t i = 0; i < n; ++i) {
        const ScalarEncoded e = EncodePixelScalar(k, rgba + 4 * i, kPowerDegree);
        for (int c = 0; c < 3; ++c) out[4 * i + size_t(c)] = e.encoded[c];
        out[4 * i + 3] = e.alpha;
    }
}

}  // namespace softcam::tonemap
#endif  // HWY_ONCE
