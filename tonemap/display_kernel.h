// The per-pixel display-encode kernel (docs/colour.md): un-premultiply, 3x3 matrix to the
// display's linear RGB, per-channel clip to [0, 1], the encoding curve, TPDF dither (D15) and
// quantisation. One Highway kernel compiled for every target (D25, STYLE C2) and a scalar
// reference; both give the same bits (RASTER_RULES R9, R21: float Mul/Add/Div, Floor, integer
// ops and table lookups only, no MulAdd, no libm; Min/Max only on NaN-free data).
//
// The curve, for v in [0, 1] (the clipped linear value):
//   pure power p = v^(1/g) = S[e] * G(t), where v = 2^(e-127) (1.5 + t), i.e. e is v's biased
//   float exponent and t = f - 1/2 with f its 23 mantissa bits as a fraction (exact);
//   S[e] = 2^((e-127)/g) (times 1 + offset for the sRGB curve), S[0] = 0 (zero and subnormals);
//   G(t) = c0 + t (c1 + t (c2 + ... t c7)), Horner in float with separate Mul and Add: the
//   degree-7 Chebyshev interpolant of (1.5 + t)^(1/g) on [-1/2, 1/2] (within 4e-8 of it; 1.5e-7
//   evaluated in float); for codes of at most 8 bits the degree-4 one (kPowerDegree8, 1.4e-5).
//   S and c are computed in double with dmath (D2) and rounded to float.
//   A polynomial and not a table: the table's two gathers per channel were 45% of the kernel's
//   time on AVX-512 (docs/benchmarks.md, 2026-12-22).
//   sRGB curve (OCIO's ExponentWithLinearTransform, gamma 2.4, offset 0.055, inverse: the
//   "moncurve", whose linear toe meets the power segment with equal value and slope):
//   V = v <= breakLinear ? v * slope : p - offset, and V = 1 exactly at v = 1.
//   Max error against the exact curve in double: 1.7e-7 (sRGB), 1.5e-7 (Rec.2020), measured over
//   every 257th float in [0, 1] by tests/tonemap/color_pipeline_test.cpp; the degree-4 curve of
//   8-bit codes about 1.1e-5 (0.0027 of a code), inside its 1.4e-5 bound.
// NaN colour -> 0; +-Inf and huge values are clamped to +-1e30 before the matrix, so the matrix
// is finite; NaN alpha -> 0, alpha clamped to [0, 1].
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>

#include "tonemap/display.h"

namespace softcam::tonemap {

/// The dither's 32-bit integer hash (the "lowbias32" finaliser by C. Wellons): DitherNoise
/// (display.h) hashes with it, and the vector kernels' tile is built from DitherNoise.
inline uint32_t DitherHash(uint32_t v) {
    v ^= v >> 16;
    v *= 0x7feb352dU;
    v ^= v >> 15;
    v *= 0x846ca68bU;
    v ^= v >> 16;
    return v;
}

/// The first of the 16 exponents whose S the vector kernel may take by permutes (CurveTables::
/// scaleWindow): 2^-15 and up.
inline constexpr int kScaleWindowBase = 112;

/// The degree of G, the polynomial for the power segment's mantissa part (above).
inline constexpr int kPowerDegree = 7;
/// G's degree for codes of at most 8 bits (maxCode <= 255; the float values and deeper codes
/// keep kPowerDegree): within 1.4e-5 of the curve, 0.004 of a code, where the dither's steps
/// are 2^-16 of one and its noise +-1. Three Mul and three Add fewer per channel: 12% of
/// display_encode_rgba8's time on AVX3_DL (docs/benchmarks.md, 2026-12-22).
inline constexpr int kPowerDegree8 = 4;
static_assert(kPowerDegree8 < kPowerDegree, "the 8-bit curve is the shorter one");

struct CurveTables {
    std::array<float, 128> scale{};    ///< S[e], e = biased float exponent 0..127
    /// The linear toe covers every value below 2^(kScaleWindowBase - 127): the power segment only
    /// needs S[kScaleWindowBase..127].
    bool scaleWindow = false;
    /// G's coefficients c0..c7 (above), lowest power first.
    std::array<float, kPowerDegree + 1> power{};
    /// The same of degree kPowerDegree8, for codes of at most 8 bits.
    std::array<float, kPowerDegree8 + 1> power8{};
    /// G's coefficients of degree kPowerDegree or kPowerDegree8.
    const float* Power(int degree) const { return degree == kPowerDegree8 ? power8.data() : power.data(); }
    bool linearToe = false;            ///< the sRGB moncurve's linear segment applies
    float breakLinear = 0;             ///< v <= breakLinear: V = v * slope
    float slope = 1;
    float offset = 0;                  ///< subtracted after the power segment
};
/// The tables for a curve (thread-safe, computed once per curve and cached).
const CurveTables& TablesFor(EncodingCurve curve);
/// The curve in double, exactly as the config defines it (the moncurve for sRGB/P3, the pure
/// 1/2.4 power for Rec.2020): the reference the tables are measured against. v in [0, 1].
double ExactCurve(EncodingCurve curve, double v);

/// Everything the kernel needs for one image.
struct DisplayKernel {
    /// Straight (un-premultiplied) input RGB -> linear display RGB, row-major: out_r = m[0] r +
    /// m[1] g + m[2] b, multiplied then added left to right.
    std::array<float, 9> matrix{};
    const CurveTables* tables = nullptr;
    /// 255, 1023 or 65535 for codes; the float kernel ignores it.
    int maxCode = 255;
    /// TPDF dither of +-1 LSB before rounding (D15: not where the clipped value is exactly 0 or 1
    /// or alpha is 0).
    bool dither = true;

