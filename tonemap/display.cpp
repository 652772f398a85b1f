#include "tonemap/display.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>

#include "core/fp_env.h"
#include "core/math.h"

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

namespace {
// A 32-bit integer hash with good avalanche (the "lowbias32" finaliser by C. Wellons).
uint32_t Hash(uint32_t v) {
    v ^= v >> 16;
    v *= 0x7feb352dU;
    v ^= v >> 15;
    v *= 0x846ca68bU;
    v ^= v >> 16;
    return v;
}
}  // namespace

double DitherNoise(uint32_t x, uint32_t y, uint32_t channel) {
    const uint32_t seed = Hash(x ^ Hash(y ^ Hash(channel + 0x9e3779b9U)));
    const uint32_t second = Hash(seed ^ 0x5bd1e995U);
    const double r1 = (seed >> 8) * 0x1p-24, r2 = (second >> 8) * 0x1p-24;
    return r1 + r2 - 1.0;
}

PngImage EncodeForDisplay(const ImageRGBA& scene, const EncodeOptions& options) {
    PngImage png;
    png.width = scene.Width();
    png.height = scene.Height();
    png.channels = 4;
    png.bits = options.bits;
    png.colorSpace = options.display.name;
    png.pixels.resize(scene.PixelCount() * 4);
    const color::Mat3 m = color::ConversionMatrix(options.inputPrimaries, options.display.primaries);
    const double maxCode = options.bits == 16 ? 65535.0 : 255.0;
    const bool dither = options.dither && options.bits == 8;
    tbb::parallel_for(0, scene.Height(), [&](int y) {
        ScopedFpEnvironment fp;
        const float* in = scene.Row(y);
        uint16_t* out = png.pixels.data() + static_cast<size_t>(y) * scene.Width() * 4;
        for (int x = 0; x < scene.Width(); ++x) {
            const float* p = in + 4 * x;
            const double alpha = std::clamp(double(p[3]), 0.0, 1.0);
            // Un-premultiply: PNG stores straight alpha. Where alpha is 0 (background, nothing
            // seen) the stored colour is the background's, kept as a straight colour so that a
            // --background shows in viewers that ignore alpha.
            color::Vec3 rgb;
            for (int c = 0; c < 3; ++c) {
                rgb[c] = options.exposureScale * (alpha > 0 ? double(p[c]) / alpha : double(p[c]));
            }
            rgb = color::Apply(m, rgb);
            for (int c = 0; c < 3; ++c) {
                const double clipped = std::clamp(rgb[c], 0.0, 1.0);  // NaN-free: inputs are sanitised
                const double v = Encode(options.display.curve, clipped);
                double q = maxCode * v + 0.5;
                if (dither && alpha > 0 && clipped != 0.0 && clipped != 1.0) {
                    q += DitherNoise(uint32_t(x), uint32_t(y), uint32_t(c));
                }
                out[4 * x + c] = static_cast<uint16_t>(std::clamp(std::floor(q), 0.0, maxCode));
            }
            out[4 * x + 3] = static_cast<uint16_t>(std::floor(alpha * maxCode + 0.5));
        }
    });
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
