// The display end of the pipeline (ALGORITHMS §7): exposure scale, the input -> display colour
// matrix, per-channel clip, the display's encoding curve, deterministic TPDF dither and
// quantisation (DECISIONS D15). The colour-managed form (OpenColorIO, ICC, the ProPhoto working
// space) is tonemap/color_pipeline.h; EncodeForDisplay is the fixed-exposure shortcut on the same
// SIMD kernel (display_kernel.h).
#pragma once

#include <cstdint>
#include <optional>
#include <string>

#include "core/color.h"
#include "core/image.h"
#include "core/image_io.h"

namespace softcam::tonemap {

enum class EncodingCurve {
    Srgb,      ///< IEC 61966-2-1 (sRGB and Display P3)
    Gamma24,   ///< inverse BT.1886 with zero black, V = L^(1/2.4) (Rec.2020 SDR displays)
};

/// The byte order of a window's 8-bit pixels (EncodeRowRgba8, ColorPipeline::EncodeRgba8): R, G, B,
/// A in memory, or B, G, R, A (the X11 and Windows framebuffers' XRGB8888 on a little-endian CPU).
enum class WindowByteOrder { Rgba, Bgra };

struct DisplayTarget {
    std::string name;  ///< "srgb", "p3", "rec2020"
    color::Chromaticities primaries;
    EncodingCurve curve = EncodingCurve::Srgb;
};
/// "srgb", "p3" (alias "display-p3"), "rec2020"; nullopt otherwise.
std::optional<DisplayTarget> DisplayByName(const std::string& name);

/// The encoding curve, in double with the project's math (D2): linear [0, 1] -> code value [0, 1]
/// (the IEC 61966-2-1 form for sRGB; the kernel uses OCIO's moncurve, within 1.5e-5 of it at the toe).
double Encode(EncodingCurve curve, double linear);

/// The dither noise for one channel of one pixel: TPDF in (-1, 1) LSB, n = r1 + r2 - 1 with r1, r2
/// uniform in (0, 1) from an integer hash of (x mod kDitherPeriod, y mod kDitherPeriod, channel):
/// its high and low 16 bits, each at the middle of its 2^-16 step, so n is a multiple of 2^-16,
/// symmetric about 0. Deterministic: a static view does not shimmer and tests are reproducible.
/// It repeats every kDitherPeriod pixels across and down.
double DitherNoise(uint32_t x, uint32_t y, uint32_t channel);
/// The dither noise's period: a tile of the hash's noise per channel, which ALGORITHMS §7.5's
/// ordered and blue-noise matrices allow. The vector kernels load its rows instead of hashing
/// every pixel (docs/colour.md).
inline constexpr uint32_t kDitherPeriod = 256;

struct EncodeOptions {
    double exposureScale = 1.0;                        ///< radiance multiplier (2^EV)
    color::Chromaticities inputPrimaries = color::Rec709();
    DisplayTarget display{"srgb", color::Rec709(), EncodingCurve::Srgb};
    int bits = 8;                                      ///< 8 (dithered), 10 or 16 (not dithered)
    bool dither = true;
};

/// Scene-referred premultiplied RGBA -> display-encoded PNG pixels with straight alpha, through
/// the display kernel (display_kernel.h; the curve is OCIO's sRGB moncurve, the config's).
/// 8-bit: q = clamp(floor(255 V + 0.5 + n), 0, 255), no noise where the clipped value is exactly
/// 0 or 1 or alpha is 0 (D15), so constant input gives constant output. 10/16-bit: floor(max V + 0.5).
/// The matrix is ConversionMatrix(input, display) scaled by the exposure, in float.
/// Multithreaded, deterministic (any thread count, every Highway target).
PngImage EncodeForDisplay(const ImageRGBA& scene, const EncodeOptions& options);

/// Multiplies colour (not alpha) by scale: the scene-referred EXR output "after the exposure
/// scale, before any tone curve".
void ScaleExposure(ImageRGBA& image, double scale);

}  // namespace softcam::tonemap
