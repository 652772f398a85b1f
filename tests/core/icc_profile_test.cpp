// Embedded ICC profiles (D21): softcam's own PNG outputs carry lcms2-made profiles, so writing
// a PNG tagged with a colour space and reading its profile back is a full round trip.
#include <doctest/doctest.h>

#include <array>
#include <cmath>
#include <cstring>
#include <optional>
#include <utility>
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
    // Every single-byte corruption (header, tag table and the curve tags' data) parses or is
    // refused, cleanly; what parses has curves that evaluate to numbers or infinities, not NaN.
    const std::vector<uint8_t> mixed = MakeIccProfile(
        color::ProPhoto(), {IccToneCurve::Gamma(1.8), IccToneCurve::Sampled({0, 1000, 30000, 65535}), IccToneCurve::Srgb()},
        "mixed");
    for (const std::vector<uint8_t>* profile : {&std::as_const(p3), &mixed}) {
        for (size_t i = 0; i < profile->size(); ++i) {
            for (const uint8_t flip : {uint8_t{0xFF}, uint8_t{0x80}}) {
                std::vector<uint8_t> bad = *profile;
                bad[i] ^= flip;
                const std::optional<IccColorSpace> parsed = ParseIccProfile(bad);
                if (parsed && parsed->curves) {
                    for (const IccToneCurve& c : *parsed->curves) {
                        for (const double x : {0.0, 0.25, 0.5, 1.0}) CHECK_FALSE(std::isnan(c.Eval(x)));
                    }
                }
            }
        }
    }
    // A `curv` tag that claims 2^32 - 1 entries is refused (lcms2 checks the count against the
    // tag's size), not allocated.
    std::vector<uint8_t> huge = mixed;
    bool patched = false;
    for (size_t i = 128 + 4; i + 12 <= huge.size(); ++i) {
        if (std::memcmp(huge.data() + i, "curv", 4) == 0) {
            std::memset(huge.data() + i + 8, 0xFF, 4);
            patched = true;
        }
    }
    CHECK(patched);
    const std::optional<IccColorSpace> h = ParseIccProfile(huge);
    CHECK_FALSE((h.has_value() && h->curves.has_value()));
}

TEST_CASE("IccToneCurve evaluates parametric and sampled ICC curves in double") {
    const double v = 128.0 / 255.0;
    CHECK(IccToneCurve::Gamma(1.8).Eval(v) == doctest::Approx(std::pow(v, 1.8)).epsilon(1e-14));
    CHECK(IccToneCurve::Gamma(1.0).Eval(v) == v);  // exactly
    CHECK(IccToneCurve::Gamma(2.2).Eval(0.0) == 0.0);
    CHECK(IccToneCurve::Gamma(2.2).Eval(1.0) == 1.0);
    CHECK(IccToneCurve::Gamma(2.2).Eval(-1.0) == 0.0);  // clamped to [0, 1]
    CHECK(IccToneCurve::Gamma(2.2).Eval(std::nan("")) == 0.0);
    // The sRGB curve as ICC type 4 is softcam's own sRGB decode, to the last few bits.
    for (int i = 0; i <= 255; ++i) {
        const double x = i / 255.0;
        CHECK(IccToneCurve::Srgb().Eval(x) == doctest::Approx(color::SrgbDecode(x)).epsilon(1e-13));
    }
    // Types 2, 3 and 5: Y = (aX + b)^g [+ c] above -b/a; type 5's linear segment.
    IccToneCurve t3;
    t3.type = 3;
    t3.params = {2.0, 0.5, -0.1, 0.05, 0, 0, 0};
    CHECK(t3.Eval(0.1) == 0.05);  // below -b/a = 0.2
    CHECK(t3.Eval(0.6) == doctest::Approx(0.2 * 0.2 + 0.05).epsilon(1e-14));
    t3.type = 2;
    CHECK(t3.Eval(0.1) == 0.0);
    CHECK(t3.Eval(0.6) == doctest::Approx(0.2 * 0.2).epsilon(1e-14));
    IccToneCurve t5;
    t5.type = 5;
    t5.params = {3.0, 1.0, 0.0, 2.0, 0.1, 0.01, 0.02};
    CHECK(t5.Eval(0.05) == doctest::Approx(2.0 * 0.05 + 0.02).epsilon(1e-14));
    CHECK(t5.Eval(0.5) == doctest::Approx(0.125 + 0.01).epsilon(1e-14));
    // Sampled: linear interpolation between evenly spaced 16-bit samples.
    const IccToneCurve s = IccToneCurve::Sampled({0, 6553, 65535});
    CHECK(s.Eval(0.0) == 0.0);
    CHECK(s.Eval(0.25) == doctest::Approx(6553.0 / 2 / 65535).epsilon(1e-14));
    CHECK(s.Eval(0.5) == doctest::Approx(6553.0 / 65535).epsilon(1e-14));
    CHECK(s.Eval(0.75) == doctest::Approx((6553.0 + 65535.0) / 2 / 65535).epsilon(1e-14));
    CHECK(s.Eval(1.0) == 1.0);
}

