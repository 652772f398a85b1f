// Embedded ICC profiles (D21): softcam's own PNG outputs carry lcms2-made profiles, so writing
// a PNG tagged with a colour space and reading its profile back is a full round trip.
#include <doctest/doctest.h>

#include <vector>

#include "core/color.h"
#include "core/icc_profile.h"
#include "core/image_io.h"
#include "tests/test_util.h"

using namespace softcam;

namespace {

/// The ICC profile softcam embeds in a PNG tagged with `colorSpace`.
std::vector<uint8_t> ProfileOfPng(const std::string& colorSpace) {
    PngImage png;
    png.width = 4;
    png.height = 2;
    png.channels = 3;
    png.pixels.assign(4 * 2 * 3, 128);
    png.colorSpace = colorSpace;
    const std::string path = test::FreshDir("icc_" + colorSpace) + "/tagged.png";
    WritePng(path, png);
    return ProbeImage(path).iccProfile;
}

}  // namespace

TEST_CASE("The primaries and curve of an embedded ICC profile are read back (D21)") {
    const std::vector<uint8_t> p3 = ProfileOfPng("p3");
    REQUIRE_FALSE(p3.empty());
    const std::optional<IccColorSpace> a = ParseIccProfile(p3);
    REQUIRE(a.has_value());
    // s15Fixed16 tags hold about 1.5e-5; the chad round trip keeps that.
    CHECK(a->primaries.Near(color::DisplayP3(), 1e-4));
    CHECK(color::NameOf(a->primaries) == color::NameOf(color::DisplayP3()));
    CHECK(a->srgbCurve);
    CHECK(a->description.find("Display P3") != std::string::npos);

    const std::optional<IccColorSpace> b = ParseIccProfile(ProfileOfPng("rec2020"));
    REQUIRE(b.has_value());
    CHECK(b->primaries.Near(color::Rec2020(), 1e-4));
    CHECK_FALSE(b->srgbCurve);  // gamma 2.4
    CHECK_FALSE(b->primaries.Near(color::DisplayP3(), 1e-3));
}

TEST_CASE("Bad ICC bytes are not a colour space, and never crash") {
    CHECK_FALSE(ParseIccProfile({}).has_value());
    CHECK_FALSE(ParseIccProfile(std::vector<uint8_t>(500, 0xAB)).has_value());
    std::vector<uint8_t> p3 = ProfileOfPng("p3");
    REQUIRE(p3.size() > 200);
    std::vector<uint8_t> truncated(p3.begin(), p3.begin() + 200);
    CHECK_FALSE(ParseIccProfile(truncated).has_value());
    // Every single-byte corruption of the header and tag table parses or is refused, cleanly.
    for (size_t i = 0; i < std::min<size_t>(p3.size(), 256); ++i) {
        std::vector<uint8_t> bad = p3;
        bad[i] ^= 0xFF;
        (void)ParseIccProfile(bad);
    }
}
