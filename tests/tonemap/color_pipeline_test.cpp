#include <OpenColorIO/OpenColorIO.h>
#include <OpenImageIO/imageio.h>
#include <doctest/doctest.h>
#include <lcms2.h>
#include <tbb/global_control.h>

#include <bit>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <limits>
#include <random>
#include <sstream>

#include "core/color.h"
#include "core/error.h"
#include "core/icc_profile.h"
#include "core/image_io.h"
#include "tests/test_util.h"
#include "tonemap/color_pipeline.h"
#include "tonemap/display_kernel.h"

namespace OCIO = OCIO_NAMESPACE;
using namespace softcam;
using namespace softcam::tonemap;

namespace {

constexpr double kOcioTolerance = 0.5 / 65535;  // D16

// Tests run with the built-in config (D16): $OCIO unset for the scope, restored after.
class ScopedOcio {
public:
    explicit ScopedOcio(const char* value) {
        if (const char* old = std::getenv("OCIO")) saved_ = old, had_ = true;
        if (value) {
            setenv("OCIO", value, 1);
        } else {
            unsetenv("OCIO");
        }
    }
    ~ScopedOcio() {
        if (had_) {
            setenv("OCIO", saved_.c_str(), 1);
        } else {
            unsetenv("OCIO");
        }
    }

private:
    std::string saved_;
    bool had_ = false;
};

OCIO::ConstConfigRcPtr ParseBuiltin() {
    std::istringstream text(BuiltinOcioConfig());
    return OCIO::Config::CreateFromStream(text);
}

// The 3x3 part of a MatrixTransform, checked to have no offset and an identity alpha row.
color::Mat3 MatrixOf(const OCIO::ConstTransformRcPtr& t) {
    auto m = OCIO::DynamicPtrCast<const OCIO::MatrixTransform>(t);
    REQUIRE(m);
    double m44[16], offset[4];
    m->getMatrix(m44);
    m->getOffset(offset);
    for (double o : offset) CHECK(o == 0.0);
    CHECK(m44[15] == 1.0);
    color::Mat3 r{};
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) r[size_t(i)][size_t(j)] = m44[4 * i + j];
    return r;
}

void CheckFloatEqual(const color::Mat3& a, const color::Mat3& b) {
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) {
            const double x = a[size_t(i)][size_t(j)], y = b[size_t(i)][size_t(j)];
            CHECK(std::fabs(x - y) <= 0x1p-24 * std::max(1.0, std::fabs(y)));
        }
}

ImageRGBA FromPixels(const std::vector<std::array<float, 4>>& pixels, int width) {
    const int height = int((pixels.size() + size_t(width) - 1) / size_t(width));
    ImageRGBA image(width, height);
    for (size_t i = 0; i < size_t(width) * size_t(height); ++i) {
        const std::array<float, 4> p = i < pixels.size() ? pixels[i] : std::array<float, 4>{0, 0, 0, 1};
        std::memcpy(image.Pixel(int(i % size_t(width)), int(i / size_t(width))), p.data(), sizeof p);
    }
    return image;
}

// The D16 sweep: dense greys, a grid with negative, tiny, > 1 and out-of-gamut values, random
// colours in [-0.5, 4].
std::vector<std::array<float, 4>> Sweep() {
    std::vector<std::array<float, 4>> s;
    for (int i = 0; i <= 65536 * 4; ++i) {
        const float v = float(i) / (65536.0f * 4);
        s.push_back({v, v, v, 1});
    }
    for (int i = 0; i <= 4000; ++i) {
        const float v = float(std::ldexp(1.0, -40 + i / 100)) * (1.0f + float(i % 100) / 100.0f);
        s.push_back({v, v * 0.5f, v * 0.25f, 1});
    }
    const float grid[] = {-1e6f, -3, -1, -0.1f, -1e-4f, 0, 1e-7f, 1e-4f, 0.001f, 0.003f, 0.01f, 0.05f,
                          0.18f, 0.5f, 0.9f, 0.999f, 1, 1.001f, 1.5f, 4, 100, 1e6f};
    for (float r : grid)
        for (float g : grid)
            for (float b : grid) s.push_back({r, g, b, 1});
    std::mt19937 rng(5);
    std::uniform_real_distribution<float> u(-0.5f, 4.0f);
    for (int i = 0; i < 300000; ++i) s.push_back({u(rng), u(rng), u(rng), 1});
    return s;
}

// Random pixels with every hazard: NaN, +-Inf, huge, negative, alpha 0, NaN and > 1 alpha.
std::vector<float> HostilePixels(size_t n, uint32_t seed) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<float> u(-0.5f, 2.5f);
    std::vector<float> p(4 * n);
    const float special[] = {std::numeric_limits<float>::quiet_NaN(), std::numeric_limits<float>::infinity(),
                             -std::numeric_limits<float>::infinity(), 65504.0f, -0.0f, 0.0f, 1.0f, 1e-30f};
    for (size_t i = 0; i < 4 * n; ++i) {
        p[i] = (rng() % 16 == 0) ? special[rng() % 8] : u(rng);
        if (i % 4 == 3 && rng() % 3 != 0) p[i] = rng() % 5 == 0 ? 0.0f : std::min(1.0f, std::fabs(p[i]));
    }
    return p;
}

