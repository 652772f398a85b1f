// The metering's per-sample kernels (histogram_kernel.h), compiled once per Highway target (D25)
// through the foreach_target re-inclusion pattern (STYLE C2). Lanes are samples. Only correctly
// rounded IEEE operations in a fixed order (Mul, Add, Div, Sub, Abs, compares, IfThenElse; no
// MulAdd, RASTER_RULES R21) and integer operations, so every target gives the bits of the scalar
// references. The bin is HistogramBin's (histogram.h) in integers: the exponent from the float's
// bits, and the sixteenth as the count of the 15 mantissa thresholds at or below the mantissa (the
// same count HistogramBin reads from its 64-entry tables).
#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "tonemap/histogram_kernel.cpp"
#include <hwy/foreach_target.h>  // IWYU pragma: keep
#include <hwy/highway.h>

#include "tonemap/histogram.h"
#include "tonemap/histogram_kernel.h"

#ifndef SOFTCAM_TONEMAP_HISTOGRAM_KERNEL_CONSTANTS
#define SOFTCAM_TONEMAP_HISTOGRAM_KERNEL_CONSTANTS
namespace softcam::tonemap::detail {
inline constexpr size_t kHistogramMaxLanes = 16;  // AVX-512 floats: the tail buffers' size
}
#endif

HWY_BEFORE_NAMESPACE();
namespace softcam::tonemap {
namespace HWY_NAMESPACE {
namespace hn = hwy::HWY_NAMESPACE;

using DF = hn::ScalableTag<float>;
using DI = hn::RebindToSigned<DF>;
using VF = hn::Vec<DF>;
using VI = hn::Vec<DI>;

HWY_INLINE VF LuminanceVector(DF df, const std::array<float, 3>& luma, const float* HWY_RESTRICT rgba) {
    VF r, g, b, a;
    hn::LoadInterleaved4(df, rgba, r, g, b, a);
    const VF one = hn::Set(df, 1.0f);
    const VF y = hn::Add(hn::Add(hn::Mul(hn::Set(df, luma[0]), r), hn::Mul(hn::Set(df, luma[1]), g)),
                         hn::Mul(hn::Set(df, luma[2]), b));
    const VF straight = hn::IfThenElse(hn::Eq(a, one), y, hn::Div(y, a));
    return hn::IfThenElseZero(hn::Gt(a, hn::Zero(df)), straight);
}

HWY_INLINE VI BinVector(DF df, VF value) {
    const DI di;
    const VI bits = hn::BitCast(di, value);
    const VI mantissa = hn::And(bits, hn::Set(di, 0x7fffff));
    // -(the number of thresholds above the mantissa)
    VI above = hn::Zero(di);
    for (uint32_t t : kMantissaThreshold) above = hn::Add(above, hn::VecFromMask(di, hn::Lt(mantissa, hn::Set(di, int32_t(t)))));
    const VI exponent = hn::ShiftRight<23>(bits);
    static_assert(kBinsPerStop == 16, "the stop is shifted left by 4");
    const VI raw = hn::Add(hn::ShiftLeft<4>(hn::Sub(exponent, hn::Set(di, 127 + kHistogramMinStop))),
                           hn::Add(above, hn::Set(di, int32_t(kMantissaThreshold.size()))));
    const VI last = hn::Set(di, kHistogramBins - 1);
    const VI clamped = hn::IfThenElse(hn::Gt(raw, last), last, raw);  // 2^32 and above, +Inf
    const auto underflow = hn::Or(hn::Lt(bits, hn::Set(di, detail::kUnderflowBits + 1)),
                                  hn::Gt(bits, hn::Set(di, detail::kInfinityBits)));
    (void)df;
    return hn::IfThenElse(underflow, hn::Set(di, -1), clamped);
}

void LuminanceRowKernel(const std::array<float, 3>& luma, const float* HWY_RESTRICT rgba, size_t n,
                        float* HWY_RESTRICT luminance) {
    const DF df;
    const size_t lanes = hn::Lanes(df);
    size_t i = 0;
    for (; i + lanes <= n; i += lanes) hn::StoreU(LuminanceVector(df, luma, rgba + 4 * i), df, luminance + i);
    if (i < n) {
        // The tail through padded copies (STYLE C4).
        HWY_ALIGN float tail[4 * detail::kHistogramMaxLanes] = {};
        HWY_ALIGN float out[detail::kHistogramMaxLanes];
        const size_t rest = n - i;
        for (size_t j = 0; j < 4 * rest; ++j) tail[j] = rgba[4 * i + j];
        hn::Store(LuminanceVector(df, luma, tail), df, out);
        for (size_t j = 0; j < rest; ++j) luminance[i + j] = out[j];
    }
}

void BinRowKernel(const float* HWY_RESTRICT values, size_t n, int32_t* HWY_RESTRICT bins) {
    const DF df;
    const DI di;
    const size_t lanes = hn::Lanes(df);
    size_t i = 0;
    for (; i + lanes <= n; i += lanes) hn::StoreU(BinVector(df, hn::LoadU(df, values + i)), di, bins + i);
    if (i < n) {
        HWY_ALIGN float tail[detail::kHistogramMaxLanes] = {};
        HWY_ALIGN int32_t out[detail::kHistogramMaxLanes];
        const size_t rest = n - i;
        for (size_t j = 0; j < rest; ++j) tail[j] = values[i + j];
        hn::Store(BinVector(df, hn::Load(df, tail)), di, out);
        for (size_t j = 0; j < rest; ++j) bins[i + j] = out[j];
    }
}

void AbsDiffBinRowKernel(const float* HWY_RESTRICT a, const float* HWY_RESTRICT b, size_t n,
                         int32_t* HWY_RESTRICT bins) {
    const DF df;
    const DI di;
    const size_t lanes = hn::Lanes(df);
    size_t i = 0;
    for (; i + lanes <= n; i += lanes)
        hn::StoreU(BinVector(df, hn::Abs(hn::Sub(hn::LoadU(df, b + i), hn::LoadU(df, a + i)))), di, bins + i);
    if (i < n) {
        HWY_ALIGN float ta[detail::kHistogramMaxLanes] = {}, tb[detail::kHistogramMaxLanes] = {};
        HWY_ALIGN int32_t out[detail::kHistogramMaxLanes];
        const size_t rest = n - i;
        for (size_t j = 0; j < rest; ++j) ta[j] = a[i + j], tb[j] = b[i + j];
        hn::Store(BinVector(df, hn::Abs(hn::Sub(hn::Load(df, tb), hn::Load(df, ta)))), di, out);
        for (size_t j = 0; j < rest; ++j) bins[i + j] = out[j];
    }
}

}  // namespace HWY_NAMESPACE
}  // namespace softcam::tonemap
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
#include <cmath>

