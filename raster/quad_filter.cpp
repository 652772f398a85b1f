// The quad filter (quad_filter.h), compiled once per Highway target (D25) through the
// foreach_target re-inclusion pattern (STYLE C2). On AVX-512, lanes are the channels of a quad's
// four pixels: a vector holds four RGBA texels, one per 128-bit block, each loaded from its own
// address. Operations: 128-bit loads, 256-bit masked stores (BlendedStore), Combine,
// LowerHalf/UpperHalf, TableLookupLanes
// (the weights' broadcast to their pixel's block), float Sub, Mul, Add: the per-pixel filter's
// operations in its order (texture_sampler.cpp: Lerp, BilinearTexelsWeighted), lane by lane.
// Other targets decline (FilterQuads returns false): the caller's per-pixel filter is faster there.
#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "raster/quad_filter.cpp"
#include <hwy/foreach_target.h>  // IWYU pragma: keep
#include <hwy/highway.h>

#include "raster/quad_filter.h"

HWY_BEFORE_NAMESPACE();
namespace softcam::raster {
namespace HWY_NAMESPACE {
namespace hn = hwy::HWY_NAMESPACE;

// A kernel on AVX-512 only, a quad per vector. Narrower targets have none: the caller's
// per-pixel loop in four floats was faster there than two pixels per AVX2 vector or one per SSE4
// vector in Highway vectors, and than that loop moved here (`softcam_bench --only kernels`,
// sample_quads_magnified AVX2 2.64 -> 3.18 and 2.75 ns a pixel, SSE4 3.64 -> 3.96 and 3.80;
// docs/benchmarks.md). The preprocessor chooses: the 512-bit types do not exist on narrower
// targets. AVX3, AVX3_DL (and later Highways' AVX3_ZEN4, _SPR):
#if !(HWY_ARCH_X86 && HWY_TARGET <= HWY_AVX3)

bool QuadFilterAvailableKernel() { return false; }
bool FilterQuadsKernel(const QuadFilterRun&) { return false; }

#else

using DF = hn::Full512<float>;  // a quad's four RGBA pixels, one per 128-bit block
using VF = hn::Vec<DF>;
using D4 = hn::Full128<float>;

// The texels at texels + o[0 .. 3], one per block.
HWY_INLINE VF LoadTexels(const float* HWY_RESTRICT texels, const uint32_t* o) {
    const D4 d4;
    const hn::Full256<float> d8;
    const auto low = hn::Combine(d8, hn::LoadU(d4, texels + o[1]), hn::LoadU(d4, texels + o[0]));
    const auto high = hn::Combine(d8, hn::LoadU(d4, texels + o[3]), hn::LoadU(d4, texels + o[2]));
    return hn::Combine(DF(), high, low);
}

// The quad's covered pixels stored at their addresses: P0 and P1 are adjacent in the top row, P2
// and P3 in the next, so each row is one 256-bit store masked to the covered pixels' lanes (four
// 128-bit stores, each to its pixel or to a scratch pixel chosen by the mask, took three extracts
// and the selects' integer work besides). A row store spans two pixels whether or not they are
// covered, so it is used only where both lie inside the frame's memory (`end`): an uncovered
// pixel past the frame's last row or column may lie on an unmapped page, and a masked store
// faulted there on this machine's CPU although its lanes were masked off. Near the end each
// pixel is stored on its own, a helper into `helper`.
HWY_NOINLINE void StorePixels(VF v, uintptr_t p0, size_t rowFloats, unsigned mask, float* helper) {
    const D4 d4;
    const hn::Full256<float> d8;
    const auto low = hn::LowerHalf(d8, v), high = hn::UpperHalf(d8, v);
    hn::StoreU(hn::LowerHalf(d4, low), d4, PixelDestination(p0, rowFloats, helper, mask, 0));
    hn::StoreU(hn::UpperHalf(d4, low), d4, PixelDestination(p0, rowFloats, helper, mask, 1));
    hn::StoreU(hn::LowerHalf(d4, high), d4, PixelDestination(p0, rowFloats, helper, mask, 2));
    hn::StoreU(hn::UpperHalf(d4, high), d4, PixelDestination(p0, rowFloats, helper, mask, 3));
}

HWY_INLINE void StoreCovered(VF v, uintptr_t p0, size_t rowFloats, unsigned mask, uintptr_t end, float* helper) {
    const hn::Full256<float> d8;
    const uintptr_t bottom = p0 + sizeof(float) * rowFloats;
    if (HWY_LIKELY(bottom + 8 * sizeof(float) <= end)) {
        // Per row's two pixels: the eight lanes' mask bits (pixel 0: lanes 0-3, pixel 1: 4-7).
        static constexpr uint8_t kLanes[4] = {0x00, 0x0F, 0xF0, 0xFF};
        hn::BlendedStore(hn::LowerHalf(d8, v), hn::LoadMaskBits(d8, &kLanes[mask & 3]), d8, reinterpret_cast<float*>(p0));
        hn::BlendedStore(hn::UpperHalf(d8, v), hn::LoadMaskBits(d8, &kLanes[(mask >> 2) & 3]), d8,
                         reinterpret_cast<float*>(bottom));
        return;
    }
    StorePixels(v, p0, rowFloats, mask, helper);  // out of line: rare, and the loop stays tight
}

// A quad's four weights w[0..3], each over its pixel's block.
HWY_INLINE VF Weights(const float* HWY_RESTRICT w) {
    const DF df;
    // Every block of LoadDup128 holds the four weights; block b takes lane b.
    alignas(64) static constexpr int32_t kBlockOfPixel[16] = {0, 0, 0, 0, 1, 1, 1, 1, 2, 2, 2, 2, 3, 3, 3, 3};
    return hn::TableLookupLanes(hn::LoadDup128(df, w), hn::SetTableIndices(df, kBlockOfPixel));
}

HWY_INLINE VF Lerp(VF x, VF y, VF t) {
    const VF d = hn::Sub(y, x);
    const VF td = hn::Mul(t, d);
    return hn::Add(x, td);
}

// R16's bilinear filter of one level for the quad whose first pixel is k.
HWY_INLINE VF Bilinear(const float* HWY_RESTRICT texels, const TexelOffsets& o, size_t k) {
    const VF a = Weights(o.alpha + k), b = Weights(o.beta + k);
    const VF row0 = Lerp(LoadTexels(texels, o.o00 + k), LoadTexels(texels, o.o10 + k), a);
    const VF row1 = Lerp(LoadTexels(texels, o.o01 + k), LoadTexels(texels, o.o11 + k), a);
    return Lerp(row0, row1, b);
}

bool QuadFilterAvailableKernel() { return true; }

bool FilterQuadsKernel(const QuadFilterRun& run) {
    const DF df;
    // The run's inputs as locals: the pixel stores may alias them as far as the compiler knows.
    const float* const fine = run.fine;
    const float* const coarse = run.coarse;
    const TexelOffsets fineOffsets = run.fineOffsets, coarseOffsets = run.coarseOffsets;
    const LevelSelection* const selections = run.selections;
    const uint8_t* const masks = run.masks;
    const QuadPixels out = run.out;
    float* const helper = run.helper;
    const uintptr_t end = reinterpret_cast<uintptr_t>(out.end);  // 0: unknown, every pixel on its own
    const size_t quads = run.quads;
    for (size_t q = 0; q < quads; ++q) {
        const unsigned mask = masks[q];
        const int delta = selections ? selections[q].delta : 0;
        const VF weight = hn::Set(df, static_cast<float>(delta) * (1.0f / 256.0f));
        const size_t k = 4 * q;
        VF rgba = Bilinear(fine, fineOffsets, k);
        if (delta != 0) rgba = Lerp(rgba, Bilinear(coarse, coarseOffsets, k), weight);  // per quad
        StoreCovered(rgba, QuadP0Address(out, q), out.rowFloats, mask, end, helper);
    }
    return true;
}

#endif

}  // namespace HWY_NAMESPACE
}  // namespace softcam::raster
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
namespace softcam::raster {

HWY_EXPORT(QuadFilterAvailableKernel);
HWY_EXPORT(FilterQuadsKernel);

bool QuadFilterAvailable() { return HWY_DYNAMIC_DISPATCH(QuadFilterAvailableKernel)(); }

bool FilterQuads(const QuadFilterRun& run) { return HWY_DYNAMIC_DISPATCH(FilterQuadsKernel)(run); }

}  // namespace softcam::raster
#endif  // HWY_ONCE