uint64_t Fnv1a(const void* data, size_t bytes) {
    uint64_t h = 1469598103934665603ull;
    for (size_t i = 0; i < bytes; ++i) h = (h ^ static_cast<const uint8_t*>(data)[i]) * 1099511628211ull;
    return h;
}

std::string WriteProfile(cmsHPROFILE profile, const std::string& name) {
    const std::string path = test::TempDir() + "/" + name;
    REQUIRE(cmsSaveProfileToFile(profile, path.c_str()));
    cmsCloseProfile(profile);
    return path;
}

}  // namespace

TEST_CASE("The built-in OCIO config validates, is the embedded data/ocio/config.ocio, and its matrices are core/color.h's") {
    CHECK(BuiltinOcioConfig() == test::FileBytes(std::string(SOFTCAM_SOURCE_DIR) + "/data/ocio/config.ocio"));
    const OCIO::ConstConfigRcPtr config = ParseBuiltin();
    CHECK_NOTHROW(config->validate());
    CHECK(std::string(config->getColorSpace(OCIO::ROLE_SCENE_LINEAR)->getName()) == "lin_prophoto");
    CHECK(std::string(config->getColorSpace(OCIO::ROLE_REFERENCE)->getName()) == "lin_prophoto");
    double luma[3];
    config->getDefaultLumaCoefs(luma);
    const color::Vec3 y = color::LuminanceWeights(color::ProPhoto());
    for (int i = 0; i < 3; ++i) CHECK(std::fabs(luma[i] - y[size_t(i)]) <= 1e-16);

    struct Linear {
        const char* name;
        color::Chromaticities primaries;
    };
    for (const Linear& l : {Linear{"lin_srgb", color::Rec709()}, Linear{"acescg", color::AcesAP1()},
                            Linear{"lin_p3", color::DisplayP3()}, Linear{"lin_rec2020", color::Rec2020()}}) {
        CAPTURE(std::string(l.name));
        OCIO::ConstColorSpaceRcPtr cs = config->getColorSpace(l.name);
        REQUIRE(cs);
        CheckFloatEqual(MatrixOf(cs->getTransform(OCIO::COLORSPACE_DIR_TO_REFERENCE)),
                        color::ConversionMatrix(l.primaries, color::ProPhoto()));
        CheckFloatEqual(MatrixOf(cs->getTransform(OCIO::COLORSPACE_DIR_FROM_REFERENCE)),
                        color::ConversionMatrix(color::ProPhoto(), l.primaries));
        REQUIRE(PrimariesForColorSpaceName(l.name).has_value());
        CHECK(*PrimariesForColorSpaceName(l.name) == l.primaries);
    }
    struct Display {
        const char* display;
        const char* colorSpace;
        color::Chromaticities primaries;
        bool srgbCurve;
    };
    for (const Display& d : {Display{"sRGB", "srgb_display", color::Rec709(), true},
                             Display{"Display P3", "p3_display", color::DisplayP3(), true},
                             Display{"Rec.2020", "rec2020_display", color::Rec2020(), false}}) {
        CAPTURE(std::string(d.display));
        CHECK(std::string(config->getDisplayViewColorSpaceName(d.display, "Standard")) == d.colorSpace);
        OCIO::ConstColorSpaceRcPtr cs = config->getColorSpace(d.colorSpace);
        REQUIRE(cs);
        auto group = OCIO::DynamicPtrCast<const OCIO::GroupTransform>(cs->getTransform(OCIO::COLORSPACE_DIR_FROM_REFERENCE));
        REQUIRE(group);
        REQUIRE(group->getNumTransforms() == 3);
        CheckFloatEqual(MatrixOf(group->getTransform(0)), color::ConversionMatrix(color::ProPhoto(), d.primaries));
        auto range = OCIO::DynamicPtrCast<const OCIO::RangeTransform>(group->getTransform(1));
        REQUIRE(range);
        CHECK(range->getMinInValue() == 0.0);
        CHECK(range->getMaxInValue() == 1.0);
        CHECK(range->getMinOutValue() == 0.0);
        CHECK(range->getMaxOutValue() == 1.0);
        if (d.srgbCurve) {
            auto curve = OCIO::DynamicPtrCast<const OCIO::ExponentWithLinearTransform>(group->getTransform(2));
            REQUIRE(curve);
            double gamma[4], offset[4];
            curve->getGamma(gamma);
            curve->getOffset(offset);
            CHECK(gamma[0] == 2.4);
            CHECK(offset[0] == 0.055);
            CHECK(curve->getDirection() == OCIO::TRANSFORM_DIR_INVERSE);
        } else {
            auto curve = OCIO::DynamicPtrCast<const OCIO::ExponentTransform>(group->getTransform(2));
            REQUIRE(curve);
            double value[4];
            curve->getValue(value);
            CHECK(value[0] == 2.4);
            CHECK(curve->getDirection() == OCIO::TRANSFORM_DIR_INVERSE);
        }
    }
}