namespace softcam::tonemap {

HWY_EXPORT(LuminanceRowKernel);
HWY_EXPORT(BinRowKernel);
HWY_EXPORT(AbsDiffBinRowKernel);

static_assert(HWY_MAX_BYTES / sizeof(float) <= detail::kHistogramMaxLanes,
              "kHistogramMaxLanes must cover the widest vector");

void LuminanceRow(const std::array<float, 3>& luma, const float* rgba, size_t n, float* luminance) {
    if (n != 0) HWY_DYNAMIC_DISPATCH(LuminanceRowKernel)(luma, rgba, n, luminance);
}
void BinRow(const float* values, size_t n, int32_t* bins) {
    if (n != 0) HWY_DYNAMIC_DISPATCH(BinRowKernel)(values, n, bins);
}
void AbsDiffBinRow(const float* a, const float* b, size_t n, int32_t* bins) {
    if (n != 0) HWY_DYNAMIC_DISPATCH(AbsDiffBinRowKernel)(a, b, n, bins);
}

void LuminanceRowReference(const std::array<float, 3>& luma, const float* rgba, size_t n, float* luminance) {
    for (size_t i = 0; i < n; ++i) {
        const float* p = rgba + 4 * i;
        const float wr = luma[0] * p[0], wg = luma[1] * p[1], wb = luma[2] * p[2];
        const float y = (wr + wg) + wb;
        luminance[i] = p[3] > 0 ? (p[3] == 1.0f ? y : y / p[3]) : 0.0f;
    }
}
void BinRowReference(const float* values, size_t n, int32_t* bins) {
    for (size_t i = 0; i < n; ++i) bins[i] = HistogramBin(values[i]);
}
void AbsDiffBinRowReference(const float* a, const float* b, size_t n, int32_t* bins) {
    for (size_t i = 0; i < n; ++i) bins[i] = HistogramBin(std::fabs(b[i] - a[i]));
}

}  // namespace softcam::tonemap
#endif  // HWY_ONCE
