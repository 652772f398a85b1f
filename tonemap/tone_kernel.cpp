// The tone stage's per-pixel kernel (exposure.h, ApplyTone), compiled once per Highway target
// (D25) through the foreach_target re-inclusion pattern (STYLE C2). Lanes are pixels. Only
// correctly rounded IEEE operations in a fixed order (Mul, Add, Sub, Div, compares, IfThenElse;
// Min/Max on NaN-free data; no MulAdd, RASTER_RULES R21), so every target gives the bits of the
// scalar reference, ToneRowReference.
#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "tonemap/tone_kernel.cpp"
#include <hwy/foreach_target.h>  // IWYU pragma: keep
#include <hwy/highway.h>

#include "tonemap/tone_kernel.h"

#ifndef SOFTCAM_TONEMAP_TONE_KERNEL_CONSTANTS
#define SOFTCAM_TONEMAP_TONE_KERNEL_CONSTANTS
namespace softcam::tonemap::detail {
inline constexpr size_t kToneMaxLanes = 16;  // AVX-512 floats: the tail buffer's size
}
#endif

HWY_BEFORE_NAMESPACE();
namespace softcam::tonemap {
namespace HWY_NAMESPACE {
namespace hn = hwy::HWY_NAMESPACE;

using DF = hn::ScalableTag<float>;
using VF = hn::Vec<DF>;

HWY_INLINE void ToneVector(DF df, const ToneKernel& k, float* HWY_RESTRICT rgba) {
    VF r, g, b, a;
    hn::LoadInterleaved4(df, rgba, r, g, b, a);
    if (!k.compressive) {
        const VF s = hn::Set(df, k.scale);
        hn::StoreInterleaved4(hn::Mul(r, s), hn::Mul(g, s), hn::Mul(b, s), a, df, rgba);
        return;
    }
    const VF zero = hn::Zero(df), one = hn::Set(df, 1.0f);
    const VF alpha = hn::IfThenElse(hn::Gt(a, zero), a, one);
    const VF luminance = hn::Add(hn::Add(hn::Mul(hn::Set(df, k.luma[0]), r), hn::Mul(hn::Set(df, k.luma[1]), g)),
                                 hn::Mul(hn::Set(df, k.luma[2]), b));
    const VF y = hn::Div(luminance, alpha);
    const VF median = hn::Set(df, k.median);
    const VF boosted = hn::Max(hn::Add(hn::Mul(hn::Set(df, k.contrast), hn::Sub(y, median)), median), zero);
    const VF l = hn::Mul(hn::Set(df, k.scale), boosted);
    const VF reinhard = hn::Min(hn::Div(hn::Mul(l, hn::Add(one, hn::Mul(l, hn::Set(df, k.invWhite2)))), hn::Add(one, l)), one);
    const VF display = hn::IfThenElse(hn::Ge(l, hn::Set(df, k.white)), one, reinhard);
    const VF factor = hn::IfThenElseZero(hn::Gt(y, zero), hn::Div(display, y));
    hn::StoreInterleaved4(hn::Mul(r, factor), hn::Mul(g, factor), hn::Mul(b, factor), a, df, rgba);
}

void ToneRowKernel(const ToneKernel& k, float* rgba, size_t n) {
    const DF df;
    const size_t lanes = hn::Lanes(df);
    size_t i = 0;
    for (; i + lanes <= n; i += lanes) ToneVector(df, k, rgba + 4 * i);
    if (i < n) {
        // The tail through a padded copy (STYLE C4).
        HWY_ALIGN float tail[4 * detail::kToneMaxLanes] = {};
        const size_t rest = n - i;
        for (size_t j = 0; j < 4 * rest; ++j) tail[j] = rgba[4 * i + j];
        ToneVector(df, k, tail);
        for (size_t j = 0; j < 4 * rest; ++j) rgba[4 * i + j] = tail[j];
    }
}

}  // namespace HWY_NAMESPACE
}  // namespace softcam::tonemap
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
#include <algorithm>

namespace softcam::tonemap {

HWY_EXPORT(ToneRowKernel);

static_assert(HWY_MAX_BYTES / sizeof(float) <= detail::kToneMaxLanes, "kToneMaxLanes must cover the widest vector");

void ToneRow(const ToneKernel& k, float* rgba, size_t n) {
    if (n == 0) return;
    HWY_DYNAMIC_DISPATCH(ToneRowKernel)(k, rgba, n);
}

void ToneRowReference(const ToneKernel& k, float* rgba, size_t n) {
    for (size_t i = 0; i < n; ++i) {
        float* p = rgba + 4 * i;
        if (!k.compressive) {
            p[0] *= k.scale, p[1] *= k.scale, p[2] *= k.scale;
            continue;
        }
        // Alpha 0 holds a straight background colour: toned as a covered pixel.
        const float alpha = p[3] > 0 ? p[3] : 1.0f;
        const float wr = k.luma[0] * p[0], wg = k.luma[1] * p[1], wb = k.luma[2] * p[2];
        const float y = ((wr + wg) + wb) / alpha;
        const float boosted = std::max(k.contrast * (y - k.median) + k.median, 0.0f);
        const float l = k.scale * boosted;
        // L_d(L_white) = 1 and L_d rises: at or past L_white the pixel is white.
        const float display = l >= k.white ? 1.0f : std::min(l * (1.0f + l * k.invWhite2) / (1.0f + l), 1.0f);
        const float factor = y > 0 ? display / y : 0.0f;
        p[0] *= factor, p[1] *= factor, p[2] *= factor;
    }
}

}  // namespace softcam::tonemap
#endif  // HWY_ONCE