TEST_CASE("The kernel's curve is within 2.5e-7 of the exact curve over every 257th float in [0, 1]") {
    for (EncodingCurve curve : {EncodingCurve::Srgb, EncodingCurve::Gamma24}) {
        DisplayKernel k;
        k.matrix = {1, 0, 0, 0, 1, 0, 0, 0, 1};
        k.tables = &TablesFor(curve);
        const uint64_t one = 0x3F800000u;
        double worst = 0;
        std::vector<float> in, out;
        for (uint64_t bits = 0; bits <= one + 257;) {
            in.clear();
            for (; in.size() < 4 * 65536 && bits <= one + 257; bits += 257) {
                const uint32_t b = uint32_t(std::min(bits, one));  // the last one is 1.0 exactly
                float v;
                std::memcpy(&v, &b, sizeof v);
                in.insert(in.end(), {v, v, v, 1.0f});
            }
            out.resize(in.size());
            EncodeRowFloat(k, in.data(), in.size() / 4, out.data());
            for (size_t i = 0; i < in.size(); i += 4) worst = std::max(worst, std::fabs(out[i] - ExactCurve(curve, in[i])));
        }
        CHECK(out[out.size() - 4] == 1.0f);
        MESSAGE("curve " << int(curve) << ": max |kernel - exact| = " << worst);
        CHECK(worst <= 2.5e-7);
    }
}

TEST_CASE("8-bit codes: the curve of degree kPowerDegree8 moves a code only where the exact value is within 0.004 of a step") {
    // Without dither, code = floor(255 V + 1/2): a code differs from the exact curve's only
    // where 255 V_exact + 1/2 lies within 255 |V - V_exact| of an integer (kPowerDegree8's bound:
    // 1.4e-5, 0.0036 of a code).
    for (EncodingCurve curve : {EncodingCurve::Srgb, EncodingCurve::Gamma24}) {
        DisplayKernel k;
        k.matrix = {1, 0, 0, 0, 1, 0, 0, 0, 1};
        k.tables = &TablesFor(curve);
        k.maxCode = 255;
        k.dither = false;
        const uint32_t one = 0x3F800000u;
        std::vector<float> in;
        for (uint32_t bits = 0; bits <= one; bits += 257) {
            float v;
            std::memcpy(&v, &bits, sizeof v);
            in.insert(in.end(), {v, v, v, 1.0f});
        }
        std::vector<uint16_t> codes(in.size());
        EncodeRowCodes(k, in.data(), in.size() / 4, 0, 0, codes.data());
        // Every target and the scalar reference take the same polynomial: the same codes.
        std::vector<uint16_t> scalar(in.size());
        EncodeRowCodesScalar(k, in.data(), in.size() / 4, 0, 0, scalar.data());
        CHECK(codes == scalar);
        const std::vector<std::string> ran = test::ForEachSimdTarget([&](const std::string& target) {
            std::vector<uint16_t> simd(in.size());
            EncodeRowCodes(k, in.data(), in.size() / 4, 0, 0, simd.data());
            CAPTURE(target);
            CHECK(simd == scalar);
        });
        CHECK(!ran.empty());
        double worstDistance = 0;
        size_t moved = 0;
        for (size_t i = 0; i < in.size(); i += 4) {
            const double exact = 255.0 * ExactCurve(curve, in[i]) + 0.5;
            if (codes[i] == uint16_t(std::floor(exact))) continue;
            ++moved;
            worstDistance = std::max(worstDistance, std::fabs(exact - std::round(exact)));
        }
        MESSAGE("curve " << int(curve) << ": " << moved << " of " << in.size() / 4
                         << " codes moved, the farthest exact value " << worstDistance << " of a code from its step");
        CHECK(worstDistance <= 0.004);
        CHECK(moved * 10000 < in.size() / 4);  // under 0.01%
    }
}