    /// G's degree for this kernel's codes (the float values take kPowerDegree).
    int CodesDegree() const { return maxCode <= 255 ? kPowerDegree8 : kPowerDegree; }
};

/// Encodes n pixels of one row (premultiplied float RGBA, any values) into codes (n * 4 values,
/// straight alpha, 0..maxCode). x0 and y are the pixels' image coordinates (the dither's hash).
/// Dispatches to the best Highway target (or the one hwy::SetSupportedTargetsForTest forces).
void EncodeRowCodes(const DisplayKernel& k, const float* rgba, size_t n, uint32_t x0, uint32_t y, uint16_t* out);
/// EncodeRowCodes' codes as a window's 8-bit pixels: each colour code shifted right by `shift` (0
/// for 8-bit codes, bits - 8 for deeper ones), alpha 255, in `order`. The same codes, without the
/// 16-bit row.
void EncodeRowRgba8(const DisplayKernel& k, const float* rgba, size_t n, uint32_t x0, uint32_t y, int shift,
                    uint8_t* out, WindowByteOrder order = WindowByteOrder::Rgba);
/// As EncodeRowCodes, display-encoded float values in [0, 1] and straight alpha, no dither.
void EncodeRowFloat(const DisplayKernel& k, const float* rgba, size_t n, float* out);

/// EncodeRowCodes over every row of an image, rows in parallel (oneTBB), each task under
/// ScopedFpEnvironment: out holds width * height * 4 codes. The same bits for any thread count.
void EncodeImageCodes(const DisplayKernel& k, const ImageRGBA& image, uint16_t* out);
/// EncodeRowFloat over every row, in parallel.
void EncodeImageFloat(const DisplayKernel& k, const ImageRGBA& image, ImageRGBA* out);

/// The scalar references: the same operations in the same order in plain C++, one pixel at a time.
void EncodeRowCodesScalar(const DisplayKernel& k, const float* rgba, size_t n, uint32_t x0, uint32_t y,
                          uint16_t* out);
void EncodeRowFloatScalar(const DisplayKernel& k, const float* rgba, size_t n, float* out);

/// The dither noise as the kernel applies it, which DitherNoise (display.h) returns: of the hash
/// of (x mod kDitherPeriod, y mod kDitherPeriod, channel), the two 16-bit halves, each at the
/// middle of its 2^-16 step, summed minus 1: a multiple of 2^-16 in (-1, 1), exact in float.
float DitherNoiseFloat(uint32_t x, uint32_t y, uint32_t channel);

/// Quantises one display-encoded value (the OCIO and ICC paths, after their own transforms):
/// NaN -> 0, clip to [0, 1], then floor(maxCode V + 0.5 + n) clamped, n = the dither noise
/// where `dither` and the clipped value is neither 0 nor 1 (the caller passes dither = false
/// for alpha 0).
uint16_t QuantiseEncoded(float v, int maxCode, bool dither, uint32_t x, uint32_t y, uint32_t channel);

}  // namespace softcam::tonemap
