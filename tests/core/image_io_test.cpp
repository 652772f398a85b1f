// Tests of core/image_io.h: round trips through OpenEXR and PNG in a temporary folder, the
// load-time conventions (sRGB decode, premultiplication D7, sanitising D6), metadata, every
// real image of ../shared/data, and atomic, input-preserving writes.
#include "core/image_io.h"

#include <doctest/doctest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <OpenImageIO/imageio.h>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <string>
#include <vector>

#include "core/color.h"
#include "core/error.h"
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
