#include <doctest/doctest.h>

#include <cmath>

#include "core/mip.h"

using namespace softcam;

namespace {
ImageRGBA Ramp(int w, int h) {
    ImageRGBA image(w, h);
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            float* p = image.Pixel(x, y);
            p[0] = float(x);
            p[1] = float(y);
            p[2] = float((x * 7 + y * 13) % 5);
            p[3] = 1.0f;
        }
    return image;
}
double Mean(const ImageRGBA& image, int c) {
    double sum = 0;
    for (int y = 0; y < image.Height(); ++y)
        for (int x = 0; x < image.Width(); ++x) sum += image.Pixel(x, y)[c];
    return sum / double(image.PixelCount());
}
}  // namespace

TEST_CASE("MipChain follows the floor chain down to 1x1") {
    const MipChain chain(Ramp(1000, 500));
    CHECK(chain.LevelCount() == 10);
    const int expectedW[] = {1000, 500, 250, 125, 62, 31, 15, 7, 3, 1};
    const int expectedH[] = {500, 250, 125, 62, 31, 15, 7, 3, 1, 1};
    for (int l = 0; l < chain.LevelCount(); ++l) {
        CHECK(chain.Width(l) == expectedW[l]);
        CHECK(chain.Height(l) == expectedH[l]);
        CHECK(MipChain::LevelSize(1000, l) == expectedW[l]);
    }
}

TEST_CASE("MipChain averages 2x2 blocks of even levels exactly") {
    const MipChain chain(Ramp(8, 4));
    const ImageRGBA& l1 = chain.Level(1);
    CHECK(l1.Pixel(0, 0)[0] == 0.5f);
    CHECK(l1.Pixel(3, 1)[0] == 6.5f);
    CHECK(l1.Pixel(3, 1)[1] == 2.5f);
    CHECK(l1.Pixel(2, 0)[3] == 1.0f);
}

TEST_CASE("MipChain keeps constant images constant and preserves the mean of odd sizes") {
    ImageRGBA constant(37, 19);
    for (size_t i = 0; i < constant.PixelCount() * 4; ++i) constant.Data()[i] = 0.3f;
    const MipChain flat(std::move(constant));
    for (int l = 0; l < flat.LevelCount(); ++l)
        for (int y = 0; y < flat.Height(l); ++y)
            for (int x = 0; x < flat.Width(l); ++x) CHECK(flat.Level(l).Pixel(x, y)[1] == doctest::Approx(0.3).epsilon(1e-6));
    const MipChain odd(Ramp(37, 19));
    for (int l = 1; l < odd.LevelCount(); ++l) {
        CAPTURE(l);
        for (int c = 0; c < 3; ++c) CHECK(Mean(odd.Level(l), c) == doctest::Approx(Mean(odd.Level(0), c)).epsilon(1e-5));
    }
}
