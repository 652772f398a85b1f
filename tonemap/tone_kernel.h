// The tone stage's per-pixel kernel (ApplyTone, exposure.h): one Highway kernel compiled for
// every target (D25) and a scalar reference, giving the same bits (tests compare them on every
// target). Internal to tonemap/; exposed for tests and bench/.
#pragma once

#include <array>
#include <cstddef>

namespace softcam::tonemap {

/// Everything the kernel needs for one frame, as float.
struct ToneKernel {
    bool compressive = false;
    float scale = 1;               ///< finalScale
    std::array<float, 3> luma{};   ///< the luminance weights (LumaWeights)
    float contrast = 1, median = 0;
    float white = 1, invWhite2 = 1;  ///< L_white and 1 / L_white^2 (rounded from double)
};

/// Tones n premultiplied RGBA pixels in place. Fixed and auto: colour x scale. Compressive: on the
/// straight colour's luminance Y (alpha 0 read as 1: a straight background colour),
/// Y' = max(c (Y - median) + median, 0), L = scale Y', L_d = 1 if L >= L_white, else
/// min(L (1 + L / L_white^2) / (1 + L), 1), colour x L_d / Y (0 where Y <= 0). Alpha is kept.
/// Dispatches to the best Highway target (or the one tests force).
void ToneRow(const ToneKernel& k, float* rgba, size_t n);
/// The scalar reference: the same operations in the same order.
void ToneRowReference(const ToneKernel& k, float* rgba, size_t n);

}  // namespace softcam::tonemap