TEST_CASE("ParseIccProfile reads each channel's tone curve of an ICC profile, as stored") {
    // s15Fixed16 holds the parametric gamma of a v4 `para` tag, u8Fixed8 the gamma of a v2 `curv`
    // (lcms2 writes the s15Fixed16 value's top bits: 1.8 -> 460/256 = 1.796875).
    const double para18 = std::round(1.8 * 65536) / 65536;
    const double curv18 = std::floor(std::round(1.8 * 65536) / 256) / 256;
    std::vector<uint16_t> ramp(1024);
    for (size_t i = 0; i < ramp.size(); ++i) ramp[i] = static_cast<uint16_t>(std::lround(65535 * std::pow(i / 1023.0, 2.6)));
    const std::vector<uint8_t> bytes = MakeIccProfile(
        color::ProPhoto(), {IccToneCurve::Gamma(1.8), IccToneCurve::Sampled(ramp), IccToneCurve::Srgb()}, "per channel");
    const std::optional<IccColorSpace> a = ParseIccProfile(bytes);
    REQUIRE(a.has_value());
    REQUIRE(a->curves.has_value());
    CHECK(a->primaries.Near(color::ProPhoto(), 1e-4));
    CHECK_FALSE(a->srgbCurve);
    const std::array<IccToneCurve, 3>& c = *a->curves;
    CHECK(c[0].type == 1);
    CHECK(c[0].params[0] == para18);
    CHECK(c[1].type == 0);
    CHECK(c[1].samples == ramp);
    CHECK(c[2].type == 4);
    for (size_t i = 0; i < 5; ++i) CHECK(c[2].params[i] == doctest::Approx(IccToneCurve::Srgb().params[i]).epsilon(2e-5));
    CHECK(a->description == "per channel");

    const std::optional<IccColorSpace> v2 =
        ParseIccProfile(MakeIccProfile(color::ProPhoto(), {IccToneCurve::Gamma(1.8), IccToneCurve::Gamma(1.8),
                                                            IccToneCurve::Gamma(1.8)}, "ROMM v2", 2.1));
    REQUIRE(v2.has_value());
    REQUIRE(v2->curves.has_value());
    for (const IccToneCurve& k : *v2->curves) {
        CHECK(k.type == 1);
        CHECK(k.params[0] == curv18);
    }
    CHECK(v2->primaries.Near(color::ProPhoto(), 1e-4));

    // All three sRGB: srgbCurve. Gamma 2.2 is not.
    const auto srgb = ParseIccProfile(MakeIccProfile(color::Rec709(), {IccToneCurve::Srgb(), IccToneCurve::Srgb(),
                                                                       IccToneCurve::Srgb()}, "sRGB"));
    REQUIRE(srgb.has_value());
    CHECK(srgb->srgbCurve);
    const auto g22 = ParseIccProfile(MakeIccProfile(color::Rec709(), {IccToneCurve::Gamma(2.2), IccToneCurve::Gamma(2.2),
                                                                      IccToneCurve::Gamma(2.2)}, "2.2"));
    REQUIRE(g22.has_value());
    CHECK_FALSE(g22->srgbCurve);
    // One curve off is enough.
    const auto oneOff = ParseIccProfile(MakeIccProfile(color::Rec709(), {IccToneCurve::Srgb(), IccToneCurve::Gamma(2.2),
                                                                         IccToneCurve::Srgb()}, "mixed"));
    REQUIRE(oneOff.has_value());
    CHECK_FALSE(oneOff->srgbCurve);
}
