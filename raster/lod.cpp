// The LOD of a quad (RASTER_RULES R10-R12, texture_sampler.h): lambda8 from the coarse
// derivatives, exactly rounded through a threshold table, and the level selection; the scalar
// functions and QuadLods' SIMD kernel, compiled once per Highway target (D25) through the
// foreach_target re-inclusion pattern (STYLE C2). The kernel's lanes are quads; its operations
// are int32 Sub, Xor, And, Or, shifts, Min, Max, compares and table gathers, float ConvertTo, Mul
// and Add as the scalar code orders them, and for the threshold estimate float Mul, Add, Sub and
// Floor in a fixed order: the same bits on every target (R9), nothing R21 bans.
#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "raster/lod.cpp"
#include <hwy/foreach_target.h>  // IWYU pragma: keep
#include <hwy/highway.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstddef>
#include <cstring>

#include "raster/texture_sampler.h"

#ifndef SOFTCAM_RASTER_LOD_TABLES
#define SOFTCAM_RASTER_LOD_TABLES
namespace softcam::raster::detail {

// R11: t_k = the smallest float >= 2^((k - 0.5)/128), k = 1..128, i.e. 2^((k - 0.5)/128)
// rounded up to float. 2^((k - 0.5)/128) is irrational, so no float equals it and
// floor(128 log2(m) + 0.5) = #{k : m >= t_k} exactly for every float m in [1, 2). Generated
// with mpmath at 300 bits; the nearest threshold lies 0.0024 float ulps from a float, and
// tests/raster/texture_sampler_test.cpp re-derives every entry with exp2l.
inline constexpr float kLodThresholds[128] = {
    0x1.00b1b0p+0f, 0x1.021682p+0f, 0x1.037d44p+0f, 0x1.04e5f8p+0f,
    0x1.0650a2p+0f, 0x1.07bd44p+0f, 0x1.092be0p+0f, 0x1.0a9c7ap+0f,
    0x1.0c0f16p+0f, 0x1.0d83b4p+0f, 0x1.0efa56p+0f, 0x1.107304p+0f,
    0x1.11edbcp+0f, 0x1.136a82p+0f, 0x1.14e95ap+0f, 0x1.166a46p+0f,
    0x1.17ed4ap+0f, 0x1.197266p+0f, 0x1.1af9a0p+0f, 0x1.1c82fap+0f,
    0x1.1e0e76p+0f, 0x1.1f9c1ap+0f, 0x1.212be4p+0f, 0x1.22bddcp+0f,
    0x1.245200p+0f, 0x1.25e858p+0f, 0x1.2780e4p+0f, 0x1.291ba8p+0f,
    0x1.2ab8a8p+0f, 0x1.2c57e4p+0f, 0x1.2df962p+0f, 0x1.2f9d26p+0f,
    0x1.314330p+0f, 0x1.32eb84p+0f, 0x1.349628p+0f, 0x1.36431cp+0f,
    0x1.37f264p+0f, 0x1.39a402p+0f, 0x1.3b57fcp+0f, 0x1.3d0e56p+0f,
    0x1.3ec70ep+0f, 0x1.40822ep+0f, 0x1.423fb4p+0f, 0x1.43ffa4p+0f,
    0x1.45c206p+0f, 0x1.4786d8p+0f, 0x1.494e20p+0f, 0x1.4b17e0p+0f,
    0x1.4ce41cp+0f, 0x1.4eb2dap+0f, 0x1.508418p+0f, 0x1.5257e0p+0f,
    0x1.542e30p+0f, 0x1.56070ep+0f, 0x1.57e27ep+0f, 0x1.59c084p+0f,
    0x1.5ba120p+0f, 0x1.5d845ap+0f, 0x1.5f6a34p+0f, 0x1.6152b0p+0f,
    0x1.633dd2p+0f, 0x1.652ba0p+0f, 0x1.671c1ep+0f, 0x1.690f4cp+0f,
    0x1.6b0530p+0f, 0x1.6cfdcep+0f, 0x1.6ef92ap+0f, 0x1.70f748p+0f,
    0x1.72f82ap+0f, 0x1.74fbd4p+0f, 0x1.77024cp+0f, 0x1.790b94p+0f,
    0x1.7b17b2p+0f, 0x1.7d26a8p+0f, 0x1.7f387ap+0f, 0x1.814d2cp+0f,
    0x1.8364c2p+0f, 0x1.857f42p+0f, 0x1.879caep+0f, 0x1.89bd0cp+0f,
    0x1.8be05cp+0f, 0x1.8e06a6p+0f, 0x1.902feep+0f, 0x1.925c36p+0f,
    0x1.948b84p+0f, 0x1.96bddap+0f, 0x1.98f340p+0f, 0x1.9b2bb6p+0f,
    0x1.9d6742p+0f, 0x1.9fa5eap+0f, 0x1.a1e7b0p+0f, 0x1.a42c9ap+0f,
    0x1.a674aap+0f, 0x1.a8bfe6p+0f, 0x1.ab0e54p+0f, 0x1.ad5ff4p+0f,
    0x1.afb4d0p+0f, 0x1.b20ce8p+0f, 0x1.b46842p+0f, 0x1.b6c6e4p+0f,
    0x1.b928d0p+0f, 0x1.bb8e0cp+0f, 0x1.bdf69ep+0f, 0x1.c06288p+0f,
    0x1.c2d1cep+0f, 0x1.c54478p+0f, 0x1.c7ba8ap+0f, 0x1.ca3406p+0f,
    0x1.ccb0f4p+0f, 0x1.cf3156p+0f, 0x1.d1b534p+0f, 0x1.d43c90p+0f,
    0x1.d6c770p+0f, 0x1.d955d8p+0f, 0x1.dbe7cep+0f, 0x1.de7d58p+0f,
    0x1.e11678p+0f, 0x1.e3b334p+0f, 0x1.e65394p+0f, 0x1.e8f798p+0f,
    0x1.eb9f4ap+0f, 0x1.ee4aacp+0f, 0x1.f0f9c2p+0f, 0x1.f3ac96p+0f,
    0x1.f66328p+0f, 0x1.f91d82p+0f, 0x1.fbdba4p+0f, 0x1.fe9d98p+0f,
};

inline constexpr int kMantissaBits = 23;
inline constexpr uint32_t kMantissaMask = (uint32_t{1} << kMantissaBits) - 1;
// The mantissa is looked up by its top 7 bits (128 buckets of width 1/128 in [1, 2)). The
// thresholds are at least t_1 (2^(1/128) - 1) > 0.0054 apart, more than half a bucket, so a
// bucket holds at most two of them and two compare-and-steps finish the count.
inline constexpr int kBucketBits = 7;
inline constexpr int kBucketShift = kMantissaBits - kBucketBits;

struct LodTables {
    // Thresholds as 23-bit mantissas, with two sentinels above every mantissa so that the two
    // correction steps never read past the end.
    int32_t mantissa[130] = {};
    // bucketBase[b] = #{k : mantissa[k] <= b << kBucketShift}. int32 like mantissa: the vector
    // kernel gathers both.
    int32_t bucketBase[1 << kBucketBits] = {};
};

constexpr LodTables MakeLodTables() {
    LodTables t;
    for (int k = 0; k < 128; ++k) t.mantissa[k] = int32_t(std::bit_cast<uint32_t>(kLodThresholds[k]) & kMantissaMask);
    t.mantissa[128] = t.mantissa[129] = int32_t(kMantissaMask + 1);
    int count = 0;
    for (int b = 0; b < (1 << kBucketBits); ++b) {
        const uint32_t start = uint32_t(b) << kBucketShift;
        while (count < 128 && uint32_t(t.mantissa[count]) <= start) ++count;
        t.bucketBase[b] = count;
    }
    return t;
}

inline constexpr LodTables kLod = MakeLodTables();

constexpr bool AtMostTwoPerBucket() {
    for (int b = 0; b < (1 << kBucketBits); ++b) {
        const int next = b + 1 < (1 << kBucketBits) ? kLod.bucketBase[b + 1] : 128;
        if (next - kLod.bucketBase[b] > 2) return false;
    }
    return true;
}
static_assert(AtMostTwoPerBucket(), "the LOD lookup's two correction steps must be enough");

// y = 128 log2(m) + 0.5 for m in [1, 2), as c0 + t (c1 + ... t c7) with t = m - 1 (Horner in float,
// separate Mul and Add): the degree-7 Chebyshev interpolant, rounded to float. For every float m
// in [1, 2) it is within kLogEstimateError of the true value (tests/raster/texture_sampler_test.cpp
// checks all 2^23), so floor(y) is R11's threshold count wherever y lies farther than
// kLogEstimateWindow from an integer: the kernel needs no table there.
inline constexpr int kLogDegree = 7;
inline constexpr float kLogPolynomial[kLogDegree + 1] = {
    0x1.00062ep-1f, 0x1.71515ap+7f, -0x1.70cd44p+6f, 0x1.e36acp+5f,
    -0x1.49aff6p+5f, 0x1.8290ccp+4f, -0x1.35de38p+3f, 0x1.d92e74p+0f,
};
inline constexpr float kLogEstimateError = 0x1p-13f;  // measured: 4.7e-5
// Four times the error: y -+ the window, rounded to float (at most 2^-17 off for y < 129), still
// lies beyond y's true value on either side.
inline constexpr float kLogEstimateWindow = 0x1p-11f;

// Quads per vector, at most (AVX-512 int32): the kernel's tail buffers.
inline constexpr size_t kMaxQuadLanes = 16;

}  // namespace softcam::raster::detail
#endif  // SOFTCAM_RASTER_LOD_TABLES

