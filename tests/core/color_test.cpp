#include <doctest/doctest.h>

#include <cmath>

#include "core/color.h"

using namespace softcam::color;

namespace {
void CheckMatrix(const Mat3& m, const Mat3& expected, double tol) {
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) {
            CAPTURE(i);
            CAPTURE(j);
            CHECK(std::fabs(m[i][j] - expected[i][j]) < tol);
        }
}
}  // namespace

TEST_CASE("Colour matrices match ALGORITHMS 7.3") {
    CheckMatrix(RgbToXyz(ProPhoto()),
                {{{0.7976749, 0.1351917, 0.0313534}, {0.2880402, 0.7118741, 0.0000857}, {0, 0, 0.8252100}}}, 2e-5);
    CheckMatrix(Bradford(kWhiteD50Xyz, kWhiteD65Xyz),
                {{{0.9555766, -0.0230393, 0.0631636}, {-0.0282895, 1.0099416, 0.0210077}, {0.0122982, -0.0204830, 1.3299098}}}, 1e-6);
    CheckMatrix(Inverse(RgbToXyz(Rec709())),
                {{{3.2404542, -1.5371385, -0.4985314}, {-0.9692660, 1.8760108, 0.0415560}, {0.0556434, -0.2040259, 1.0572252}}}, 2e-4);
    CheckMatrix(ConversionMatrix(ProPhoto(), Rec709()),
                {{{2.0340759, -0.7273342, -0.3067417}, {-0.2288132, 1.2317301, -0.0029170}, {-0.0085698, -0.1532867, 1.1618564}}}, 2e-4);
    CheckMatrix(ConversionMatrix(ProPhoto(), DisplayP3()),
                {{{1.6323872, -0.3795779, -0.2528094}, {-0.1536851, 1.1666891, -0.0130040}, {0.0103890, -0.0628054, 1.0524165}}}, 2e-4);
    CheckMatrix(ConversionMatrix(Rec709(), ProPhoto()),
                {{{0.5293459, 0.3300728, 0.1405813}, {0.0983743, 0.8734610, 0.0281647}, {0.0168832, 0.1176725, 0.8654443}}}, 1e-4);
}

TEST_CASE("Colour conversions map white to white and the identity to itself") {
    for (const auto& from : {Rec709(), ProPhoto(), DisplayP3(), Rec2020(), AcesAP1()}) {
        for (const auto& to : {Rec709(), ProPhoto(), DisplayP3(), Rec2020()}) {
            const Vec3 white = Apply(ConversionMatrix(from, to), {1, 1, 1});
            for (double c : white) CHECK(c == doctest::Approx(1.0).epsilon(1e-9));
        }
    }
    CHECK(IsIdentity(ConversionMatrix(Rec709(), Rec709())));
}

TEST_CASE("Luminance weights are the Y row of the working space and sum to 1") {
    const Vec3 pp = LuminanceWeights(ProPhoto());
    CHECK(std::fabs(pp[0] - 0.2880402) < 2e-5);
    CHECK(std::fabs(pp[1] - 0.7118741) < 2e-5);
    CHECK(pp[0] + pp[1] + pp[2] == doctest::Approx(1.0).epsilon(1e-12));
    const Vec3 srgb = LuminanceWeights(Rec709());
    CHECK(std::fabs(srgb[0] - 0.2126729) < 1e-4);
    CHECK(std::fabs(srgb[1] - 0.7151522) < 1e-4);
    CHECK(srgb[0] + srgb[1] + srgb[2] == doctest::Approx(1.0).epsilon(1e-12));
}

TEST_CASE("The sRGB curve encodes 0.18 as 0.46136, 8-bit 118, and inverts") {
    CHECK(SrgbEncode(0.18) == doctest::Approx(0.46136).epsilon(1e-5));
    CHECK(std::floor(255 * SrgbEncode(0.18) + 0.5) == 118);
    CHECK(SrgbEncode(0.0) == 0.0);
    CHECK(SrgbEncode(1.0) == doctest::Approx(1.0).epsilon(1e-15));
    for (int i = 0; i <= 1000; ++i) {
        const double v = i / 1000.0;
        CHECK(SrgbEncode(SrgbDecode(v)) == doctest::Approx(v).epsilon(1e-12));
    }
    // ProPhoto 0.18 grey is sRGB 0.18 grey: 118.
    const Vec3 grey = Apply(ConversionMatrix(ProPhoto(), Rec709()), {0.18, 0.18, 0.18});
    for (double c : grey) CHECK(std::floor(255 * SrgbEncode(c) + 0.5) == 118);
}

TEST_CASE("Colour spaces are found by name and named by their primaries") {
    CHECK(NameOf(*ChromaticitiesByName("srgb")) == "srgb");
    CHECK(NameOf(ProPhoto()) == "prophoto");
    CHECK(NameOf(Rec2020()) == "rec2020");
    CHECK(NameOf({0.7347, 0.2653, 0.1596, 0.8404, 0.0366, 0.0001, 0.3457, 0.3585}) == "prophoto");
    CHECK(NameOf({0.6, 0.3, 0.3, 0.6, 0.15, 0.06, 0.3127, 0.329}) == "custom");
    CHECK_FALSE(ChromaticitiesByName("bogus").has_value());
}