TEST_CASE("ColorPipeline on the built-in config agrees with OCIO's CPU processor within 0.5/65535 (D16)") {
    ScopedOcio noOcio(nullptr);
    const std::vector<std::array<float, 4>> sweep = Sweep();
    for (const char* display : {"srgb", "p3", "rec2020"}) {
        CAPTURE(std::string(display));
        const ColorPipeline p = ColorPipeline::Create(color::ProPhoto(), {.display = display});
        CHECK(p.GetPath() == ColorPipeline::Path::Kernel);
        const ImageRGBA image = FromPixels(sweep, 1024);
        const ImageRGBA ours = p.EncodeFloat(image);
        std::vector<float> reference(image.Row(0), image.Row(0) + image.PixelCount() * 4);
        p.ApplyReferenceOcio(reference.data(), image.PixelCount());
        double worst = 0;
        size_t worstAt = 0;
        for (size_t i = 0; i < image.PixelCount(); ++i)
            for (size_t c = 0; c < 3; ++c) {
                const double d = std::fabs(double(ours.Row(0)[4 * i + c]) - reference[4 * i + c]);
                CHECK_FALSE(std::isnan(ours.Row(0)[4 * i + c]));
                if (d > worst) worst = d, worstAt = i;
            }
        MESSAGE(std::string(display) << ": max |kernel - OCIO| = " << worst << " (" << worst * 65535 << "/65535) at ("
                        << image.Row(0)[4 * worstAt] << ", " << image.Row(0)[4 * worstAt + 1] << ", "
                        << image.Row(0)[4 * worstAt + 2] << ")");
        CHECK(worst <= kOcioTolerance);
    }
    // Input in other primaries: the composite matrix M(input -> ProPhoto -> display) in float
    // against OCIO fed values converted to ProPhoto in double. Over |values| <= 4: the float
    // composite's rounding grows with the magnitude (1e6 - 1e6 cancels to float noise).
    const ColorPipeline p = ColorPipeline::Create(color::Rec709(), {.display = "p3"});
    const color::Mat3 m = color::ConversionMatrix(color::Rec709(), color::ProPhoto());
    std::vector<std::array<float, 4>> moderate, converted;
    for (const auto& s : sweep) {
        if (std::fabs(s[0]) > 4 || std::fabs(s[1]) > 4 || std::fabs(s[2]) > 4) continue;
        moderate.push_back(s);
        const color::Vec3 v = color::Apply(m, {s[0], s[1], s[2]});
        converted.push_back({float(v[0]), float(v[1]), float(v[2]), 1});
    }
    const ImageRGBA image = FromPixels(moderate, 1024);
    const ImageRGBA ours = p.EncodeFloat(image);
    const ImageRGBA convertedImage = FromPixels(converted, 1024);
    std::vector<float> reference(convertedImage.Row(0), convertedImage.Row(0) + convertedImage.PixelCount() * 4);
    p.ApplyReferenceOcio(reference.data(), convertedImage.PixelCount());
    double worst = 0;
    for (size_t i = 0; i < image.PixelCount() * 4; ++i)
        if (i % 4 != 3) worst = std::max(worst, std::fabs(double(ours.Row(0)[i]) - reference[i]));
    MESSAGE("Rec.709 input, P3 display: max |kernel - OCIO| = " << worst * 65535 << "/65535");
    CHECK(worst <= kOcioTolerance);
}

TEST_CASE("The display kernel equals its scalar reference on every target, for every length and hazard") {
    const std::vector<float> hostile = HostilePixels(1000, 17);
    // The same colours opaque: whole vectors of alpha 1 take the kernel's no-division path.
    const std::vector<float> opaque = [&] {
        std::vector<float> p = hostile;
        for (size_t i = 3; i < p.size(); i += 4) p[i] = 1.0f;
        return p;
    }();
    struct Variant {
        EncodingCurve curve;
        int maxCode;
        bool dither;
    };
    const color::Mat3 m = color::ConversionMatrix(color::ProPhoto(), color::Rec709());
    const std::vector<std::string> ran = test::ForEachSimdTarget([&](const std::string& target) {
        for (const Variant& v : {Variant{EncodingCurve::Srgb, 255, true}, Variant{EncodingCurve::Srgb, 1023, false},
                                 Variant{EncodingCurve::Gamma24, 65535, false}, Variant{EncodingCurve::Gamma24, 255, true}}) {
            DisplayKernel k;
            for (size_t i = 0; i < 9; ++i) k.matrix[i] = float(m[i / 3][i % 3]);
            k.tables = &TablesFor(v.curve);
            k.maxCode = v.maxCode;
            k.dither = v.dither;
            for (const std::vector<float>* input : {&hostile, &opaque}) {
                for (size_t n : {size_t{0}, size_t{1}, size_t{3}, size_t{4}, size_t{5}, size_t{7}, size_t{8}, size_t{9},
                                 size_t{15}, size_t{16}, size_t{17}, size_t{33}, size_t{1000}}) {
                    const std::vector<float>& pixels = *input;
                    CAPTURE(target);
                    CAPTURE(n);
                    CAPTURE(v.maxCode);
                    CAPTURE(input == &opaque);
                    // Rows 200 and 456 (= 200 + 256; bits 3, 6 and 7 set, so a shorter row mask
                    // shows) and the last row: the dither tile's rows wrap as its columns do.
                    for (const uint32_t y : {11u, 200u, 456u, 0xFFFFFFFFu}) {
                        CAPTURE(y);
                        std::vector<uint16_t> simd(4 * n + 4, 7), scalar(4 * n + 4, 7);
                        EncodeRowCodes(k, pixels.data(), n, 5, y, simd.data());
                        EncodeRowCodesScalar(k, pixels.data(), n, 5, y, scalar.data());
                        CHECK(simd == scalar);  // the sentinel after the row is untouched too
                        // The window's 8-bit pixels: the same codes' top 8 bits, alpha 255.
                        const int shift = std::bit_width(unsigned(v.maxCode)) - 8;
                        std::vector<uint8_t> window(4 * n + 4, 7);
                        EncodeRowRgba8(k, pixels.data(), n, 5, y, shift, window.data());
                        size_t differ = 0;
                        for (size_t i = 0; i < 4 * n; ++i)
                            differ += window[i] != (i % 4 == 3 ? 255 : uint8_t(scalar[i] >> shift));
                        for (size_t i = 4 * n; i < window.size(); ++i) differ += window[i] != 7;
                        CHECK(differ == 0);
                        // Blue first (an XRGB8888 framebuffer): the same bytes with red and blue swapped.
                        std::vector<uint8_t> bgra(4 * n + 4, 7);
                        EncodeRowRgba8(k, pixels.data(), n, 5, y, shift, bgra.data(), WindowByteOrder::Bgra);
                        size_t swapped = 0;
                        for (size_t i = 0; i < 4 * n; ++i)
                            swapped += bgra[i] != window[i % 4 == 3 || i % 4 == 1 ? i : i ^ 2];
                        for (size_t i = 4 * n; i < bgra.size(); ++i) swapped += bgra[i] != 7;
                        CHECK(swapped == 0);
                        for (size_t i = 0; i < 4 * n; ++i) CHECK(simd[i] <= v.maxCode);
                    }
                    std::vector<float> fs(4 * n + 4, 7), fr(4 * n + 4, 7);
                    EncodeRowFloat(k, pixels.data(), n, fs.data());
                    EncodeRowFloatScalar(k, pixels.data(), n, fr.data());
                    CHECK(std::memcmp(fs.data(), fr.data(), fs.size() * sizeof(float)) == 0);
                    for (size_t i = 0; i < 4 * n; ++i) {
                        CHECK_FALSE(std::isnan(fs[i]));
                        CHECK(fs[i] >= 0.0f);
                        CHECK(fs[i] <= 1.0f);
                    }
                }
            }
        }
    });
    MESSAGE("targets: " << test::Join(ran));
    CHECK(!ran.empty());
}

