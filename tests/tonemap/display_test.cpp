#include <doctest/doctest.h>

#include <cmath>

#include "tonemap/display.h"

using namespace softcam;
using namespace softcam::tonemap;

namespace {
ImageRGBA Constant(int w, int h, float r, float g, float b, float a) {
    ImageRGBA image(w, h);
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            float* p = image.Pixel(x, y);
            p[0] = r, p[1] = g, p[2] = b, p[3] = a;
        }
    return image;
}
}  // namespace

TEST_CASE("DitherNoise is deterministic triangular noise in (-1, 1) with zero mean") {
    double sum = 0, sumSquares = 0;
    const int n = 200000;
    for (int i = 0; i < n; ++i) {
        const double v = DitherNoise(uint32_t(i % 997), uint32_t(i / 997), uint32_t(i % 3));
        CHECK(v > -1.0);
        CHECK(v < 1.0);
        CHECK(v == DitherNoise(uint32_t(i % 997), uint32_t(i / 997), uint32_t(i % 3)));
        sum += v;
        sumSquares += v * v;
    }
    CHECK(std::fabs(sum / n) < 0.01);
    CHECK(sumSquares / n == doctest::Approx(1.0 / 6.0).epsilon(0.02));  // TPDF variance
}

TEST_CASE("DitherNoise is triangular, and independent across channels and neighbouring pixels") {
    // TPDF: |n| < 1/2 with probability 3/4 (a uniform +-1 would give 1/2); one hash's two halves
    // must act as two independent uniforms, and channels and neighbours must not correlate. Over
    // one period of the tile (kDitherPeriod squared pixels), each value once.
    const uint32_t period = kDitherPeriod;
    const int n = int(period * period);
    int inner = 0;
    double channels = 0, neighbours = 0, rows = 0;
    for (uint32_t y = 0; y < period; ++y)
        for (uint32_t x = 0; x < period; ++x) {
            const double v = DitherNoise(x, y, 0);
            inner += std::fabs(v) < 0.5;
            channels += v * DitherNoise(x, y, 1);
            neighbours += v * DitherNoise(x + 1, y, 0);
            rows += v * DitherNoise(x, y + 1, 0);
        }
    CHECK(double(inner) / n == doctest::Approx(0.75).epsilon(0.01));
    const double variance = 1.0 / 6.0;  // correlations below 0.01
    CHECK(std::fabs(channels / n) < 0.01 * variance);
    CHECK(std::fabs(neighbours / n) < 0.01 * variance);
    CHECK(std::fabs(rows / n) < 0.01 * variance);
}

TEST_CASE("DitherNoise repeats every kDitherPeriod pixels across and down, and nowhere sooner") {
    const uint32_t period = kDitherPeriod;
    size_t differ = 0, shorter = 0;
    for (uint32_t c = 0; c < 3; ++c)
        for (uint32_t y = 0; y < period; y += 7)
            for (uint32_t x = 0; x < period; x += 3) {
                const double v = DitherNoise(x, y, c);
                differ += v != DitherNoise(x + period, y, c);
                differ += v != DitherNoise(x, y + 5 * period, c);
                differ += v != DitherNoise(x + 3 * period, y + period, c);
                shorter += v == DitherNoise(x + period / 2, y, c);
            }
    CHECK(differ == 0);
    // A multiple of 2^-16 equal by chance now and then, not a half period.
    CHECK(shorter < 100);
}

TEST_CASE("EncodeForDisplay maps 0.18 grey to 118 on average, and constant 0 and 1 stay constant (D15)") {
    const PngImage grey = EncodeForDisplay(Constant(64, 64, 0.18f, 0.18f, 0.18f, 1), {});
    double sum = 0;
    for (size_t i = 0; i < grey.pixels.size(); i += 4) {
        CHECK(std::abs(int(grey.pixels[i]) - 118) <= 1);
        CHECK(grey.pixels[i + 3] == 255);
        sum += grey.pixels[i];
    }
    CHECK(sum / (64 * 64) == doctest::Approx(255 * 0.46136).epsilon(0.003));
    for (float v : {0.0f, 1.0f, 7.0f, -3.0f}) {
        const PngImage flat = EncodeForDisplay(Constant(16, 16, v, v, v, 1), {});
        const uint16_t expected = v >= 1.0f ? 255 : 0;
        for (size_t i = 0; i < flat.pixels.size(); i += 4) CHECK(flat.pixels[i] == expected);
    }
    // Alpha 0 is background: its colour is kept as a straight colour, without dither.
    const PngImage transparent = EncodeForDisplay(Constant(8, 8, 0.18f, 0.18f, 0.18f, 0), {});
    for (size_t i = 0; i < transparent.pixels.size(); i += 4) {
        CHECK(transparent.pixels[i] == 118);
        CHECK(transparent.pixels[i + 3] == 0);
    }
    const PngImage black = EncodeForDisplay(Constant(8, 8, 0, 0, 0, 0), {});
    for (uint16_t v : black.pixels) CHECK(v == 0);
}

TEST_CASE("EncodeForDisplay un-premultiplies, applies the exposure and the colour matrix, and clips") {
    EncodeOptions options;
    options.dither = false;
    PngImage half = EncodeForDisplay(Constant(2, 2, 0.09f, 0.09f, 0.09f, 0.5f), options);
    CHECK(half.pixels[0] == 118);
    CHECK(half.pixels[3] == 128);
    options.exposureScale = 0.25;
    PngImage darker = EncodeForDisplay(Constant(2, 2, 0.72f, 0.72f, 0.72f, 1), options);
    CHECK(darker.pixels[1] == 118);
    // ProPhoto pure green is outside sRGB: (-0.727, 1.232, -0.153) clips to (0, 1, 0).
    options.exposureScale = 1;
    options.inputPrimaries = color::ProPhoto();
    PngImage green = EncodeForDisplay(Constant(2, 2, 0, 1, 0, 1), options);
    CHECK(green.pixels[0] == 0);
    CHECK(green.pixels[1] == 255);
    CHECK(green.pixels[2] == 0);
    options.bits = 16;
    options.inputPrimaries = color::Rec709();
    PngImage deep = EncodeForDisplay(Constant(2, 2, 0.18f, 0.18f, 0.18f, 1), options);
    CHECK(deep.pixels[0] == uint16_t(std::floor(65535 * color::SrgbEncode(double(0.18f)) + 0.5)));
    CHECK(deep.pixels[3] == 65535);
}

TEST_CASE("Display targets are found by name with their curves") {
    CHECK(DisplayByName("srgb")->curve == EncodingCurve::Srgb);
    CHECK(DisplayByName("p3")->primaries == color::DisplayP3());
    CHECK(DisplayByName("rec2020")->curve == EncodingCurve::Gamma24);
    CHECK_FALSE(DisplayByName("cmyk").has_value());
    CHECK(Encode(EncodingCurve::Gamma24, 0.5) == doctest::Approx(std::pow(0.5, 1 / 2.4)).epsilon(1e-14));
}
