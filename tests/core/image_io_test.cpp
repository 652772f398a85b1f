// Tests of core/image_io.h: round trips through OpenEXR and PNG in a temporary folder, the
// load-time conventions (sRGB decode, premultiplication D7, sanitising D6), metadata, every
// real image of ../shared/data, and atomic, input-preserving writes.
#include "core/image_io.h"

#include <doctest/doctest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <OpenImageIO/imageio.h>
#include <array>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <string>
#include <vector>

#include "core/color.h"
#include "core/error.h"
#include "core/icc_profile.h"
#include "core/image.h"
#include "tests/test_util.h"

namespace softcam {
namespace {

namespace fs = std::filesystem;

using test::FreshDir;

using test::FilesIn;

std::vector<uint8_t> FileBytes(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

bool Contains(const std::vector<uint8_t>& bytes, const std::string& needle) {
    return std::search(bytes.begin(), bytes.end(), needle.begin(), needle.end()) != bytes.end();
}

/// A small premultiplied test image whose values are exact in half precision.
ImageRGBA MakeExrTestImage(int w, int h) {
    ImageRGBA img(w, h);
    for (int y = 0; y < h; ++y) {
        for (int x = 0; x < w; ++x) {
            float* p = img.Pixel(x, y);
            const float a = static_cast<float>((x + y) % 5) / 4.0f;
            p[0] = static_cast<float>(x) * 0.25f * a;
            p[1] = static_cast<float>(y) * 8.0f - 16.0f;  // negative values survive
            p[2] = std::ldexp(1.0f, (x % 16) - 4);        // 1/16 .. 2048
            p[3] = a;
        }
    }
    return img;
}

void WriteFloatExrWithOiio(const std::string& path, int w, int h, const std::vector<float>& rgba) {
    auto out = OIIO::ImageOutput::create(path);
    REQUIRE(out);
    OIIO::ImageSpec spec(w, h, 4, OIIO::TypeDesc::FLOAT);
    REQUIRE(out->open(path, spec));
    REQUIRE(out->write_image(OIIO::TypeDesc::FLOAT, rgba.data()));
    REQUIRE(out->close());
}


/// Writes an integer TIFF through OpenImageIO (alpha last when channels is 2 or 4, straight
/// unless `associated`), with `icc` embedded as its ICC profile when not empty. libtiff stores
/// the profile as given, so garbage reaches the reader too.
void WriteIntegerTiff(const std::string& path, int w, int h, int channels, int bits, const std::vector<uint16_t>& codes,
                      const std::vector<uint8_t>& icc, bool associated = false) {
    const OIIO::TypeDesc type = bits == 8 ? OIIO::TypeDesc::UINT8 : OIIO::TypeDesc::UINT16;
    auto out = OIIO::ImageOutput::create("tiff");
    REQUIRE(out);
    OIIO::ImageSpec spec(w, h, channels, type);
    if (channels == 2 || channels == 4) spec.alpha_channel = channels - 1;
    if (!associated) spec.attribute("oiio:UnassociatedAlpha", 1);
    if (!icc.empty()) spec.attribute("ICCProfile", OIIO::TypeDesc(OIIO::TypeDesc::UINT8, static_cast<int>(icc.size())), icc.data());
    REQUIRE(out->open(path, spec));
    if (bits == 8) {
        std::vector<uint8_t> bytes(codes.begin(), codes.end());
        REQUIRE(out->write_image(type, bytes.data()));
    } else {
        REQUIRE(out->write_image(type, codes.data()));
    }
    REQUIRE(out->close());
}

/// True when a decoded float is the correctly rounded value of `exact` or one float ulp off.
bool WithinOneFloatUlp(float got, double exact) {
    if (exact == 0) return got == 0.0f;
    const double ulp = std::ldexp(1.0, std::ilogb(exact) - 23);
    return std::fabs(static_cast<double>(got) - exact) <= ulp;
}

/// Every row OpenRowReader delivers equals ReadImage's, bit for bit.
bool RowReaderMatches(const std::string& path, const ImageRGBA& whole) {
    const std::unique_ptr<RowReader> rows = OpenRowReader(path);
    for (int y = 0; y < whole.Height(); ++y) {
        if (std::memcmp(rows->NextRow(), whole.Row(y), static_cast<size_t>(whole.Width()) * 16) != 0) return false;
    }
    return true;
}

/// The value of a stored v4 `para` gamma (s15Fixed16).
double StoredGamma(double g) { return std::round(g * 65536) / 65536; }
}  // namespace

TEST_CASE("WriteExr and ReadImage round-trip half and float RGBA") {
    const std::string dir = FreshDir("exr_round_trip");
    const ImageRGBA img = MakeExrTestImage(37, 23);
    for (const bool half : {true, false}) {
        CAPTURE(half);
        const std::string path = dir + (half ? "/half.exr" : "/float.exr");
        ExrWriteOptions o;
        o.halfFloat = half;
        WriteExr(path, img, o);
        const LoadedImage back = ReadImage(path);
        CHECK(back.info.format == "openexr");
        CHECK(back.info.pixelType == (half ? "half" : "float"));
        CHECK(back.info.channels == 4);
        CHECK(back.info.hasAlpha);
        CHECK_FALSE(back.info.srgbEncoded);
        REQUIRE(back.pixels.Width() == 37);
        REQUIRE(back.pixels.Height() == 23);
        CHECK(back.sanitizedCount == 0);
        bool equal = true;
        for (size_t i = 0; i < img.PixelCount() * 4; ++i) equal = equal && img.Data()[i] == back.pixels.Data()[i];
        CHECK(equal);

        // RGB only: alpha reads back as 1.
        ExrWriteOptions rgb = o;
        rgb.writeAlpha = false;
        WriteExr(path, img, rgb);
        const LoadedImage noAlpha = ReadImage(path);
        CHECK(noAlpha.info.channels == 3);
        CHECK_FALSE(noAlpha.info.hasAlpha);
        CHECK(noAlpha.pixels.Pixel(3, 4)[0] == img.Pixel(3, 4)[0]);
        CHECK(noAlpha.pixels.Pixel(3, 4)[3] == 1.0f);
    }
}

TEST_CASE("WritePng and ReadImage round-trip 8-bit and 16-bit PNGs through the exact sRGB curve") {
    const std::string dir = FreshDir("png_round_trip");
    for (const int bits : {8, 16}) {
        for (const int channels : {3, 4}) {
            CAPTURE(bits);
            CAPTURE(channels);
            const int w = 61, h = 7;
            const int maxCode = (1 << bits) - 1;
            PngImage png;
            png.width = w;
            png.height = h;
            png.channels = channels;
            png.bits = bits;
            png.pixels.resize(static_cast<size_t>(w * h * channels));
            for (size_t i = 0; i < png.pixels.size(); ++i) {
                png.pixels[i] = static_cast<uint16_t>((i * 2654435761u) % static_cast<size_t>(maxCode + 1));
            }
            if (channels == 4) png.pixels[3] = static_cast<uint16_t>(maxCode);  // pixel 0 opaque
            const std::string path = dir + "/p" + std::to_string(bits) + "_" + std::to_string(channels) + ".png";
            WritePng(path, png);

            const LoadedImage back = ReadImage(path);
            CHECK(back.info.format == "png");
            CHECK(back.info.pixelType == (bits == 8 ? "uint8" : "uint16"));
            CHECK(back.info.channels == channels);
            CHECK(back.info.hasAlpha == (channels == 4));
            CHECK(back.info.srgbEncoded);
            CHECK(back.info.colorSpace == "sRGB");
            REQUIRE(back.pixels.Width() == w);
            REQUIRE(back.pixels.Height() == h);
            int wrong = 0;
            for (int y = 0; y < h; ++y) {
                for (int x = 0; x < w; ++x) {
                    const size_t at = static_cast<size_t>((y * w + x) * channels);
                    const float* p = back.pixels.Pixel(x, y);
                    const float a = channels == 4 ? static_cast<float>(png.pixels[at + 3]) / maxCode : 1.0f;
                    if (p[3] != a) ++wrong;
                    for (int c = 0; c < 3; ++c) {
                        // Straight alpha in the file, premultiplied in linear light on load (D7).
                        const float expect =
                            static_cast<float>(color::SrgbDecode(static_cast<double>(png.pixels[at + c]) / maxCode)) * a;
                        if (std::fabs(p[c] - expect) > 1e-6f) ++wrong;
                    }
                }
            }
            CHECK(wrong == 0);
            // The opaque pixel re-encodes to its code values.
            for (int c = 0; c < 3; ++c) {
                const double code = color::SrgbEncode(back.pixels.Pixel(0, 0)[c]) * maxCode;
                CHECK(std::lround(code) == png.pixels[static_cast<size_t>(c)]);
            }
        }
    }
}

TEST_CASE("ReadImage decodes the 8-bit sRGB code value 118 to about 0.18 linear") {
    const std::string path = FreshDir("srgb118") + "/grey118.png";
    PngImage png;
    png.width = 4;
    png.height = 2;
    png.channels = 3;
    png.pixels.assign(24, 118);
    WritePng(path, png);
    const LoadedImage back = ReadImage(path);
    const float v = back.pixels.Pixel(1, 1)[0];
    CHECK(v == doctest::Approx(0.18).epsilon(0.01));
    CHECK(v == static_cast<float>(color::SrgbDecode(118.0 / 255.0)));
    CHECK(back.pixels.Pixel(1, 1)[3] == 1.0f);
}

TEST_CASE("ReadImage premultiplies the alpha of mars-spirit-husband-hill.png in linear light (D7)") {
    const std::string path = test::SharedData("ldr/mars-spirit-husband-hill.png");
    const LoadedImage img = ReadImage(path);
    REQUIRE(img.pixels.Width() == 2048);
    REQUIRE(img.pixels.Height() == 1024);
    CHECK(img.info.hasAlpha);
    CHECK(img.info.srgbEncoded);

    // The straight-alpha code values, read independently through OpenImageIO.
    OIIO::ImageSpec config;
    config.attribute("oiio:UnassociatedAlpha", 1);
    auto in = OIIO::ImageInput::open(path, &config);
    REQUIRE(in);
    std::vector<uint8_t> raw(2048 * 1024 * 4);
    REQUIRE(in->read_image(0, 0, 0, 4, OIIO::TypeDesc::UINT8, raw.data()));
    in->close();

    int transparent = 0, partial = 0, wrong = 0;
    for (size_t i = 0; i < img.pixels.PixelCount(); ++i) {
        const float* p = img.pixels.Data() + 4 * i;
        const uint8_t* q = raw.data() + 4 * i;
        const float a = q[3] / 255.0f;
        if (p[3] != a) ++wrong;
        if (q[3] == 0) {
            ++transparent;
            if (p[0] != 0.0f || p[1] != 0.0f || p[2] != 0.0f) ++wrong;
        } else if (q[3] < 255) {
            ++partial;
        }
        for (int c = 0; c < 3; ++c) {
            const float expect = static_cast<float>(color::SrgbDecode(q[c] / 255.0)) * a;
            if (std::fabs(p[c] - expect) > 1e-6f) ++wrong;
        }
    }
    CHECK(wrong == 0);
    CHECK(transparent > 100000);  // the masked sky
    MESSAGE(transparent, " transparent and ", partial, " partially transparent pixels");
}

TEST_CASE("ReadImage sanitises NaN, infinities and values beyond the half range, and counts them (D6)") {
    const std::string path = FreshDir("sanitise") + "/hostile_values.exr";
    const float inf = std::numeric_limits<float>::infinity();
    const std::vector<float> rgba = {
        std::numeric_limits<float>::quiet_NaN(), 1.0f, 2.0f, 1.0f,  //
        inf, -3.0f, 0.5f, 1.0f,                                    //
        -inf, 65504.0f, -65504.0f, 1.0f,                           //
        1e6f, -1e6f, 0.25f, 1.0f};
    WriteFloatExrWithOiio(path, 4, 1, rgba);
    const LoadedImage img = ReadImage(path);
    const float* p = img.pixels.Data();
    CHECK(p[0] == 0.0f);
    CHECK(p[4] == 65504.0f);
    CHECK(p[5] == -3.0f);  // negative values are kept
    CHECK(p[8] == -65504.0f);
    CHECK(p[9] == 65504.0f);
    CHECK(p[10] == -65504.0f);
    CHECK(p[12] == 65504.0f);
    CHECK(p[13] == -65504.0f);
    CHECK(img.sanitizedCount == 5);  // NaN, +Inf, -Inf, 1e6, -1e6
    for (size_t i = 0; i < 16; ++i) CHECK(std::isfinite(p[i]));
}

TEST_CASE("WriteExr writes chromaticities and string attributes that ProbeImage reads back") {
    const std::string path = FreshDir("chroma") + "/prophoto.exr";
    ExrWriteOptions o;
    o.chromaticities = color::ProPhoto();
    o.attributes["softcam:projection"] = "spherical";
    o.attributes["softcam:note"] = "round trip";
    WriteExr(path, MakeExrTestImage(8, 4), o);
    const ImageInfo info = ProbeImage(path);
    REQUIRE(info.chromaticities.has_value());
    CHECK(info.chromaticities->Near(color::ProPhoto(), 1e-6));
    CHECK(color::NameOf(*info.chromaticities) == "prophoto");
    CHECK(info.attributes.at("softcam:projection") == "spherical");
    CHECK(info.attributes.at("softcam:note") == "round trip");
    CHECK(info.envmap.empty());
    CHECK(info.mipLevels == 1);
    CHECK_FALSE(info.tiled);
}

TEST_CASE("ReadImage and ProbeImage of a missing file throw IoError naming the file") {
    const std::string path = test::TempDir() + "/no-such-forest.exr";
    CHECK_THROWS_AS(ReadImage(path), IoError);
    CHECK_THROWS_AS(ProbeImage(path), IoError);
    try {
        ReadImage(path);
    } catch (const IoError& e) {
        CHECK(std::string(e.what()).find("no-such-forest.exr") != std::string::npos);
        CHECK(std::string(e.what()).find("not found") != std::string::npos);
    }
}

TEST_CASE("ReadImage of a truncated copy of a valid EXR throws FormatError naming the file") {
    const std::vector<uint8_t> bytes = FileBytes(test::SharedData("hdri/forest.exr"));
    REQUIRE(bytes.size() > 1000);
    const std::string dir = FreshDir("truncated");
    for (const size_t keep : {bytes.size() / 2, bytes.size() - 1, size_t{300}, size_t{7}}) {
        CAPTURE(keep);
        const std::string path = dir + "/forest-truncated.exr";
        {
            std::ofstream out(path, std::ios::binary | std::ios::trunc);
            out.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(keep));
        }
        CHECK_THROWS_AS(ReadImage(path), FormatError);
        try {
            ReadImage(path);
        } catch (const FormatError& e) {
            CHECK(std::string(e.what()).find("forest-truncated.exr") != std::string::npos);
        }
    }
}

TEST_CASE("ReadImage reads every real image in shared/data with plausible sizes and values") {
    std::vector<std::string> files;
    for (const char* folder : {"hdri", "openexr", "ldr"}) {
        for (const auto& e : fs::directory_iterator(test::SharedData(folder))) {
            const std::string ext = e.path().extension().string();
            if (ext == ".exr" || ext == ".png" || ext == ".jpg") files.push_back(e.path().string());
        }
    }
    std::sort(files.begin(), files.end());
    CHECK(files.size() == 19);  // 8 hdri, 9 openexr, 2 ldr
    for (const std::string& f : files) {
        CAPTURE(f);
        const ImageInfo info = ProbeImage(f);
        const LoadedImage img = ReadImage(f);
        CHECK(img.pixels.Width() == info.width);
        CHECK(img.pixels.Height() == info.height);
        CHECK(info.width >= 500);
        CHECK(info.width <= 4096);
        CHECK(info.height >= 400);
        CHECK(info.height <= 2048);
        float peak = 0;
        bool finite = true;
        for (size_t i = 0; i < img.pixels.PixelCount() * 4; ++i) {
            finite = finite && std::isfinite(img.pixels.Data()[i]);
            if (i % 4 != 3) peak = std::max(peak, img.pixels.Data()[i]);
        }
        CHECK(finite);
        CHECK(peak > 0.5f);
        if (f.find("/hdri/") != std::string::npos) {
            CHECK(info.width == 1024);
            CHECK(info.height == 512);
            CHECK(info.pixelType == "float");
            CHECK(info.attributes.at("compression") == "dwab");
            CHECK(peak > 20.0f);  // real HDR
        }
    }
}

TEST_CASE("ProbeImage reports StageEnvLatLong.exr as a tiled, mip-mapped latlong environment map") {
    const ImageInfo info = ProbeImage(test::SharedData("openexr/StageEnvLatLong.exr"));
    CHECK(info.envmap == "latlong");
    CHECK(info.width == 1000);
    CHECK(info.height == 500);
    CHECK(info.tiled);
    CHECK(info.tileWidth == 64);
    CHECK(info.tileHeight == 64);
    CHECK(info.mipLevels == 11);
    CHECK(info.pixelType == "half");
    CHECK(info.channels == 3);
    CHECK(ProbeImage(test::SharedData("hdri/city.exr")).envmap.empty());
}

TEST_CASE("ReadImage with mipLevel reads the requested level of a mip-mapped EXR") {
    SUBCASE("ColorCodedLevels.exr: each level has its own colour") {
        const std::string path = test::SharedData("openexr/ColorCodedLevels.exr");
        std::vector<std::array<float, 3>> colours;
        for (int level = 0; level < 4; ++level) {
            ReadOptions o;
            o.mipLevel = level;
            const LoadedImage img = ReadImage(path, o);
            CHECK(img.pixels.Width() == (512 >> level));
            CHECK(img.pixels.Height() == (512 >> level));
            CHECK(img.info.width == 512);  // info describes level 0
            const float* c = img.pixels.Pixel(img.pixels.Width() / 2, img.pixels.Height() / 2);
            colours.push_back({c[0], c[1], c[2]});
        }
        for (size_t i = 1; i < colours.size(); ++i) CHECK(colours[i] != colours[i - 1]);
    }
    SUBCASE("StageEnvLatLong.exr: levels round up") {
        ReadOptions o;
        o.mipLevel = 3;
        const LoadedImage img = ReadImage(test::SharedData("openexr/StageEnvLatLong.exr"), o);
        CHECK(img.pixels.Width() == 125);
        CHECK(img.pixels.Height() == 63);
        o.mipLevel = 10;
        const LoadedImage last = ReadImage(test::SharedData("openexr/StageEnvLatLong.exr"), o);
        CHECK(last.pixels.Width() == 1);
        CHECK(last.pixels.Height() == 1);
    }
    SUBCASE("a level the file does not have is a usage error") {
        ReadOptions o;
        o.mipLevel = 11;
        CHECK_THROWS_AS(ReadImage(test::SharedData("openexr/StageEnvLatLong.exr"), o), UsageError);
        o.mipLevel = 1;
        CHECK_THROWS_AS(ReadImage(test::SharedData("hdri/city.exr"), o), UsageError);
    }
}

TEST_CASE("ReadImage refuses to decode an image beyond ReadOptions::maxDecodedBytes") {
    ReadOptions o;
    o.maxDecodedBytes = 1 << 20;
    CHECK_THROWS_AS(ReadImage(test::SharedData("hdri/forest.exr"), o), FormatError);
    CHECK_THROWS_AS(ReadImage(test::SharedData("ldr/earth-xplanet.jpg"), o), FormatError);
    CHECK_NOTHROW(ProbeImage(test::SharedData("hdri/forest.exr")));
}

TEST_CASE("ReadImage recognises OpenEXR by its magic number, not its name, and refuses fake .exr files") {
    const std::string dir = FreshDir("magic");
    fs::copy_file(test::SharedData("hdri/studio.exr"), dir + "/studio.data");
    CHECK(ReadImage(dir + "/studio.data").info.format == "openexr");
    {
        std::ofstream out(dir + "/fake.exr", std::ios::binary);
        out << "this is not an image at all";
    }
    CHECK_THROWS_AS(ReadImage(dir + "/fake.exr"), FormatError);
    CHECK_THROWS_AS(ProbeImage(dir + "/fake.exr"), FormatError);
}

TEST_CASE("ReadImage expands a grey EXR to RGB") {
    const std::string path = FreshDir("grey") + "/grey.exr";
    auto out = OIIO::ImageOutput::create(path);
    REQUIRE(out);
    OIIO::ImageSpec spec(3, 2, 1, OIIO::TypeDesc::HALF);
    spec.channelnames = {"Y"};
    REQUIRE(out->open(path, spec));
    const std::vector<float> y = {0.0f, 0.5f, 1.0f, 2.0f, 4.0f, 8.0f};
    REQUIRE(out->write_image(OIIO::TypeDesc::FLOAT, y.data()));
    REQUIRE(out->close());
    const LoadedImage img = ReadImage(path);
    CHECK_FALSE(img.info.hasAlpha);
    for (int i = 0; i < 6; ++i) {
        const float* p = img.pixels.Data() + 4 * i;
        CHECK(p[0] == y[static_cast<size_t>(i)]);
        CHECK(p[1] == p[0]);
        CHECK(p[2] == p[0]);
        CHECK(p[3] == 1.0f);
    }
}

TEST_CASE("WritePng tags sRGB with an sRGB chunk and P3 and Rec.2020 with an ICC profile") {
    const std::string dir = FreshDir("png_tags");
    PngImage png;
    png.width = 2;
    png.height = 2;
    png.channels = 3;
    png.pixels.assign(12, 200);
    WritePng(dir + "/srgb.png", png);
    const std::vector<uint8_t> srgb = FileBytes(dir + "/srgb.png");
    CHECK(Contains(srgb, "sRGB"));
    CHECK_FALSE(Contains(srgb, "iCCP"));
    for (const char* cs : {"p3", "rec2020"}) {
        CAPTURE(cs);
        png.colorSpace = cs;
        const std::string path = dir + "/" + cs + ".png";
        WritePng(path, png);
        const std::vector<uint8_t> bytes = FileBytes(path);
        CHECK(Contains(bytes, "iCCP"));
        CHECK_FALSE(Contains(bytes, "sRGB"));
        const ImageInfo info = ProbeImage(path);
        REQUIRE(info.iccProfile.size() > 128);
        CHECK(std::string(info.iccProfile.begin() + 36, info.iccProfile.begin() + 40) == "acsp");
        CHECK(std::string(info.iccProfile.begin() + 16, info.iccProfile.begin() + 20) == "RGB ");
    }
    png.colorSpace = "nonsense";
    CHECK_THROWS_AS(WritePng(dir + "/bad.png", png), UsageError);
}

TEST_CASE("ReadImage decodes an image with an embedded gamma-1.8 ProPhoto ICC profile through that curve (D21)") {
    const std::string dir = FreshDir("icc_gamma");
    const IccToneCurve g18 = IccToneCurve::Gamma(1.8);
    const std::vector<uint8_t> romm = MakeIccProfile(color::ProPhoto(), {g18, g18, g18}, "ProPhoto, gamma 1.8");
    const double q = StoredGamma(1.8);  // 1.8000030...: what the file holds
    // 8-bit PNG: every code in R, its mirror in G, the code again in B.
    PngImage png;
    png.width = 256;
    png.height = 2;
    png.channels = 3;
    for (int y = 0; y < 2; ++y)
        for (int x = 0; x < 256; ++x) png.pixels.insert(png.pixels.end(), {uint16_t(x), uint16_t(255 - x), uint16_t(x)});
    png.iccProfile = romm;
    const std::string path = dir + "/romm.png";
    WritePng(path, png);
    const LoadedImage back = ReadImage(path);
    CHECK(back.info.iccProfile == romm);
    CHECK_FALSE(back.info.srgbEncoded);
    int wrong = 0;
    for (int x = 0; x < 256; ++x) {
        const float* p = back.pixels.Pixel(x, 1);
        if (!WithinOneFloatUlp(p[0], std::pow(x / 255.0, q))) ++wrong;
        if (!WithinOneFloatUlp(p[1], std::pow((255 - x) / 255.0, q))) ++wrong;
        if (p[2] != p[0]) ++wrong;
    }
    CHECK(wrong == 0);
    // Code 128 is (128/255)^1.8 up to the s15Fixed16 rounding of 1.8 (2e-6 relative), far from
    // the sRGB curve's 0.2158.
    const float v128 = back.pixels.Pixel(128, 0)[0];
    CHECK(v128 == doctest::Approx(std::pow(128.0 / 255.0, 1.8)).epsilon(3e-6));
    CHECK(std::fabs(v128 - color::SrgbDecode(128.0 / 255.0)) > 0.05);
    CHECK(back.pixels.Pixel(255, 0)[0] == 1.0f);
    CHECK(back.pixels.Pixel(0, 0)[0] == 0.0f);
    CHECK(RowReaderMatches(path, back.pixels));

    // 16-bit PNG, gamma 2.2 (a v2 profile: a `curv` gamma in u8Fixed8, 563/256 = 2.19921875).
    const IccToneCurve g22 = IccToneCurve::Gamma(2.2);
    png.bits = 16;
    png.width = 64;
    png.pixels.clear();
    for (int y = 0; y < 2; ++y)
        for (int x = 0; x < 64; ++x) {
            const uint16_t code = static_cast<uint16_t>(x * 1040 + 7);
            png.pixels.insert(png.pixels.end(), {code, uint16_t(65535 - code), code});
        }
    png.iccProfile = MakeIccProfile(color::Rec709(), {g22, g22, g22}, "gamma 2.2 v2", 2.1);
    WritePng(dir + "/g22.png", png);
    const LoadedImage wide = ReadImage(dir + "/g22.png");
    const double q22 = std::floor(std::round(2.2 * 65536) / 256) / 256;  // as lcms2 writes it
    wrong = 0;
    for (int x = 0; x < 64; ++x) {
        const double code = x * 1040 + 7;
        if (!WithinOneFloatUlp(wide.pixels.Pixel(x, 0)[0], std::pow(code / 65535, q22))) ++wrong;
        if (!WithinOneFloatUlp(wide.pixels.Pixel(x, 0)[1], std::pow((65535 - code) / 65535, q22))) ++wrong;
    }
    CHECK(wrong == 0);
    CHECK(wide.pixels.Pixel(32, 0)[0] == doctest::Approx(std::pow(33287.0 / 65535, 2.2)).epsilon(2e-3));
    CHECK(RowReaderMatches(dir + "/g22.png", wide.pixels));
}

TEST_CASE("ReadImage decodes each channel through its own ICC tone curve: parametric, sampled, sRGB-like (D21)") {
    const std::string dir = FreshDir("icc_per_channel");
    std::vector<uint16_t> ramp(1024);
    for (size_t i = 0; i < ramp.size(); ++i) ramp[i] = static_cast<uint16_t>(std::lround(65535 * std::pow(i / 1023.0, 3.0)));
    const std::vector<uint8_t> profile = MakeIccProfile(
        color::ProPhoto(), {IccToneCurve::Gamma(1.8), IccToneCurve::Sampled(ramp), IccToneCurve::Gamma(2.4)}, "three curves");
    auto sampled = [&](double x) {  // the ICC interpolation, written out here
        const double pos = x * 1023;
        const int i = std::min(static_cast<int>(pos), 1022);
        return (ramp[size_t(i)] + (ramp[size_t(i) + 1] - double(ramp[size_t(i)])) * (pos - i)) / 65535;
    };
    const int w = 97, h = 3;
    for (const int bits : {8, 16}) {
        for (const int channels : {3, 4}) {
            CAPTURE(bits);
            CAPTURE(channels);
            const int maxCode = (1 << bits) - 1;
            std::vector<uint16_t> codes;
            for (int i = 0; i < w * h; ++i) {
                const uint16_t k = static_cast<uint16_t>((static_cast<uint64_t>(i) * 2654435761u) % uint64_t(maxCode + 1));
                codes.insert(codes.end(), {k, k, k});
                if (channels == 4) codes.push_back(static_cast<uint16_t>(i % 3 == 0 ? maxCode : (i * 977) % (maxCode + 1)));
            }
            const std::string path = dir + "/c" + std::to_string(bits) + "_" + std::to_string(channels) + ".tif";
            WriteIntegerTiff(path, w, h, channels, bits, codes, profile);
            const LoadedImage back = ReadImage(path);
            CHECK_FALSE(back.info.srgbEncoded);
            int wrong = 0, distinct = 0;
            for (int i = 0; i < w * h; ++i) {
                const float* p = back.pixels.Pixel(i % w, i / w);
                const size_t at = static_cast<size_t>(i * channels);
                const double x = codes[at] / double(maxCode);
                const float a = channels == 4 ? static_cast<float>(codes[at + 3] / double(maxCode)) : 1.0f;
                const double r = std::pow(x, StoredGamma(1.8)), g = sampled(x), b = std::pow(x, StoredGamma(2.4));
                // Straight alpha: premultiplied after the decode (D7), in float: one float ulp
                // of the decode and half of the product. Opaque texels: the decode alone.
                auto near = [&](float got, double exact) {
                    if (a == 1.0f) return WithinOneFloatUlp(got, exact);
                    return std::fabs(got - exact * a) <= 1.8e-7 * exact * a + 1e-30;
                };
                if (!near(p[0], r) || !near(p[1], g) || !near(p[2], b)) ++wrong;
                if (p[3] != a) ++wrong;
                if (x > 0.05 && x < 0.95 && p[0] > p[2] && p[2] > p[1]) ++distinct;  // x^1.8 > x^2.4 > x^3
            }
            CHECK(wrong == 0);
            CHECK(distinct > w * h / 2);
            CHECK(RowReaderMatches(path, back.pixels));
        }
    }
    // Associated alpha (TIFF's default): un-premultiplied, decoded per channel, premultiplied.
    const std::vector<uint16_t> assoc = {30000, 30000, 30000, 65535, 15000, 15000, 15000, 32768};
    WriteIntegerTiff(dir + "/assoc.tif", 2, 1, 4, 16, assoc, profile, /*associated=*/true);
    const LoadedImage pre = ReadImage(dir + "/assoc.tif");
    const double x = 30000.0 / 65535, a = 32768.0 / 65535;
    CHECK(WithinOneFloatUlp(pre.pixels.Pixel(0, 0)[0], std::pow(x, StoredGamma(1.8))));
    CHECK(pre.pixels.Pixel(0, 0)[1] == doctest::Approx(sampled(x)).epsilon(1e-6));
    CHECK(WithinOneFloatUlp(pre.pixels.Pixel(0, 0)[2], std::pow(x, StoredGamma(2.4))));
    CHECK(pre.pixels.Pixel(1, 0)[0] == doctest::Approx(std::pow(15000.0 / 65535 / a, StoredGamma(1.8)) * a).epsilon(1e-6));
    CHECK(pre.pixels.Pixel(1, 0)[1] == doctest::Approx(sampled(15000.0 / 65535 / a) * a).epsilon(1e-6));
    CHECK(pre.pixels.Pixel(1, 0)[2] == doctest::Approx(std::pow(15000.0 / 65535 / a, StoredGamma(2.4)) * a).epsilon(1e-6));
    CHECK(RowReaderMatches(dir + "/assoc.tif", pre.pixels));
}

TEST_CASE("ReadImage decodes an image with an embedded sRGB ICC profile exactly as an sRGB-tagged one") {
    const std::string dir = FreshDir("icc_srgb");
    const IccToneCurve s = IccToneCurve::Srgb();
    for (const int bits : {8, 16}) {
        CAPTURE(bits);
        PngImage png;
        png.width = 256;
        png.height = 4;
        png.channels = 4;
        png.bits = bits;
        const int maxCode = (1 << bits) - 1;
        for (int i = 0; i < 256 * 4 * 4; ++i) png.pixels.push_back(static_cast<uint16_t>((i * 40503u) % unsigned(maxCode + 1)));
        png.colorSpace = "srgb";
        WritePng(dir + "/chunk.png", png);
        png.iccProfile = MakeIccProfile(color::Rec709(), {s, s, s}, "sRGB, ICC");
        WritePng(dir + "/icc.png", png);
        png.iccProfile = MakeIccProfile(color::DisplayP3(), {s, s, s}, "Display P3, ICC");
        WritePng(dir + "/p3.png", png);
        const LoadedImage chunk = ReadImage(dir + "/chunk.png");
        for (const char* name : {"/icc.png", "/p3.png"}) {
            CAPTURE(name);
            const LoadedImage icc = ReadImage(dir + name);
            CHECK_FALSE(icc.info.iccProfile.empty());
            CHECK(icc.info.srgbEncoded);
            CHECK(std::memcmp(icc.pixels.Data(), chunk.pixels.Data(), chunk.pixels.PixelCount() * 16) == 0);
            CHECK(RowReaderMatches(dir + name, icc.pixels));
        }
    }
}

TEST_CASE("ReadImage falls back to the sRGB curve for garbage, non-RGB and unreadable ICC profiles, without crashing") {
    const std::string dir = FreshDir("icc_garbage");
    const int w = 64, h = 2;
    std::vector<uint16_t> codes;
    for (int i = 0; i < w * h * 3; ++i) codes.push_back(static_cast<uint16_t>((i * 37) % 256));
    WriteIntegerTiff(dir + "/plain.tif", w, h, 3, 8, codes, {});
    const LoadedImage plain = ReadImage(dir + "/plain.tif");
    REQUIRE(plain.info.srgbEncoded);
    CHECK(plain.pixels.Pixel(1, 0)[1] == static_cast<float>(color::SrgbDecode(codes[4] / 255.0)));

    const IccToneCurve g18 = IccToneCurve::Gamma(1.8);
    const std::vector<uint8_t> romm = MakeIccProfile(color::ProPhoto(), {g18, g18, g18}, "ROMM");
    std::vector<std::vector<uint8_t>> blobs;
    blobs.push_back(std::vector<uint8_t>(600, 0xAB));                     // garbage
    blobs.push_back(std::vector<uint8_t>(romm.begin(), romm.begin() + 200));  // truncated
    std::vector<uint8_t> grey = romm;                                      // not an RGB profile
    std::memcpy(grey.data() + 16, "GRAY", 4);
    blobs.push_back(grey);
    std::vector<uint8_t> unreadable = romm;  // all three TRC tags' data overwritten
    for (size_t i = 128 + 4; i + 4 <= unreadable.size(); ++i) {
        if (std::memcmp(unreadable.data() + i, "para", 4) == 0) std::memset(unreadable.data() + i, 0xEE, 12);
    }
    CHECK(unreadable != romm);
    blobs.push_back(unreadable);
    for (size_t k = 0; k < blobs.size(); ++k) {
        CAPTURE(k);
        const std::string path = dir + "/bad" + std::to_string(k) + ".tif";
        WriteIntegerTiff(path, w, h, 3, 8, codes, blobs[k]);
        LoadedImage bad;
        REQUIRE_NOTHROW(bad = ReadImage(path));
        CHECK(bad.info.iccProfile == blobs[k]);  // the blob did reach the reader
        CHECK(bad.info.srgbEncoded);
        CHECK(std::memcmp(bad.pixels.Data(), plain.pixels.Data(), plain.pixels.PixelCount() * 16) == 0);
        CHECK(RowReaderMatches(path, bad.pixels));
    }
    // Grey data with an RGB profile keeps the sRGB curve too (the profile does not fit it).
    std::vector<uint16_t> greyCodes(codes.begin(), codes.begin() + w * h);
    WriteIntegerTiff(dir + "/grey.tif", w, h, 1, 8, greyCodes, romm);
    const LoadedImage g = ReadImage(dir + "/grey.tif");
    CHECK(g.pixels.Pixel(5, 0)[0] == static_cast<float>(color::SrgbDecode(greyCodes[5] / 255.0)));
    CHECK(g.pixels.Pixel(5, 0)[2] == g.pixels.Pixel(5, 0)[0]);
}

TEST_CASE("WritePng and WriteExr write atomically and leave no temporary files") {
    const std::string dir = FreshDir("atomic");
    PngImage png;
    png.width = 3;
    png.height = 3;
    png.channels = 4;
    png.pixels.assign(36, 255);
    WritePng(dir + "/out.png", png);
    WritePng(dir + "/out.png", png);  // replaces
    WriteExr(dir + "/out.exr", MakeExrTestImage(5, 5));
    WriteExr(dir + "/out.exr", MakeExrTestImage(6, 6));
    CHECK(FilesIn(dir) == std::vector<std::string>{"out.exr", "out.png"});
    CHECK(ProbeImage(dir + "/out.exr").width == 6);
    // The files get the usual permissions (0666 less the umask), not mkstemp's 0600.
    const mode_t mask = ::umask(0);
    ::umask(mask);
    for (const char* name : {"/out.png", "/out.exr"}) {
        struct stat st {};
        REQUIRE(::stat((dir + name).c_str(), &st) == 0);
        CHECK((st.st_mode & 0777) == (0666 & ~mask));
    }

    // Failures: an unwritable target leaves nothing behind and throws IoError.
    CHECK_THROWS_AS(WritePng(dir + "/missing-folder/out.png", png), IoError);
    fs::create_directory(dir + "/a-folder.png");
    CHECK_THROWS_AS(WritePng(dir + "/a-folder.png", png), IoError);
    CHECK_THROWS_AS(WriteExr(dir + "/a-folder.png", MakeExrTestImage(2, 2)), IoError);
    CHECK(FilesIn(dir) == std::vector<std::string>{"a-folder.png", "out.exr", "out.png"});
    CHECK(FilesIn(dir + "/a-folder.png").empty());
}

TEST_CASE("RefuseToOverwriteInputs refuses an input, also through symbolic and hard links") {
    const std::string dir = FreshDir("refuse");
    const std::string input = dir + "/in.exr";
    WriteExr(input, MakeExrTestImage(2, 2));
    fs::create_symlink(input, dir + "/link.exr");
    fs::create_hard_link(input, dir + "/hard.exr");
    WriteExr(dir + "/other.exr", MakeExrTestImage(2, 2));

    CHECK_THROWS_AS(RefuseToOverwriteInputs(input, {input}), UsageError);
    CHECK_THROWS_AS(RefuseToOverwriteInputs(dir + "/link.exr", {input}), UsageError);
    CHECK_THROWS_AS(RefuseToOverwriteInputs(dir + "/hard.exr", {dir + "/other.exr", input}), UsageError);
    CHECK_THROWS_AS(RefuseToOverwriteInputs(dir + "/./in.exr", {dir + "/link.exr"}), UsageError);
    try {
        RefuseToOverwriteInputs(input, {input});
    } catch (const UsageError& e) {
        CHECK(std::string(e.what()) == "refusing to overwrite input file " + input);
    }
    CHECK_NOTHROW(RefuseToOverwriteInputs(dir + "/other.exr", {input}));
    CHECK_NOTHROW(RefuseToOverwriteInputs(dir + "/new.exr", {input}));
    CHECK_NOTHROW(RefuseToOverwriteInputs(dir + "/new.exr", {dir + "/missing.exr"}));
}

}  // namespace softcam