TEST_CASE("ColorPipeline::Encode gives the same bits for any thread count and every target") {
    ScopedOcio noOcio(nullptr);
    const std::vector<float> pixels = HostilePixels(333 * 77, 3);
    ImageRGBA image(333, 77);
    std::memcpy(image.Row(0), pixels.data(), pixels.size() * sizeof(float));
    for (int bits : {8, 10, 16}) {
        const ColorPipeline p = ColorPipeline::Create(color::Rec709(), {.display = "p3", .bits = bits});
        std::vector<uint64_t> hashes;
        const std::vector<std::string> ran = test::ForEachSimdTarget([&](const std::string&) {
            for (int threads : {1, 2, 5}) {
                tbb::global_control limit(tbb::global_control::max_allowed_parallelism, size_t(threads));
                const PngImage png = p.Encode(image);
                hashes.push_back(Fnv1a(png.pixels.data(), png.pixels.size() * 2));
                const ImageRGBA f = p.EncodeFloat(image);
                hashes.push_back(Fnv1a(f.Row(0), f.PixelCount() * 16) ^ 1);
            }
        });
        CAPTURE(bits);
        for (size_t i = 2; i < hashes.size(); ++i) CHECK(hashes[i] == hashes[i % 2]);
    }
}

TEST_CASE("ColorPipeline::EncodeRgba8 gives Encode's codes, narrowed to 8 bits, alpha 255, in either byte order, for every path") {
    ScopedOcio noOcio(nullptr);
    const std::vector<float> pixels = HostilePixels(211 * 37, 5);
    ImageRGBA image(211, 37);
    std::memcpy(image.Row(0), pixels.data(), pixels.size() * sizeof(float));
    const std::string iccPath = WriteProfile(cmsCreate_sRGBProfile(), "rgba8-monitor.icc");
    for (const DisplaySpec& spec : {DisplaySpec{}, DisplaySpec{.display = "p3", .bits = 10}, DisplaySpec{.bits = 16},
                                    DisplaySpec{.iccPath = iccPath}}) {
        const ColorPipeline p = ColorPipeline::Create(color::Rec709(), spec);
        CAPTURE(p.Describe());
        const PngImage png = p.Encode(image);
        std::vector<uint8_t> rgba(image.PixelCount() * 4, 7);
        p.EncodeRgba8(image, rgba.data());
        const int shift = png.bits - 8;
        std::vector<uint8_t> bgra(image.PixelCount() * 4, 7);
        p.EncodeRgba8(image, bgra.data(), WindowByteOrder::Bgra);
        size_t differ = 0, swapped = 0;
        for (size_t i = 0; i < rgba.size(); ++i) {
            const uint8_t want = i % 4 == 3 ? 255 : uint8_t(png.pixels[i] >> shift);
            differ += rgba[i] != want;
            swapped += bgra[i % 4 == 3 || i % 4 == 1 ? i : i ^ 2] != want;
        }
        CHECK(differ == 0);
        CHECK(swapped == 0);
    }
}