HWY_BEFORE_NAMESPACE();
namespace softcam::raster {
namespace HWY_NAMESPACE {
namespace hn = hwy::HWY_NAMESPACE;

using DI = hn::ScalableTag<int32_t>;
using DU = hn::RebindToUnsigned<DI>;
using DF = hn::Rebind<float, DI>;
using VI = hn::Vec<DI>;
using VF = hn::Vec<DF>;

// b - a in wrapping int32 arithmetic (unsigned: no signed overflow, in the SCALAR target either);
// `overflow` collects the lanes where the true difference does not fit int32.
HWY_INLINE VI Difference(VI b, VI a, hn::Mask<DI>* overflow) {
    const DI di;
    const DU du;
    const VI d = hn::BitCast(di, hn::Sub(hn::BitCast(du, b), hn::BitCast(du, a)));
    // Overflow iff a and b differ in sign and the result's sign is not b's.
    const VI both = hn::And(hn::Xor(b, a), hn::Xor(b, d));
    *overflow = hn::Or(*overflow, hn::Lt(both, hn::Zero(di)));
    return d;
}

// One vector of quads: u and v point at 4 offsets per quad, lambda8 at one int32 per quad (null:
// not wanted) and selections at four (LevelSelection's fields) per quad.
HWY_INLINE void QuadLodVector(const int32_t* HWY_RESTRICT u, const int32_t* HWY_RESTRICT v, float scale, int32_t q,
                              int32_t* HWY_RESTRICT lambda8, int32_t* HWY_RESTRICT selections,
                              hn::Mask<DI>* overflow) {
    const DI di;
    const DF df;
    const DU du;
    VI u0, u1, u2, u3, v0, v1, v2, v3;
    hn::LoadInterleaved4(di, u, u0, u1, u2, u3);
    hn::LoadInterleaved4(di, v, v0, v1, v2, v3);
    const VF s = hn::Set(df, scale);
    // float(int64 difference) is float(int32 difference) wherever the difference fits.
    const VF dudx = hn::Mul(hn::ConvertTo(df, Difference(u1, u0, overflow)), s);
    const VF dvdx = hn::Mul(hn::ConvertTo(df, Difference(v1, v0, overflow)), s);
    const VF dudy = hn::Mul(hn::ConvertTo(df, Difference(u2, u0, overflow)), s);
    const VF dvdy = hn::Mul(hn::ConvertTo(df, Difference(v2, v0, overflow)), s);
    // LodFromDerivatives, operation for operation.
    const VF rhoX2 = hn::Add(hn::Mul(dudx, dudx), hn::Mul(dvdx, dvdx));
    const VF rhoY2 = hn::Add(hn::Mul(dudy, dudy), hn::Mul(dvdy, dvdy));
    const auto nan = hn::RebindMask(di, hn::Or(hn::IsNaN(rhoX2), hn::IsNaN(rhoY2)));
    const VF rho2 = hn::IfThenElse(hn::Gt(rhoX2, rhoY2), rhoX2, rhoY2);
    const VI top = hn::Set(di, q);
    const VI one = hn::Set(di, 1);
    if (lambda8 == nullptr && hn::AllFalse(df, hn::Ge(rho2, hn::Set(df, 1.0f)))) {
        // Every quad magnified (rho2 < 1, or NaN, and so lambda8 <= 0 or -infinity): each
        // selection is SelectLevels' of d = 0, level 0 alone (most quads of a magnified view,
        // where the count below was most of the kernel's time).
        const VI zero = hn::Zero(di);
        hn::StoreInterleaved4(zero, hn::Min(one, top), zero, zero, di, selections);
        return;
    }
    // LodFromRho2.
    const VI bits = hn::BitCast(di, rho2);
    const VI biased = hn::BitCast(di, hn::ShiftRight<detail::kMantissaBits>(hn::BitCast(du, bits)));  // 0..511
    const auto valid = hn::AndNot(nan, hn::And(hn::Gt(biased, hn::Zero(di)), hn::Lt(biased, hn::Set(di, 255))));
    const VI m = hn::And(bits, hn::Set(di, int32_t(detail::kMantissaMask)));
    // R11's threshold count through the tables, as LodFromRho2 counts.
    const auto countByTables = [&] {
        VI c = hn::GatherIndex(di, detail::kLod.bucketBase, hn::ShiftRight<detail::kBucketShift>(m));
        // + 1 where threshold <= m (Highway 1.0.3 has no integer Le: not threshold > m).
        c = hn::Add(c, hn::IfThenZeroElse(hn::Gt(hn::GatherIndex(di, detail::kLod.mantissa, c), m), one));
        return hn::Add(c, hn::IfThenZeroElse(hn::Gt(hn::GatherIndex(di, detail::kLod.mantissa, c), m), one));
    };
    VI count;
    if constexpr (hn::MaxLanes(DF()) >= 8) {
        // Wide vectors: the count from the polynomial estimate (kLogPolynomial), unless a lane's
        // estimate lies near an integer; then the whole vector counts through the tables. Both
        // give the exact count, so which one ran never shows. (Three dependent gathers were most
        // of this kernel's time; narrower targets, where Floor or the polynomial costs more than
        // their gathers, keep the tables.)
        const VF t = hn::Sub(hn::BitCast(df, hn::Or(m, hn::Set(di, 0x3F800000))), hn::Set(df, 1.0f));  // exact
        VF y = hn::Set(df, detail::kLogPolynomial[detail::kLogDegree]);
        for (int k = detail::kLogDegree - 1; k >= 0; --k) {
            y = hn::Add(hn::Set(df, detail::kLogPolynomial[k]), hn::Mul(t, y));
        }
        const VF window = hn::Set(df, detail::kLogEstimateWindow);
        const bool clear = hn::AllTrue(df, hn::Eq(hn::Floor(hn::Sub(y, window)), hn::Floor(hn::Add(y, window))));
        count = clear ? hn::ConvertTo(di, hn::Floor(y)) : countByTables();
    } else {
        count = countByTables();
    }
    const VI lambda = hn::Add(hn::ShiftLeft<7>(hn::Sub(biased, hn::Set(di, 127))), count);
    const VI l = hn::IfThenElse(valid, lambda, hn::Set(di, kLodMinusInfinity));
    if (lambda8 != nullptr) hn::StoreU(l, di, lambda8);
    // SelectLevels.
    const VI d = hn::Min(hn::Max(l, hn::Zero(di)), hn::Set(di, 256 * q));
    const VI fine = hn::ShiftRight<kLodFractionBits>(d);
    const VI coarse = hn::Min(hn::Add(fine, one), top);
    const VI delta = hn::And(d, hn::Set(di, 255));
    const VI nearest = hn::ShiftRight<kLodFractionBits>(hn::Add(d, hn::Set(di, 128)));
    hn::StoreInterleaved4(fine, coarse, delta, nearest, di, selections);
}

bool QuadLodsKernel(const int32_t* qu, const int32_t* qv, size_t quads, float scale, int32_t q, int32_t* lambda8,
                    LevelSelection* selections) {
    static_assert(hn::MaxLanes(DI()) <= detail::kMaxQuadLanes, "the tail buffers must hold a vector of quads");
    const DI di;
    const size_t lanes = hn::Lanes(di);
    int32_t* const out = &selections[0].fine;
    auto overflow = hn::FirstN(di, 0);
    size_t k = 0;
    for (; k + lanes <= quads; k += lanes) {
        QuadLodVector(qu + 4 * k, qv + 4 * k, scale, q, lambda8 ? lambda8 + k : nullptr, out + 4 * k, &overflow);
    }
    if (k < quads) {
        // The tail through padded copies: zero offsets beyond the batch, results not stored.
        constexpr size_t kMax = detail::kMaxQuadLanes;
        HWY_ALIGN int32_t u[4 * kMax] = {}, v[4 * kMax] = {}, lambdas[kMax], chosen[4 * kMax];
        const size_t rest = quads - k;
        std::memcpy(u, qu + 4 * k, 4 * rest * sizeof(int32_t));
        std::memcpy(v, qv + 4 * k, 4 * rest * sizeof(int32_t));
        QuadLodVector(u, v, scale, q, lambda8 ? lambdas : nullptr, chosen, &overflow);
        if (lambda8 != nullptr) std::memcpy(lambda8 + k, lambdas, rest * sizeof(int32_t));
        std::memcpy(out + 4 * k, chosen, 4 * rest * sizeof(int32_t));
    }
    return hn::AllFalse(di, overflow);
}

}  // namespace HWY_NAMESPACE
}  // namespace softcam::raster
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
namespace softcam::raster {

using namespace detail;

HWY_EXPORT(QuadLodsKernel);

// QuadLodsKernel stores a selection as four consecutive int32.
static_assert(sizeof(LevelSelection) == 4 * sizeof(int32_t) && offsetof(LevelSelection, fine) == 0 &&
              offsetof(LevelSelection, coarse) == 4 && offsetof(LevelSelection, delta) == 8 &&
              offsetof(LevelSelection, nearest) == 12);

int32_t LodFromRho2(float rho2) {
    const uint32_t bits = std::bit_cast<uint32_t>(rho2);
    // One unsigned compare rejects zero and subnormals (biased exponent 0), Inf and NaN (255)
    // and every negative value (the sign bit makes bits >> 23 at least 256).
    const uint32_t biased = bits >> kMantissaBits;
    if (biased - 1u >= 254u) return kLodMinusInfinity;
    const uint32_t m = bits & kMantissaMask;
    const int32_t mi = static_cast<int32_t>(m);
    int32_t count = kLod.bucketBase[m >> kBucketShift];
    count += kLod.mantissa[count] <= mi ? 1 : 0;
    count += kLod.mantissa[count] <= mi ? 1 : 0;
    // rho2 = 2^e m: floor(128 log2 rho2 + 0.5) = 128 e + floor(128 log2 m + 0.5).
    return 128 * (static_cast<int32_t>(biased) - 127) + count;
}

int32_t LodFromDerivatives(float dudx, float dvdx, float dudy, float dvdy) {
    // Separate roundings (R11): with -ffp-contract=off these stay two Muls and an Add.
    const float ux = dudx * dudx;
    const float vx = dvdx * dvdx;
    const float uy = dudy * dudy;
    const float vy = dvdy * dvdy;
    const float rhoX2 = ux + vx;
    const float rhoY2 = uy + vy;
    // std::max would pass a NaN through or not depending on the argument order.
    if (rhoX2 != rhoX2 || rhoY2 != rhoY2) return kLodMinusInfinity;
    return LodFromRho2(rhoX2 > rhoY2 ? rhoX2 : rhoY2);
}

LevelSelection SelectLevels(int32_t lambda8, int levelCount) {
    const int q = std::max(levelCount - 1, 0);
    const int d = std::clamp<int32_t>(lambda8, 0, 256 * q);  // R12: no brilinear snapping of d
    LevelSelection s;
    s.fine = d >> kLodFractionBits;
    s.coarse = std::min(s.fine + 1, q);
    s.delta = d & 255;
    s.nearest = (d + 128) >> kLodFractionBits;
    return s;
}

float LodThresholdEstimate(float m) {
    const float t = m - 1.0f;
    float y = kLogPolynomial[kLogDegree];
    for (int k = kLogDegree - 1; k >= 0; --k) y = kLogPolynomial[k] + t * y;
    return y;
}

float LodThresholdEstimateError() { return kLogEstimateError; }
float LodThresholdEstimateWindow() { return kLogEstimateWindow; }

bool QuadLods(const int32_t* qu, const int32_t* qv, size_t quads, int offsetLevel, int levelCount, int32_t* lambda8,
              LevelSelection* selections) {
    if (quads == 0) return true;
    const float scale = std::ldexp(1.0f, offsetLevel - kSubtexelBits);
    return HWY_DYNAMIC_DISPATCH(QuadLodsKernel)(qu, qv, quads, scale, std::max(levelCount - 1, 0), lambda8,
                                                selections);
}

}  // namespace softcam::raster
#endif  // HWY_ONCE
