// The metering's per-sample kernels (statistics.h): the straight colour's luminance of a row of
// texels and the histogram bins of luminances or of their differences. One Highway kernel compiled
// for every target (D25) and a scalar reference, giving the same bits (a test compares them on
// every target). The histograms are then filled by a scalar scatter-add in integers (R18), so the
// statistics stay the same bits for every target. Internal to tonemap/; exposed for tests.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>

namespace softcam::tonemap {

/// The luminance of n premultiplied RGBA texels' straight colour, as statistics.h's Luminance and
/// StraightLuminance: y = (w0 r + w1 g) + w2 b, divided by alpha unless alpha is 1; 0 where alpha
/// is not above 0 (those samples are never binned).
void LuminanceRow(const std::array<float, 3>& luma, const float* rgba, size_t n, float* luminance);
/// HistogramBin of n values (-1 for the underflow counter).
void BinRow(const float* values, size_t n, int32_t* bins);
/// HistogramBin(|b[i] - a[i]|) of n pairs.
void AbsDiffBinRow(const float* a, const float* b, size_t n, int32_t* bins);

/// The scalar references: the same operations in the same order.
void LuminanceRowReference(const std::array<float, 3>& luma, const float* rgba, size_t n, float* luminance);
void BinRowReference(const float* values, size_t n, int32_t* bins);
void AbsDiffBinRowReference(const float* a, const float* b, size_t n, int32_t* bins);

}  // namespace softcam::tonemap