TEST_CASE("ColorPipeline: D15 dither, NaN and Inf, alpha, bit depths and the 0.18 grey check value") {
    ScopedOcio noOcio(nullptr);
    auto constant = [](float r, float g, float b, float a) {
        ImageRGBA image(16, 16);
        for (int y = 0; y < 16; ++y)
            for (int x = 0; x < 16; ++x) {
                float* p = image.Pixel(x, y);
                p[0] = r, p[1] = g, p[2] = b, p[3] = a;
            }
        return image;
    };
    const ColorPipeline srgb = ColorPipeline::Create(color::ProPhoto(), {});
    // ALGORITHMS §9: ProPhoto 0.18 grey -> sRGB 0.18 -> 0.4614 -> 118 (on average, dithered).
    const PngImage grey = srgb.Encode(constant(0.18f, 0.18f, 0.18f, 1));
    double sum = 0;
    for (size_t i = 0; i < grey.pixels.size(); i += 4) sum += grey.pixels[i];
    CHECK(sum / 256 == doctest::Approx(255 * 0.46136).epsilon(0.01));
    CHECK(grey.colorSpace == "srgb");
    // Constant 0 and 1 (and beyond, and NaN, Inf) stay constant: no noise where the clip is 0 or 1.
    const float nan = std::numeric_limits<float>::quiet_NaN(), inf = std::numeric_limits<float>::infinity();
    for (float v : {0.0f, 1.0f, 7.0f, -3.0f, nan, inf, -inf}) {
        CAPTURE(v);
        const PngImage flat = srgb.Encode(constant(v, v, v, 1));
        const uint16_t expected = v >= 1.0f ? 255 : 0;
        for (size_t i = 0; i < flat.pixels.size(); i += 4) {
            CHECK(flat.pixels[i] == expected);
            CHECK(flat.pixels[i + 3] == 255);
        }
    }
    // Alpha 0: the straight background colour, undithered; NaN alpha is 0.
    for (float a : {0.0f, nan, -1.0f}) {
        const PngImage transparent = srgb.Encode(constant(0.18f, 0.18f, 0.18f, a));
        for (size_t i = 0; i < transparent.pixels.size(); i += 4) {
            CHECK(transparent.pixels[i] == 118);
            CHECK(transparent.pixels[i + 3] == 0);
        }
    }
    // Premultiplied half grey at alpha 0.5 is 0.18 grey.
    const ColorPipeline plain = ColorPipeline::Create(color::ProPhoto(), {.dither = false});
    const PngImage half = plain.Encode(constant(0.09f, 0.09f, 0.09f, 0.5f));
    CHECK(half.pixels[0] == 118);
    CHECK(half.pixels[3] == 128);
    // 10 and 16 bits: floor(max V + 0.5), no dither.
    for (int bits : {10, 16}) {
        const ColorPipeline deep = ColorPipeline::Create(color::ProPhoto(), {.bits = bits});
        const PngImage png = deep.Encode(constant(0.18f, 0.18f, 0.18f, 1));
        const int maxCode = (1 << bits) - 1;
        const uint16_t expected = uint16_t(std::floor(maxCode * ExactCurve(EncodingCurve::Srgb, 0.18) + 0.5));
        for (size_t i = 0; i < png.pixels.size(); i += 4) {
            CHECK(png.pixels[i] == expected);
            CHECK(png.pixels[i + 3] == maxCode);
        }
    }
    // ProPhoto pure green is out of every display's gamut: it clips per channel.
    const PngImage green = plain.Encode(constant(0, 1, 0, 1));
    CHECK(green.pixels[0] == 0);
    CHECK(green.pixels[1] == 255);
    CHECK(green.pixels[2] == 0);
    const ImageRGBA f = plain.EncodeFloat(constant(0.5f, 0.25f, nan, 0.5f));
    CHECK(f.Row(0)[3] == 0.5f);
    CHECK(f.Row(0)[2] >= 0.0f);
}

TEST_CASE("ColorPipeline: luminance weights, display names, descriptions and errors") {
    ScopedOcio noOcio(nullptr);
    const ColorPipeline pro = ColorPipeline::Create(color::ProPhoto(), {});
    const color::Vec3 y = color::LuminanceWeights(color::ProPhoto());
    for (int i = 0; i < 3; ++i) CHECK(pro.LuminanceWeights()[size_t(i)] == float(y[size_t(i)]));
    // Rec.709 texels: ProPhoto's Y row composed with M(Rec.709 -> ProPhoto), i.e. the
    // D50-adapted (Bradford) luminance of the Rec.709 primaries, 0.2225 0.7169 0.0606 (ICC's
    // sRGB colorants), not Rec.709's own D65 weights 0.2127 0.7152 0.0722.
    const ColorPipeline rec709 = ColorPipeline::Create(color::Rec709(), {});
    const color::Mat3 m = color::ConversionMatrix(color::Rec709(), color::ProPhoto());
    const std::array<double, 3> adapted = {0.2225, 0.7169, 0.0606};
    float sum = 0;
    for (size_t j = 0; j < 3; ++j) {
        const double expected = y[0] * m[0][j] + y[1] * m[1][j] + y[2] * m[2][j];
        CHECK(rec709.LuminanceWeights()[j] == float(expected));
        CHECK(std::fabs(expected - adapted[j]) < 2e-4);
        sum += rec709.LuminanceWeights()[j];
    }
    CHECK(sum == doctest::Approx(1.0f).epsilon(1e-6));
    CHECK(pro.Describe() == "display sRGB (built-in OCIO config)");
    CHECK(ColorPipeline::Create(color::Rec709(), {.display = "display-p3"}).Describe() == "display Display P3 (built-in OCIO config)");
    CHECK(ColorPipeline::Create(color::Rec709(), {.display = "Rec.2020"}).ColorSpaceTag() == "rec2020");
    CHECK(ColorPipeline::Create(color::Rec709(), {.display = "P3"}).ColorSpaceTag() == "p3");
    CHECK_THROWS_WITH_AS(ColorPipeline::Create(color::Rec709(), {.display = "cmyk"}),
                         doctest::Contains("--display"), UsageError);
    CHECK_THROWS_WITH_AS(ColorPipeline::Create(color::Rec709(), {.bits = 12}), doctest::Contains("--bits"), UsageError);
    CHECK(PrimariesForColorSpaceName("ACEScg") == color::AcesAP1());
    CHECK_FALSE(PrimariesForColorSpaceName("cmyk").has_value());
}

