#include "core/image_compare.h"

#include <doctest/doctest.h>

#include <cmath>

#include "core/color.h"
#include "core/error.h"
#include "core/image.h"

namespace softcam {
namespace {

// An opaque image whose channel values are code values / 255 of an 8-bit file.
ImageRGBA Opaque(int width, int height, int code = 128) {
    ImageRGBA image(width, height);
    for (int y = 0; y < height; ++y) {
        for (int x = 0; x < width; ++x) {
            float* p = image.Pixel(x, y);
            p[0] = static_cast<float>((code + x) % 256) / 255.0f;
            p[1] = static_cast<float>((code + y) % 256) / 255.0f;
            p[2] = static_cast<float>(code) / 255.0f;
            p[3] = 1.0f;
        }
    }
    return image;
}

uint64_t Sum(const LsbHistogram& h) {
    uint64_t total = 0;
    for (uint64_t v : h) total += v;
    return total;
}

}  // namespace

TEST_CASE("CompareImages reports identical images as zero differences with infinite PSNR") {
    const ImageRGBA a = Opaque(37, 21);
    const ImageRGBA b = a.Clone();
    const ImageComparison r = CompareImages(a, b);
    CHECK(r.Identical());
    CHECK(r.width == 37);
    CHECK(r.height == 21);
    CHECK(r.pixelCount == 37u * 21u);
    CHECK(r.coveredBoth == r.pixelCount);
    CHECK(r.coverageMismatchCount == 0);
    CHECK(r.alphaMismatchCount == 0);
    CHECK(r.colorLsbHistogram[0] == 3 * r.pixelCount);
    CHECK(Sum(r.colorLsbHistogram) == 3 * r.pixelCount);
    CHECK(r.pixelMaxLsbHistogram[0] == r.pixelCount);
    CHECK(r.alphaLsbHistogram[0] == r.pixelCount);
    CHECK(MaxLsb(r.colorLsbHistogram) == 0);
    CHECK(r.maxAbsDelta == 0.0);
    CHECK(r.meanAbsDelta == 0.0);
    CHECK(r.mse == 0.0);
    CHECK(std::isinf(r.psnrDb));
    CHECK(r.psnrDb > 0.0);
    CHECK(r.worst.x == -1);
    CHECK(r.worstAlpha.x == -1);
}

TEST_CASE("CompareImages counts a one-LSB change in one pixel exactly once") {
    const ImageRGBA a = Opaque(64, 40);
    ImageRGBA b = a.Clone();
    // Green of pixel (17, 29) goes from code 157 to 158.
    b.Pixel(17, 29)[1] = 158.0f / 255.0f;
    REQUIRE(a.Pixel(17, 29)[1] == 157.0f / 255.0f);
    const ImageComparison r = CompareImages(a, b);
    CHECK_FALSE(r.Identical());
    CHECK(r.coverageMismatchCount == 0);
    CHECK(r.colorLsbHistogram[1] == 1);
    CHECK(r.colorLsbHistogram[0] == 3 * r.pixelCount - 1);
    CHECK(MaxLsb(r.colorLsbHistogram) == 1);
    CHECK(r.pixelMaxLsbHistogram[1] == 1);
    CHECK(r.channels[1].lsbHistogram[1] == 1);
    CHECK(MaxLsb(r.channels[0].lsbHistogram) == 0);
    CHECK(MaxLsb(r.channels[2].lsbHistogram) == 0);
    const auto buckets = CoarseBuckets(r.colorLsbHistogram);
    CHECK(buckets[1] == 1);
    CHECK(buckets[0] == 3 * r.pixelCount - 1);
    for (int i = 2; i < kCoarseBuckets; ++i) CHECK(buckets[static_cast<size_t>(i)] == 0);
    CHECK(r.worst.x == 17);
    CHECK(r.worst.y == 29);
    CHECK(r.worst.channel == 1);
    CHECK(r.worst.a == doctest::Approx(157.0 / 255.0).epsilon(1e-7));
    CHECK(r.worst.b == doctest::Approx(158.0 / 255.0).epsilon(1e-7));
    CHECK(r.maxAbsDelta == doctest::Approx(1.0 / 255.0).epsilon(1e-6));
    CHECK(std::isfinite(r.psnrDb));
}

TEST_CASE("CompareImages puts a larger change into the right coarse bucket and picks the worst") {
    const ImageRGBA a = Opaque(16, 16, 10);
    ImageRGBA b = a.Clone();
    b.Pixel(3, 4)[0] += 5.0f / 255.0f;   // 5 LSB: bucket 4-7
    b.Pixel(9, 2)[2] += 40.0f / 255.0f;  // 40 LSB: bucket 32+
    const ImageComparison r = CompareImages(a, b);
    const auto buckets = CoarseBuckets(r.colorLsbHistogram);
    CHECK(buckets[4] == 1);
    CHECK(buckets[7] == 1);
    CHECK(r.colorLsbHistogram[5] == 1);
    CHECK(r.colorLsbHistogram[40] == 1);
    CHECK(r.worst.x == 9);
    CHECK(r.worst.y == 2);
    CHECK(r.worst.channel == 2);
    CHECK(std::string(kCoarseBucketLabels[7]) == "32+");
}

TEST_CASE("CompareImages counts a coverage change of one pixel") {
    const ImageRGBA a = Opaque(20, 10);
    ImageRGBA b = a.Clone();
    float* p = b.Pixel(5, 7);
    p[0] = p[1] = p[2] = p[3] = 0.0f;  // transparent in B, opaque in A
    const ImageComparison r = CompareImages(a, b);
    CHECK(r.coveredA == 200);
    CHECK(r.coveredB == 199);
    CHECK(r.coveredBoth == 199);
    CHECK(r.coverageMismatchCount == 1);
    CHECK(r.alphaMismatchCount == 1);
    CHECK(r.maxAlphaDelta == 1.0);
    CHECK(r.worstAlpha.x == 5);
    CHECK(r.worstAlpha.y == 7);
    CHECK(r.worstAlpha.channel == 3);
    // The uncovered pixel is left out of the colour statistics.
    CHECK(Sum(r.colorLsbHistogram) == 3 * 199);
    CHECK(r.maxAbsDelta == 0.0);
    CHECK(std::isinf(r.psnrDb));
    CHECK_FALSE(r.Identical());
}

TEST_CASE("CompareImages counts an alpha change that keeps coverage separately") {
    const ImageRGBA a = Opaque(8, 8);
    ImageRGBA b = a.Clone();
    b.Pixel(2, 3)[3] = 254.0f / 255.0f;
    const ImageComparison r = CompareImages(a, b);
    CHECK(r.coverageMismatchCount == 0);
    CHECK(r.alphaMismatchCount == 1);
    CHECK(r.alphaLsbHistogram[1] == 1);
    CHECK(r.maxAlphaDelta == doctest::Approx(1.0 / 255.0).epsilon(1e-6));
}

TEST_CASE("CompareImages gives the exact PSNR of a constant offset") {
    SUBCASE("offset 0.125 (exact in float): 20 log10(8) dB") {
        ImageRGBA a(31, 17);
        ImageRGBA b(31, 17);
        for (size_t i = 0; i < a.PixelCount(); ++i) {
            float* pa = a.Data() + 4 * i;
            float* pb = b.Data() + 4 * i;
            pa[0] = pa[1] = pa[2] = 0.25f;
            pb[0] = pb[1] = pb[2] = 0.375f;
            pa[3] = pb[3] = 1.0f;
        }
        const ImageComparison r = CompareImages(a, b);
        CHECK(r.mse == 0.015625);
        CHECK(std::fabs(r.psnrDb - 20.0 * std::log10(8.0)) < 1e-9);
        CHECK(r.meanAbsDelta == 0.125);
        CHECK(r.colorLsbHistogram[32] == 3 * r.pixelCount);  // 0.125 * 255 = 31.875 -> 32
    }
    SUBCASE("offset 0.1: 20 dB") {
        ImageRGBA a(50, 30);
        ImageRGBA b(50, 30);
        for (size_t i = 0; i < a.PixelCount(); ++i) {
            float* pa = a.Data() + 4 * i;
            float* pb = b.Data() + 4 * i;
            pa[0] = pa[1] = pa[2] = 0.0f;
            pb[0] = pb[1] = pb[2] = 0.1f;
            pa[3] = pb[3] = 1.0f;
        }
        const ImageComparison r = CompareImages(a, b);
        // Δ is the float nearest 0.1, so the PSNR is exactly -20 log10(0.1f): 20 dB up to the
        // float rounding of 0.1 (1.5e-8 relative, 1.3e-7 dB).
        const double delta = static_cast<double>(0.1f);
        CHECK(std::fabs(r.psnrDb - (-20.0 * std::log10(delta))) < 1e-9);
        CHECK(std::fabs(r.psnrDb - 20.0) < 2e-7);
    }
}

TEST_CASE("CompareImages clamps to [0, 1] for the histogram and PSNR but not for max |d|") {
    ImageRGBA a(2, 1);
    ImageRGBA b(2, 1);
    // Both above 1 in red: no LSB difference, but an unclamped |d| of 3.
    a.Pixel(0, 0)[0] = 2.0f;
    b.Pixel(0, 0)[0] = 5.0f;
    a.Pixel(0, 0)[3] = b.Pixel(0, 0)[3] = 1.0f;
    a.Pixel(1, 0)[3] = b.Pixel(1, 0)[3] = 1.0f;
    const ImageComparison r = CompareImages(a, b);
    CHECK(r.colorLsbHistogram[0] == 6);
    CHECK(r.mse == 0.0);
    CHECK(std::isinf(r.psnrDb));
    CHECK(r.maxAbsDelta == 3.0);
    CHECK(r.worst.x == 0);
    CHECK(r.worst.channel == 0);
}

TEST_CASE("CompareImages throws on a size mismatch") {
    const ImageRGBA a(10, 10);
    const ImageRGBA b(10, 11);
    CHECK_THROWS_AS(CompareImages(a, b), Error);
    CHECK_THROWS_WITH(CompareImages(a, b), doctest::Contains("10x10 vs 10x11"));
}

TEST_CASE("CompareImages of images with nothing covered reports no colour differences") {
    const ImageRGBA a(4, 4);
    const ImageRGBA b(4, 4);
    const ImageComparison r = CompareImages(a, b);
    CHECK(r.coveredBoth == 0);
    CHECK(r.Identical());
    CHECK(std::isinf(r.psnrDb));
    CHECK(r.meanAbsDelta == 0.0);
}

TEST_CASE("CompareImages gives the same result as a tall image is split into blocks") {
    // More rows than one block so that the block merge (ties, sums) is exercised.
    ImageRGBA a = Opaque(7, 100);
    ImageRGBA b = a.Clone();
    b.Pixel(3, 20)[0] += 2.0f / 255.0f;
    b.Pixel(3, 90)[0] += 2.0f / 255.0f;  // same |d|: the first in scan order stays the worst
    const ImageComparison r = CompareImages(a, b);
    CHECK(r.colorLsbHistogram[2] == 2);
    CHECK(r.worst.x == 3);
    CHECK(r.worst.y == 20);
}

TEST_CASE("EncodeSrgbForCompare un-premultiplies, clamps and encodes for comparing to PNGs") {
    ImageRGBA linear(3, 1);
    float* p = linear.Pixel(0, 0);
    p[0] = 0.25f;  // premultiplied by alpha 0.5: straight 0.5
    p[1] = 0.0f;
    p[2] = 3.0f;   // straight 6, clamped to 1
    p[3] = 0.5f;
    float* q = linear.Pixel(1, 0);
    q[0] = 0.7f;  // alpha 0: colour becomes 0
    q[3] = 0.0f;
    float* s = linear.Pixel(2, 0);
    s[0] = s[1] = s[2] = 0.18f;
    s[3] = 1.0f;
    const ImageRGBA e = EncodeSrgbForCompare(linear);
    CHECK(e.Pixel(0, 0)[0] == static_cast<float>(color::SrgbEncode(0.5)));
    CHECK(e.Pixel(0, 0)[1] == 0.0f);
    CHECK(e.Pixel(0, 0)[2] == 1.0f);
    CHECK(e.Pixel(0, 0)[3] == 0.5f);
    CHECK(e.Pixel(1, 0)[0] == 0.0f);
    CHECK(e.Pixel(1, 0)[3] == 0.0f);
    CHECK(e.Pixel(2, 0)[1] == static_cast<float>(color::SrgbEncode(static_cast<double>(0.18f))));
}

TEST_CASE("CheckTolerance: R26 counts over channels, the 99.5% clause and the 3-LSB clause break separately") {
    const ImageRGBA a = Opaque(20, 10);  // 600 channels
    ImageRGBA b = a.Clone();
    Tolerance r26;
    CHECK(CheckTolerance(a, b, CompareImages(a, b), r26).pass);
    // Three channels at 2 LSB: 597 of 600 within 1 LSB = 99.5%, still enough.
    for (int x = 0; x < 3; ++x) b.Pixel(x, 0)[0] += 2.0f / 255.0f;
    ToleranceVerdict v = CheckTolerance(a, b, CompareImages(a, b), r26);
    CHECK(v.pass);
    CHECK(v.withinMost == 597);
    // A fourth: 99.33% < 99.5%.
    b.Pixel(3, 0)[0] += 2.0f / 255.0f;
    v = CheckTolerance(a, b, CompareImages(a, b), r26);
    CHECK_FALSE(v.pass);
    REQUIRE(v.broken.size() == 1);
    CHECK(v.broken[0].find("within 1 LSB") != std::string::npos);
    // One channel at 4 LSB breaks the every-channel clause, unless the caller excuses it.
    ImageRGBA c = a.Clone();
    c.Pixel(5, 5)[2] += 4.0f / 255.0f;
    v = CheckTolerance(a, c, CompareImages(a, c), r26);
    CHECK_FALSE(v.pass);
    CHECK(v.beyondAll == 1);
    CHECK(v.firstBeyond.x == 5);
    CHECK(v.firstBeyond.channel == 2);
    v = CheckTolerance(a, c, CompareImages(a, c), r26, [](int x, int y, int ch) { return x == 5 && y == 5 && ch == 2; });
    CHECK(v.pass);
    CHECK(v.excused == 1);
}

TEST_CASE("CheckTolerance: the relative rule, its floor, and NaN") {
    ImageRGBA a(4, 1), b(4, 1);
    const float va[4] = {1000.0f, 1.0f, 1e-6f, 0.5f};
    const float vb[4] = {1010.0f, 1.02f, 5e-4f, 0.5f};  // e = 0.0099, 0.0196, ~0.49 (floor 2^-10), 0
    for (int x = 0; x < 4; ++x) {
        for (int c = 0; c < 3; ++c) a.Pixel(x, 0)[c] = va[x], b.Pixel(x, 0)[c] = vb[x];
        a.Pixel(x, 0)[3] = b.Pixel(x, 0)[3] = 1.0f;
    }
    Tolerance t;
    t.rule = ToleranceRule::kRelative;
    t.fraction = 0.5;
    ToleranceVerdict v = CheckTolerance(a, b, CompareImages(a, b), t);
    CHECK(v.withinMost == 9);  // the first, second and fourth pixels' channels
    CHECK(v.beyondAll == 3);   // the third: absolute 5e-4 against a floor of 2^-10
    CHECK(v.worstRelative == doctest::Approx(4.99e-4 / (1.0 / 1024)).epsilon(1e-3));
    t.relativeFloor = 1.0 / 64;  // now 5e-4 is small against the floor
    v = CheckTolerance(a, b, CompareImages(a, b), t);
    CHECK(v.pass);
    b.Pixel(3, 0)[1] = std::nanf("");
    v = CheckTolerance(a, b, CompareImages(a, b), t);
    CHECK_FALSE(v.pass);
    CHECK(v.beyondAll == 1);
    CHECK(v.relativeHistogram[kRelativeBuckets - 1] == 1);
}

TEST_CASE("ParseToleranceRule knows r26, exact and relative and refuses the rest") {
    CHECK(ParseToleranceRule("r26") == ToleranceRule::kR26);
    CHECK(ParseToleranceRule("exact") == ToleranceRule::kExact);
    CHECK(ParseToleranceRule("relative") == ToleranceRule::kRelative);
    CHECK_THROWS_AS(ParseToleranceRule("loose"), UsageError);
    for (ToleranceRule r : {ToleranceRule::kR26, ToleranceRule::kExact, ToleranceRule::kRelative}) {
        CHECK(ParseToleranceRule(ToleranceRuleName(r)) == r);
    }
}

}  // namespace softcam
