// R16's filter for a run of quads whose texels lie in in-memory arrays (DirectLevels): the
// bilinear filter of one level, and for trilinear quads the coarse level's and their lerp, with
// the four RGBA pixels of a quad in one AVX-512 vector (on narrower targets the caller filters
// pixel by pixel: two or one pixels per vector were slower there). A Highway kernel compiled for every target
// (D25, STYLE C2): every lane does what FrameSampler's per-pixel filter does for its channel
// (Sub, Mul, Add in the same order, no FMA: RASTER_RULES R9), so every target gives the
// per-pixel filter's bits.
#pragma once

#include <cstddef>
#include <cstdint>

#include "raster/texel_addressing.h"
#include "raster/texture_sampler.h"

namespace softcam::raster {

/// One run of quads that share their fine level l (FrameSampler::SampleQuads).
struct QuadFilterRun {
    /// Level l's texels (RGBA float, rows of the level's width) and their offsets, weights for
    /// the run's pixels (AddressTexelOffsets; pixel p of quad q at 4 q + p).
    const float* fine = nullptr;
    TexelOffsets fineOffsets{};
    /// Level l + 1's, for quads whose selection blends; null (and unused) when none does.
    const float* coarse = nullptr;
    TexelOffsets coarseOffsets{};
    /// Per quad: the level selection (its delta: the coarse level's weight in 1/256); null for
    /// bilinear sampling (no quad blends).
    const LevelSelection* selections = nullptr;
    /// Per quad: which pixels are covered (bit p: pixel p).
    const uint8_t* masks = nullptr;
    /// Where the run's covered pixels go (its quad 0 is out's quad 0). Helpers are filtered too
    /// (from valid texels: the addressing clamps or wraps every index) and not stored: each row's
    /// store is masked to its covered pixels, except within two rows of out.end, where each pixel
    /// is stored on its own, a helper into `helper`.
    QuadPixels out;
    float* helper = nullptr;  ///< four floats
    size_t quads = 0;
};

/// The address of quad q's P0 in `out`, as an integer: formed once per quad, for the kernel's
/// masked stores and PixelDestination.
inline uintptr_t QuadP0Address(const QuadPixels& out, size_t q) {
    return reinterpret_cast<uintptr_t>(out.frame) +
           sizeof(float) * (out.rowFloats * size_t(out.y[q]) + 4 * size_t(out.x[q]));
}
/// Where pixel p of the quad whose P0 is at `p0` goes: its pixel (rows rowFloats floats apart)
/// where the quad's mask covers it, else `helper`. A select on the addresses, formed as integers
/// (a helper's may lie outside the frame): GCC compiles the plain conditional to a branch, which
/// mispredicted at every partly covered quad. FrameSampler's per-pixel loops, and the kernel
/// near the frame's end.
inline float* PixelDestination(uintptr_t p0, size_t rowFloats, float* helper, unsigned mask, unsigned p) {
    const uintptr_t pixel = p0 + sizeof(float) * (rowFloats * (p >> 1) + 4 * (p & 1));
    const uintptr_t scratch = reinterpret_cast<uintptr_t>(helper);
    const uintptr_t select = uintptr_t{0} - ((mask >> p) & 1u);  // all ones where covered
    return reinterpret_cast<float*>((pixel & select) | (scratch & ~select));
}

/// Whether the target dispatch picks now (the best, or the one tests force) has the kernel: AVX-512.
/// On narrower targets the caller's per-pixel filter is as fast.
bool QuadFilterAvailable();
/// Filters the run: every covered pixel's out[] receives its RGBA (fine level, lerped towards the
/// coarse level by delta / 256 where the quad's delta is not 0). Dispatches as above; returns
/// false, doing nothing, where QuadFilterAvailable() is false.
bool FilterQuads(const QuadFilterRun& run);

}  // namespace softcam::raster