TEST_CASE("ColorPipeline with --display-icc: lcms2 to the monitor profile, errors name the file") {
    ScopedOcio noOcio(nullptr);
    const std::string missing = test::TempDir() + "/no-such-profile.icc";
    CHECK_THROWS_WITH_AS(ColorPipeline::Create(color::Rec709(), {.iccPath = missing}), doctest::Contains(missing.c_str()), IoError);
    const std::string corrupt = test::TempDir() + "/corrupt.icc";
    std::ofstream(corrupt) << "not a profile at all, just some text that is long enough to look like a header....";
    CHECK_THROWS_WITH_AS(ColorPipeline::Create(color::Rec709(), {.iccPath = corrupt}), doctest::Contains(corrupt.c_str()), FormatError);
    cmsToneCurve* gamma = cmsBuildGamma(nullptr, 2.2);
    const std::string grey = WriteProfile(cmsCreateGrayProfile(cmsD50_xyY(), gamma), "grey.icc");
    cmsFreeToneCurve(gamma);
    CHECK_THROWS_WITH_AS(ColorPipeline::Create(color::Rec709(), {.iccPath = grey}), doctest::Contains("not an RGB profile"),
                         FormatError);

    // lcms2's own sRGB profile as the monitor: the built-in sRGB display within 160/65535 (0.6 of
    // an 8-bit step; 80/65535 in mid-tones). lcms2 derives D65 from xy (0.3127, 0.3290), softcam from XYZ (ALGORITHMS
    // §7.3): the matrices differ by ~1e-4, which the toe's slope of 12.92 turns into ~1.5e-3
    // where one channel is near 0 and the others large; elsewhere the two agree much closer.
    const std::string srgbPath = WriteProfile(cmsCreate_sRGBProfile(), "srgb-monitor.icc");
    const ColorPipeline icc = ColorPipeline::Create(color::Rec709(), {.iccPath = srgbPath, .bits = 16});
    CHECK(icc.GetPath() == ColorPipeline::Path::Icc);
    CHECK(icc.Describe().find(srgbPath) != std::string::npos);
    const std::string profileBytes = test::FileBytes(srgbPath);
    CHECK(icc.IccProfile() == std::vector<uint8_t>(profileBytes.begin(), profileBytes.end()));
    const ColorPipeline builtin = ColorPipeline::Create(color::Rec709(), {.bits = 16});
    std::vector<std::array<float, 4>> pixels;
    std::mt19937 rng(9);
    std::uniform_real_distribution<float> u(-0.2f, 1.3f);
    for (int i = 0; i < 4096; ++i) pixels.push_back({u(rng), u(rng), u(rng), 1});
    const ImageRGBA image = FromPixels(pixels, 64);
    const PngImage a = icc.Encode(image), b = builtin.Encode(image);
    CHECK(a.iccProfile == icc.IccProfile());
    int worst = 0, worstMidtone = 0;
    for (size_t i = 0; i < a.pixels.size(); ++i) {
        const int d = std::abs(int(a.pixels[i]) - int(b.pixels[i]));
        worst = std::max(worst, d);
        const size_t px = i - i % 4;
        if (b.pixels[px] > 6000 && b.pixels[px + 1] > 6000 && b.pixels[px + 2] > 6000) worstMidtone = std::max(worstMidtone, d);
    }
    MESSAGE("lcms2 sRGB profile vs built-in sRGB: max " << worst << "/65535, " << worstMidtone
                                                        << "/65535 where every channel is above 6000");
    CHECK(worst <= 160);
    CHECK(worstMidtone <= 80);
}

