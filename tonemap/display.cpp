#include "tonemap/display.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>

#include "core/error.h"
#include "core/math.h"
#include "tonemap/display_kernel.h"

namespace softcam::tonemap {

std::optional<DisplayTarget> DisplayByName(const std::string& name) {
    if (name == "srgb") return DisplayTarget{"srgb", color::Rec709(), EncodingCurve::Srgb};
    if (name == "p3" || name == "display-p3") return DisplayTarget{"p3", color::DisplayP3(), EncodingCurve::Srgb};
    if (name == "rec2020") return DisplayTarget{"rec2020", color::Rec2020(), EncodingCurve::Gamma24};
    return std::nullopt;
}

double Encode(EncodingCurve curve, double linear) {
    if (curve == EncodingCurve::Srgb) return color::SrgbEncode(linear);
    if (!(linear > 0)) return 0.0;
    return dmath::Exp2(dmath::Log2(linear) / 2.4);
}

// The kernel's noise (display_kernel.cpp): a multiple of 2^-16, exact in float.
double DitherNoise(uint32_t x, uint32_t y, uint32_t channel) { return DitherNoiseFloat(x, y, channel); }

PngImage EncodeForDisplay(const ImageRGBA& scene, const EncodeOptions& options) {
    if (options.bits != 8 && options.bits != 10 && options.bits != 16)
        throw UsageError("display encode: bits must be 8, 10 or 16, not " + std::to_string(options.bits));
    PngImage png;
    png.width = scene.Width();
    png.height = scene.Height();
    png.channels = 4;
    png.bits = options.bits;
    png.colorSpace = options.display.name;
    png.pixels.resize(scene.PixelCount() * 4);
    // The exposure scale is folded into the matrix: M (s c / a) = (s M)(c / a).
    const color::Mat3 m = color::ConversionMatrix(options.inputPrimaries, options.display.primaries);
    DisplayKernel kernel;
    for (size_t i = 0; i < 3; ++i)
        for (size_t j = 0; j < 3; ++j) kernel.matrix[3 * i + j] = float(options.exposureScale * m[i][j]);
    kernel.tables = &TablesFor(options.display.curve);
    kernel.maxCode = (1 << options.bits) - 1;
    kernel.dither = options.dither && options.bits == 8;
    EncodeImageCodes(kernel, scene, png.pixels.data());
    return png;
}

void ScaleExposure(ImageRGBA& image, double scale) {
    const float s = static_cast<float>(scale);
    tbb::parallel_for(0, image.Height(), [&](int y) {
        float* row = image.Row(y);
        for (int x = 0; x < image.Width(); ++x)
            for (int c = 0; c < 3; ++c) row[4 * x + c] *= s;
    });
}

}  // namespace softcam::tonemap
