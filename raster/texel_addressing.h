// Texel addressing for many pixels of one triangle at one level, as a Highway SIMD kernel with
// dynamic dispatch (RASTER_RULES R13-R15, D4, D5; docs/rasterizer.md "Sampling"). Its reference
// is AddressLevel (texture_sampler.h), which it equals exactly wherever it accepts its input; the
// tests compare the two on every compiled target (R9, R22).
//
// AddressLevel works on int64 coordinates t = origin + (x << offsetLevel), where the origin is
// the triangle's (D4) and x the pixel's int32 offset from InterpolateTexcoords. The kernel does
// the same in int32 lanes by moving everything that depends only on the triangle into per-axis
// constants (MakeLevelAddressing). For level size S_l = S_0 >> s (a power-of-two scale; R13's
// rounded division is then (t + h) >> s with h = 2^(s-1), or 0 when s = 0) and o = offsetLevel:
//
//     o >= s:  (t + h) >> s = ((O + h) >> s) + (x << (o - s))       (x 2^o is a multiple of 2^s)
//     o <  s:  (t + h) >> s = ((O + h) >> s) + ((C + x) >> (s - o)), C = ((O + h) mod 2^s) >> o
//
// (the second because O + h = A 2^s + C 2^o + D with 0 <= D < 2^o, and floor division by powers
// of two composes). So with r = ((C + x) << L) >> R, where one of L = o - s, R = s - o is zero and
// C = 0 when L > 0, and U = A - 128 + r split as A - 128 = 256 E + F (0 <= F < 256):
//
//     i = E + ((F + r) >> 8),  alpha = (F + r) & 255
//
// followed by R15's clamp of i and i + 1, or, for a wrapped axis, their reduction modulo S_l (the
// origin is first reduced modulo the period 256 S_0, which moves i by whole periods only). Every
// step is exact int32 arithmetic when |x| <= 2^24, |E| <= 2^28 and |r| < 2^30; the kernel checks
// |x| and the wrapped indices' range per call and reports when the fast path does not apply.
#pragma once

#include <cstddef>
#include <cstdint>

namespace softcam::raster {

/// Buffers passed to AddressTexels hold n rounded up to a multiple of this many elements (the
/// widest int32 vector), and the kernel reads and writes all of them: callers pad x with zeros.
inline constexpr size_t kAddressBlock = 16;
/// The fast path's bound on |x| (offsets in units of 2^offsetLevel / 256 level-0 texels).
inline constexpr int32_t kAddressOffsetLimit = int32_t{1} << 24;

/// The s with size0 = size << s (a level that is level 0 scaled by a power of two, where R13's
/// rounded division is a shift), or -1 when there is none (a level of a chain whose sizes were not
/// all even).
int PowerOfTwoShift(int size, int size0);

/// One axis of one level for one triangle.
struct AxisAddressing {
    int32_t c = 0;           ///< C
    int32_t shiftLeft = 0;   ///< L
    int32_t shiftRight = 0;  ///< R
    int32_t fraction = 0;    ///< F, 0..255
    int32_t base = 0;        ///< E
    int32_t size = 1;        ///< S_l
    bool wrap = false;
};

struct LevelAddressing {
    AxisAddressing u, v;
};

/// The constants for a triangle with origin (originU, originV) (1/256 level-0 texels) and offset
/// level `offsetLevel`, sampled at a level of size levelWidth x levelHeight of a chain whose level
/// 0 is width0 x height0, u wrapping when wrapU. False when the kernel cannot take it exactly (a
/// level that is not level 0 scaled by a power of two or is wider or taller than 2^28, an origin
/// far outside the texture where AddressLevel's saturation could act, or an offset level above
/// 14, or more than 5 above the level's scale shift).
bool MakeLevelAddressing(int64_t originU, int64_t originV, int offsetLevel, int levelWidth, int levelHeight,
                         int width0, int height0, bool wrapU, LevelAddressing* out);

/// The footprint of each pixel, SoA: the columns i0, i1 and rows j0, j1 of its four texels and
/// the weights alpha, beta (0..255), as AddressLevel's TexelFootprint.
struct TexelAddresses {
    int32_t *i0, *i1, *j0, *j1;
    int32_t *alpha, *beta;
};

/// Addresses n pixels with offsets qu, qv (buffers padded to kAddressBlock, see above). Returns
/// false, with the outputs unspecified, when some |x| exceeds kAddressOffsetLimit or a wrapped
/// index lies more than one period outside the level: the caller then uses AddressLevel. The
/// results equal AddressLevel's exactly otherwise. Dispatches to the best Highway target, or the
/// one tests select.
bool AddressTexels(const LevelAddressing& level, const int32_t* qu, const int32_t* qv, size_t n,
                   const TexelAddresses& out);

/// The footprint of each pixel in a level held as one array of rows of `levelWidth` RGBA float
/// texels: the index of each of the four texels' first float in it, o = 4 (j * levelWidth + i)
/// (o00 = (i0, j0), o10 = (i1, j0), o01 = (i0, j1), o11 = (i1, j1)), and the weights as floats,
/// alpha / 256 and beta / 256 (exact). In floats, not texels: the sampler's load then needs no
/// shift (x86 addressing scales an index by at most 8, a texel is 16 bytes).
struct TexelOffsets {
    uint32_t *o00, *o10, *o01, *o11;
    float *alpha, *beta;
};

/// AddressTexels' footprints as TexelOffsets (the same buffer rules), for a level of levelWidth x
/// levelHeight texels; false where AddressTexels is, or where levelWidth * levelHeight exceeds
/// 2^30 (an offset would not fit uint32).
bool AddressTexelOffsets(const LevelAddressing& level, int levelWidth, int levelHeight, const int32_t* qu,
                         const int32_t* qv, size_t n, const TexelOffsets& out);

}  // namespace softcam::raster