TEST_CASE("ColorPipeline with a user's $OCIO config uses OCIO's processor, its displays and luma (D16)") {
    const std::string path = test::TempDir() + "/user-config.ocio";
    std::ofstream(path) << BuiltinOcioConfig();
    ScopedOcio user(path.c_str());
    CHECK(UserOcioConfigPath() == path);
    const ColorPipeline viaOcio = ColorPipeline::Create(color::ProPhoto(), {.display = "Display P3", .bits = 16});
    CHECK(viaOcio.GetPath() == ColorPipeline::Path::Ocio);
    CHECK(viaOcio.Describe() == "display Display P3, view Standard ($OCIO config " + path + ")");
    CHECK(ColorPipeline::Create(color::ProPhoto(), {.display = "Rec.2020/Standard"}).GetPath() == ColorPipeline::Path::Ocio);
    CHECK(ColorPipeline::Create(color::ProPhoto(), {}).Describe().find("display sRGB") == 0);  // the default display
    CHECK_THROWS_WITH_AS(ColorPipeline::Create(color::ProPhoto(), {.display = "cinema"}), doctest::Contains("its displays"),
                         UsageError);
    CHECK_THROWS_AS(ColorPipeline::Create(color::ProPhoto(), {.inputColorSpace = "nope"}), UsageError);
    const ColorPipeline fromSrgb = ColorPipeline::Create(color::ProPhoto(), {.inputColorSpace = "lin_srgb"});
    const color::Mat3 m = color::ConversionMatrix(color::Rec709(), color::ProPhoto());
    const color::Vec3 y = color::LuminanceWeights(color::ProPhoto());
    for (size_t j = 0; j < 3; ++j)
        CHECK(fromSrgb.LuminanceWeights()[j] == doctest::Approx(y[0] * m[0][j] + y[1] * m[1][j] + y[2] * m[2][j]).epsilon(1e-5));

    std::vector<std::array<float, 4>> pixels;
    std::mt19937 rng(4);
    std::uniform_real_distribution<float> u(-0.2f, 1.5f);
    for (int i = 0; i < 4096; ++i) pixels.push_back({u(rng), u(rng), u(rng), i % 7 == 0 ? 0.0f : 1.0f});
    const ImageRGBA image = FromPixels(pixels, 64);
    const PngImage a = viaOcio.Encode(image);
    ScopedOcio none(nullptr);
    const PngImage b = ColorPipeline::Create(color::ProPhoto(), {.display = "p3", .bits = 16}).Encode(image);
    int worst = 0;
    for (size_t i = 0; i < a.pixels.size(); ++i) worst = std::max(worst, std::abs(int(a.pixels[i]) - int(b.pixels[i])));
    MESSAGE("user config through OCIO vs the kernel: max " << worst << "/65535");
    CHECK(worst <= 1);
    const std::string bad = test::TempDir() + "/bad-config.ocio";
    std::ofstream(bad) << "ocio_profile_version: 2\nroles: [this is not a config";
    ScopedOcio broken(bad.c_str());
    CHECK_THROWS_WITH_AS(ColorPipeline::Create(color::ProPhoto(), {}), doctest::Contains(bad.c_str()), FormatError);
}

TEST_CASE("Display outputs: 10-bit PNG with sBIT, P3 / Rec.2020 / monitor ICC tags, float TIFF") {
    ScopedOcio noOcio(nullptr);
    std::vector<std::array<float, 4>> pixels;
    for (int i = 0; i < 64; ++i) pixels.push_back({i / 63.0f, 0.5f, 1 - i / 63.0f, 1});
    const ImageRGBA image = FromPixels(pixels, 8);
    const std::string dir = test::FreshDir("display-outputs");

    const PngImage ten = ColorPipeline::Create(color::Rec709(), {.display = "p3", .bits = 10}).Encode(image);
    WritePng(dir + "/ten.png", ten);
    const std::string bytes = test::FileBytes(dir + "/ten.png");
    CHECK(bytes.find("sBIT") != std::string::npos);
    CHECK(bytes.find("sBIT") < bytes.find("IDAT"));
    auto in = OIIO::ImageInput::open(dir + "/ten.png");
    REQUIRE(in);
    CHECK(in->spec().format == OIIO::TypeDesc::UINT16);
    std::vector<uint16_t> back(64 * 4);
    REQUIRE(in->read_image(0, 0, 0, 4, OIIO::TypeDesc::UINT16, back.data()));
    for (size_t i = 0; i < back.size(); ++i) CHECK((back[i] >> 6) == ten.pixels[i]);
    in->close();

    for (const char* display : {"p3", "rec2020"}) {
        const PngImage png = ColorPipeline::Create(color::Rec709(), {.display = display}).Encode(image);
        const std::string file = dir + "/" + display + ".png";
        WritePng(file, png);
        const ImageInfo info = ProbeImage(file);
        const std::optional<IccColorSpace> icc = ParseIccProfile(info.iccProfile);
        REQUIRE(icc.has_value());
        CHECK(icc->primaries.Near(std::string(display) == "p3" ? color::DisplayP3() : color::Rec2020(), 2e-3));
    }
    const std::string monitor = WriteProfile(cmsCreate_sRGBProfile(), "monitor.icc");
    const ColorPipeline viaIcc = ColorPipeline::Create(color::Rec709(), {.iccPath = monitor});
    WritePng(dir + "/icc.png", viaIcc.Encode(image));
    CHECK(ProbeImage(dir + "/icc.png").iccProfile == viaIcc.IccProfile());

    const ColorPipeline p3 = ColorPipeline::Create(color::Rec709(), {.display = "p3"});
    const ImageRGBA encoded = p3.EncodeFloat(image);
    WriteDisplayFloatTiff(dir + "/float.tif", encoded, p3.ColorSpaceTag());
    auto tif = OIIO::ImageInput::open(dir + "/float.tif");
    REQUIRE(tif);
    CHECK(tif->spec().format == OIIO::TypeDesc::FLOAT);
    CHECK(tif->spec().find_attribute("ICCProfile") != nullptr);
    std::vector<float> f(64 * 4);
    REQUIRE(tif->read_image(0, 0, 0, 4, OIIO::TypeDesc::FLOAT, f.data()));
    CHECK(std::memcmp(f.data(), encoded.Row(0), f.size() * sizeof(float)) == 0);
}
