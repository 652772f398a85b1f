// Tests of the out-of-core pyramid builder (core/pyramid_builder.h, issue 3, D17) and of
// RowReader (core/image_io.h), which feeds it: level geometry (floor chain, D5), bit-for-bit
// agreement with MipChain, half rounding, header metadata, OpenImageIO's view of the file,
// memory that does not grow with the height, atomic output and clean failure, and the CLI.
#include "core/pyramid_builder.h"

#include <doctest/doctest.h>

#include <ImfHeader.h>
#include <ImfOutputFile.h>
#include <ImfChannelList.h>
#include <ImfFrameBuffer.h>
#include <OpenImageIO/imageio.h>
#include <half.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include "core/color.h"
#include "core/error.h"
#include "core/exr_pyramid.h"
#include "core/image_io.h"
#include "core/input_mapping.h"
#include "core/geometry.h"
#include "core/mip.h"
#include "tests/test_util.h"

namespace softcam {
namespace {

namespace fs = std::filesystem;

using test::FreshDir;

using test::FilesIn;

using test::FileBytes;

/// A premultiplied float image whose values are not representable in half (so half rounding
/// shows), with varying alpha, negative values and a bright peak.
ImageRGBA MakeImage(int w, int h) {
    ImageRGBA img(w, h);
    for (int y = 0; y < h; ++y) {
        for (int x = 0; x < w; ++x) {
            float* p = img.Pixel(x, y);
            const float a = 0.25f + 0.75f * static_cast<float>((x * 7 + y * 3) % 11) / 10.0f;
            p[0] = a * (0.1f + 0.37f * std::sin(0.013f * static_cast<float>(x)) * std::cos(0.021f * static_cast<float>(y)));
            p[1] = a * (0.001f * static_cast<float>(x) + 0.0007f * static_cast<float>(y)) - 0.01f;
            p[2] = a * std::exp2(static_cast<float>((x + 2 * y) % 23) - 11.0f) * 1.0001f;
            p[3] = a;
        }
    }
    img.Pixel(w / 2, h / 2)[0] = 30000.5f;  // a sun
    return img;
}

std::string WriteInput(const std::string& dir, const std::string& name, int w, int h, bool alpha = true) {
    const std::string path = dir + "/" + name;
    ExrWriteOptions o;
    o.halfFloat = false;
    o.writeAlpha = alpha;
    WriteExr(path, MakeImage(w, h), o);
    return path;
}

/// A whole level assembled from its tiles.
ImageRGBA AssembleLevel(const TileSource& source, int level) {
    const PyramidInfo& info = source.Info();
    ImageRGBA img(info.Width(level), info.Height(level));
    for (int ty = 0; ty < info.TilesY(level); ++ty) {
        for (int tx = 0; tx < info.TilesX(level); ++tx) {
            const TileKey key{level, tx, ty};
            const ImageRGBA tile = source.ReadTile(key);
            REQUIRE(tile.Width() == info.TileWidthAt(key));
            REQUIRE(tile.Height() == info.TileHeightAt(key));
            for (int y = 0; y < tile.Height(); ++y) {
                std::memcpy(img.Pixel(tx * info.tileWidth, ty * info.tileHeight + y), tile.Row(y),
                            sizeof(float) * 4 * static_cast<size_t>(tile.Width()));
            }
        }
    }
    return img;
}

/// Number of texel values that differ between two images of the same size.
size_t Differences(const ImageRGBA& a, const ImageRGBA& b) {
    REQUIRE(a.Width() == b.Width());
    REQUIRE(a.Height() == b.Height());
    size_t n = 0;
    for (size_t i = 0; i < a.PixelCount() * 4; ++i) n += a.Data()[i] != b.Data()[i];
    return n;
}

/// A copy of a single-part scanline OpenEXR file (`chunks` chunks) whose chunks from `from` on
/// keep their headers (so the structure validates) but carry garbage instead of compressed data.
std::string GarbleScanlineChunks(const std::string& bytes, int chunks, int from) {
    // The offset table is the `chunks` offsets right before the first chunk.
    const size_t tableBytes = 8 * static_cast<size_t>(chunks);
    size_t table = 0;
    for (size_t p = 8; p + tableBytes <= bytes.size(); ++p) {
        uint64_t first = 0;
        std::memcpy(&first, bytes.data() + p, 8);
        if (first == p + tableBytes) {
            table = p;
            break;
        }
    }
    REQUIRE(table != 0);
    std::string out = bytes;
    for (int c = from; c < chunks; ++c) {
        uint64_t offset = 0;
        std::memcpy(&offset, bytes.data() + table + 8 * static_cast<size_t>(c), 8);
        int32_t size = 0;
        std::memcpy(&size, bytes.data() + offset + 4, 4);
        REQUIRE(offset + 8 + static_cast<uint64_t>(size) <= bytes.size());
        for (int32_t i = 0; i < size; ++i) out[offset + 8 + static_cast<size_t>(i)] = static_cast<char>(i * 37 + 11);
    }
    return out;
}

}  // namespace

TEST_CASE("a built pyramid's levels follow the floor chain down to 1x1") {
    const std::string dir = FreshDir("pyr_levels");
    for (const auto& size : {std::pair{1000, 500}, std::pair{999, 333}, std::pair{1, 1}, std::pair{513, 2}}) {
        // Plain variables: clang 14 cannot capture structured bindings in doctest's lambdas.
        const int w = size.first, h = size.second;
        CAPTURE(w);
        CAPTURE(h);
        const std::string in = WriteInput(dir, "in.exr", w, h);
        const std::string out = dir + "/out.exr";
        BuildOptions o;
        o.tileSize = 64;
        const BuildResult r = BuildExrPyramid(in, out, o);
        const int levels = PyramidInfo::FullChainLength(w, h);
        CHECK(r.levels == levels);
        CHECK(r.width == w);
        CHECK(r.height == h);
        const auto pyramid = OpenExrPyramid(out);
        const PyramidInfo& info = pyramid->Info();
        CHECK(info.levelWidths == PyramidInfo::FloorChain(w, levels));
        CHECK(info.levelHeights == PyramidInfo::FloorChain(h, levels));
        CHECK(info.tileWidth == 64);
        CHECK(info.tileHeight == 64);
        int64_t tiles = 0;
        for (int l = 0; l < info.LevelCount(); ++l) tiles += int64_t{info.TilesX(l)} * info.TilesY(l);
        CHECK(r.tiles == tiles);
        CHECK(info.metadata.attributes.at("openexr:roundingmode") == "down");
        CHECK(info.metadata.attributes.at("openexr:levelmode") == "mipmap");
    }
}

TEST_CASE("with float channels and lossless compression every level equals MipChain bit for bit") {
    const std::string dir = FreshDir("pyr_exact");
    // 1000x500 gives odd levels (125, 31, 15, 7, 3); 999x333 is planar-shaped and odd from level 0.
    for (const auto& c : {std::tuple{1000, 500, 256, "zip"}, std::tuple{999, 333, 100, "piz"}, std::tuple{77, 301, 32, "none"}}) {
        const int w = std::get<0>(c), h = std::get<1>(c), tile = std::get<2>(c);
        const char* const compression = std::get<3>(c);
        CAPTURE(w);
        CAPTURE(h);
        CAPTURE(compression);
        const std::string in = WriteInput(dir, "in.exr", w, h);
        const std::string out = dir + "/out.exr";
        BuildOptions o;
        o.halfFloat = false;
        o.tileSize = tile;
        o.compression = compression;
        BuildExrPyramid(in, out, o);
        const MipChain chain(ReadImage(in).pixels);
        const auto pyramid = OpenExrPyramid(out);
        REQUIRE(pyramid->Info().LevelCount() == chain.LevelCount());
        CHECK(pyramid->Info().metadata.pixelType == "float");
        for (int l = 0; l < chain.LevelCount(); ++l) {
            CAPTURE(l);
            CHECK(Differences(AssembleLevel(*pyramid, l), chain.Level(l)) == 0);
        }
    }
}

TEST_CASE("with half channels every level is MipChain's level rounded to half") {
    const std::string dir = FreshDir("pyr_half");
    const std::string in = WriteInput(dir, "in.exr", 1000, 500);
    const std::string out = dir + "/out.exr";
    const BuildResult r = BuildExrPyramid(in, out);  // defaults: half, zip, 256x256
    CHECK(r.channels == 4);
    const MipChain chain(ReadImage(in).pixels);
    const auto pyramid = OpenExrPyramid(out);
    CHECK(pyramid->Info().metadata.pixelType == "half");
    CHECK(pyramid->Info().tileWidth == 256);
    size_t inexact = 0;
    for (int l = 0; l < chain.LevelCount(); ++l) {
        const ImageRGBA level = AssembleLevel(*pyramid, l);
        const ImageRGBA& ref = chain.Level(l);
        size_t wrong = 0;
        for (size_t i = 0; i < ref.PixelCount() * 4; ++i) {
            const float v = ref.Data()[i];
            wrong += level.Data()[i] != static_cast<float>(half(v));
            // Within half rounding: 2^-11 relative (or half's smallest subnormal step).
            if (std::fabs(level.Data()[i] - v) > std::max(std::ldexp(std::fabs(v), -11), 6.0e-8f)) ++inexact;
        }
        CHECK(wrong == 0);
    }
    CHECK(inexact == 0);
}

TEST_CASE("an input without alpha gives an RGB pyramid whose alpha reads as 1") {
    const std::string dir = FreshDir("pyr_rgb");
    const std::string in = WriteInput(dir, "in.exr", 300, 200, /*alpha=*/false);
    const std::string out = dir + "/out.exr";
    const BuildResult r = BuildExrPyramid(in, out);
    CHECK(r.channels == 3);
    const auto pyramid = OpenExrPyramid(out);
    CHECK_FALSE(pyramid->Info().metadata.hasAlpha);
    const ImageRGBA top = AssembleLevel(*pyramid, pyramid->Info().LevelCount() - 1);
    CHECK(top.Pixel(0, 0)[3] == 1.0f);
    const ImageRGBA l2 = AssembleLevel(*pyramid, 2);
    for (size_t i = 0; i < l2.PixelCount(); ++i) REQUIRE(l2.Data()[4 * i + 3] == 1.0f);
}

TEST_CASE("the header records chromaticities, the mapping, the pose and the exposure") {
    const std::string dir = FreshDir("pyr_header");
    const std::string in = WriteInput(dir, "in.exr", 640, 400);
    SUBCASE("planar") {
        BuildOptions o;
        o.mapping = InputMapping::Planar(640, 400, 50.0 * kDegrees, 300.25, 210.0);
        o.chromaticities = color::DisplayP3();
        o.pose = "10,-5,2";
        o.attributes["softcam:note"] = "made by a test";
        BuildExrPyramid(in, dir + "/planar.exr", o);
        const ImageInfo info = ProbeImage(dir + "/planar.exr");
        REQUIRE(info.chromaticities);
        CHECK(info.chromaticities->Near(color::DisplayP3(), 1e-6));
        CHECK(info.attributes.at("softcam:projection") == "planar");
        CHECK(std::stod(info.attributes.at("softcam:hfov")) == doctest::Approx(50.0).epsilon(1e-12));
        CHECK(info.attributes.at("softcam:cx") == "300.25");
        CHECK(info.attributes.at("softcam:cy") == "210");
        CHECK(info.attributes.at("softcam:pose") == "10,-5,2");
        CHECK(info.attributes.at("softcam:exposure") == "0");
        CHECK(info.attributes.at("softcam:note") == "made by a test");
        CHECK(info.envmap.empty());
    }
    SUBCASE("spherical and cylindrical extents in degrees") {
        BuildOptions o;
        o.mapping = InputMapping::Spherical(640, 400, -120 * kDegrees, 100 * kDegrees, 60 * kDegrees, -40 * kDegrees);
        BuildExrPyramid(in, dir + "/sph.exr", o);
        ImageInfo info = ProbeImage(dir + "/sph.exr");
        CHECK(info.attributes.at("softcam:projection") == "spherical");
        CHECK(info.attributes.at("softcam:theta_min") == "-120");
        CHECK(info.attributes.at("softcam:theta_max") == "100");
        CHECK(info.attributes.at("softcam:phi_min") == "-40");
        CHECK(info.attributes.at("softcam:phi_max") == "60");
        REQUIRE(info.chromaticities);  // the input's (WriteExr writes Rec.709)
        CHECK(info.chromaticities->Near(color::Rec709(), 1e-6));
        o.mapping = InputMapping::Cylindrical(640, 400, -180 * kDegrees, 180 * kDegrees, 30 * kDegrees, -20 * kDegrees);
        BuildExrPyramid(in, dir + "/cyl.exr", o);
        info = ProbeImage(dir + "/cyl.exr");
        CHECK(info.attributes.at("softcam:projection") == "cylindrical");
        CHECK(std::stod(info.attributes.at("softcam:phi_max")) == doctest::Approx(30).epsilon(1e-12));
        CHECK(std::stod(info.attributes.at("softcam:phi_min")) == doctest::Approx(-20).epsilon(1e-12));
    }
    SUBCASE("OpenEXR's lat-long mapping becomes envmap latlong (D12)") {
        BuildOptions o;
        o.mapping = InputMapping::OpenExrLatLong(640, 400);
        BuildExrPyramid(in, dir + "/ll.exr", o);
        const ImageInfo info = ProbeImage(dir + "/ll.exr");
        CHECK(info.envmap == "latlong");
        CHECK(info.attributes.count("softcam:projection") == 0);
    }
}

TEST_CASE("OpenImageIO reads a built pyramid as a tiled mip-mapped texture") {
    const std::string dir = FreshDir("pyr_oiio");
    const std::string in = WriteInput(dir, "in.exr", 1000, 500);
    const std::string out = dir + "/out.exr";
    BuildOptions o;
    o.halfFloat = false;
    const BuildResult r = BuildExrPyramid(in, out, o);
    auto input = OIIO::ImageInput::open(out);
    REQUIRE(input);
    CHECK(input->spec().tile_width == 256);
    CHECK(input->spec().tile_height == 256);
    int levels = 0;
    OIIO::ImageSpec spec;
    while (input->seek_subimage(0, levels, spec)) {
        CHECK(spec.width == MipChain::LevelSize(1000, levels));
        CHECK(spec.height == MipChain::LevelSize(500, levels));
        ++levels;
    }
    CHECK(levels == r.levels);
    CHECK_FALSE(input->seek_subimage(1, 0, spec));
    // OpenImageIO's pixels of a coarse level agree with ours.
    REQUIRE(input->seek_subimage(0, 3, spec));
    std::vector<float> pixels(static_cast<size_t>(spec.width) * static_cast<size_t>(spec.height) * 4);
    REQUIRE(input->read_image(0, 3, 0, 4, OIIO::TypeDesc::FLOAT, pixels.data()));
    const ImageRGBA level3 = AssembleLevel(*OpenExrPyramid(out), 3);
    CHECK(std::memcmp(pixels.data(), level3.Data(), pixels.size() * sizeof(float)) == 0);
}

TEST_CASE("the builder's memory does not grow with the input's height") {
    const std::string dir = FreshDir("pyr_memory");
    uint64_t bytes[2] = {0, 0};
    const int heights[2] = {2000, 16000};
    for (int i = 0; i < 2; ++i) {
        const std::string in = WriteInput(dir, "in.exr", 96, heights[i]);
        BuildOptions o;
        o.tileSize = 64;
        o.compression = "none";
        bytes[i] = BuildExrPyramid(in, dir + "/out.exr", o).peakBufferBytes;
    }
    CHECK(bytes[0] > 0);
    // Only the footprint tables grow (8 bytes per row and level); the bands and rows do not.
    CHECK(bytes[1] < bytes[0] + 4 * 16000 * sizeof(AxisFootprint));
    CHECK(bytes[1] < (uint64_t{4} << 20));
}

TEST_CASE("RowReader decodes every row exactly as ReadImage does") {
    for (const char* name : {"ldr/mars-spirit-husband-hill.png", "ldr/earth-xplanet.jpg", "hdri/forest.exr",
                             "openexr/StageEnvLatLong.exr", "openexr/KernerEnvLatLong.exr", "openexr/Desk.exr"}) {
        CAPTURE(name);
        const std::string path = test::SharedData(name);
        const LoadedImage whole = ReadImage(path);
        auto reader = OpenRowReader(path);
        REQUIRE(reader->Info().width == whole.pixels.Width());
        REQUIRE(reader->Info().height == whole.pixels.Height());
        CHECK(reader->Info().hasAlpha == whole.info.hasAlpha);
        size_t wrongRows = 0;
        for (int y = 0; y < whole.pixels.Height(); ++y) {
            const float* row = reader->NextRow();
            wrongRows += std::memcmp(row, whole.pixels.Row(y), sizeof(float) * 4 * static_cast<size_t>(whole.pixels.Width())) != 0;
        }
        CHECK(wrongRows == 0);
        CHECK(reader->SanitizedCount() == whole.sanitizedCount);
        CHECK_THROWS_AS(reader->NextRow(), UsageError);
    }
}

TEST_CASE("a pyramid built from an 8-bit image with straight alpha equals MipChain of ReadImage") {
    const std::string dir = FreshDir("pyr_png");
    const std::string in = test::SharedData("ldr/mars-spirit-husband-hill.png");
    BuildOptions o;
    o.halfFloat = false;
    o.compression = "zips";
    o.tileSize = 512;
    BuildExrPyramid(in, dir + "/mars.exr", o);
    const MipChain chain(ReadImage(in).pixels);
    const auto pyramid = OpenExrPyramid(dir + "/mars.exr");
    REQUIRE(pyramid->Info().LevelCount() == chain.LevelCount());
    for (int l = 0; l < chain.LevelCount(); l += 3) CHECK(Differences(AssembleLevel(*pyramid, l), chain.Level(l)) == 0);
}

TEST_CASE("build refuses to overwrite its input and rejects bad options before touching files") {
    const std::string dir = FreshDir("pyr_refuse");
    const std::string in = WriteInput(dir, "in.exr", 64, 32);
    const std::string before = FileBytes(in);
    CHECK_THROWS_AS(BuildExrPyramid(in, in), UsageError);
    fs::create_symlink(in, dir + "/link.exr");
    CHECK_THROWS_AS(BuildExrPyramid(in, dir + "/link.exr"), UsageError);
    BuildOptions o;
    o.compression = "lzw";
    CHECK_THROWS_AS(BuildExrPyramid(in, dir + "/out.exr", o), UsageError);
    o = {};
    o.tileSize = 8;
    CHECK_THROWS_AS(BuildExrPyramid(in, dir + "/out.exr", o), UsageError);
    o = {};
    o.mapping = InputMapping::Spherical(128, 64);  // the wrong size
    CHECK_THROWS_AS(BuildExrPyramid(in, dir + "/out.exr", o), UsageError);
    CHECK(FileBytes(in) == before);
    CHECK(FilesIn(dir) == std::vector<std::string>{"in.exr", "link.exr"});
}

TEST_CASE("a failed build leaves no file behind and an existing output untouched") {
    const std::string dir = FreshDir("pyr_fail");
    SUBCASE("the output folder does not exist") {
        const std::string in = WriteInput(dir, "in.exr", 64, 32);
        try {
            BuildExrPyramid(in, dir + "/missing/out.exr");
            FAIL("no error");
        } catch (const IoError& e) {
            CHECK(std::string(e.what()).find("missing/out.exr") != std::string::npos);
        }
        CHECK(FilesIn(dir) == std::vector<std::string>{"in.exr"});
    }
    SUBCASE("the input is missing or not an image") {
        CHECK_THROWS_AS(BuildExrPyramid(dir + "/nothing.exr", dir + "/out.exr"), IoError);
        std::ofstream(dir + "/junk.exr") << "not an image at all";
        CHECK_THROWS_AS(BuildExrPyramid(dir + "/junk.exr", dir + "/out.exr"), FormatError);
        CHECK(FilesIn(dir) == std::vector<std::string>{"junk.exr"});
    }
    SUBCASE("the input's pixels fail to decode halfway, after the output was started") {
        // A valid header and chunk table, with the compressed data of the last chunks garbled:
        // the failure comes while tiles are being written.
        const std::string in = WriteInput(dir, "in.exr", 200, 400);
        const std::string fixed = GarbleScanlineChunks(FileBytes(in), (400 + 15) / 16, 20);
        const std::string broken = dir + "/broken.exr";
        std::ofstream(broken, std::ios::binary) << fixed;
        fs::remove(in);
        std::ofstream(dir + "/out.exr") << "previous output";
        bool threw = false;
        try {
            BuildExrPyramid(broken, dir + "/out.exr");
        } catch (const Error& e) {
            threw = true;
            CHECK(std::string(e.what()).find("broken.exr") != std::string::npos);
        }
        CHECK(threw);
        CHECK(FileBytes(dir + "/out.exr") == "previous output");
        CHECK(FilesIn(dir) == std::vector<std::string>{"broken.exr", "out.exr"});
    }
}

TEST_CASE("softcam build writes a pyramid with the resolved mapping and follows D20's exit codes") {
    const std::string dir = FreshDir("pyr_cli");
    SUBCASE("an OpenEXR lat-long input keeps envmap latlong") {
        const std::string out = dir + "/stage.exr";
        const test::ProcessResult r =
            test::RunSoftcam({"build", test::SharedData("openexr/StageEnvLatLong.exr"), "-o", out, "--tile-size", "128"});
        CHECK(r.exitCode == 0);
        CAPTURE(r.output);
        const auto pyramid = OpenExrPyramid(out);
        CHECK(pyramid->Info().metadata.envmap == "latlong");
        CHECK(pyramid->Info().metadata.attributes.count("softcam:projection") == 0);
        CHECK(pyramid->Info().levelWidths == PyramidInfo::FloorChain(1000, 10));
        CHECK(pyramid->Info().tileWidth == 128);
        CHECK(!pyramid->Info().metadata.hasAlpha);
    }
    SUBCASE("an inferred spherical mapping is printed and recorded") {
        const std::string out = dir + "/forest.exr";
        const test::ProcessResult r = test::RunSoftcam({"build", test::SharedData("hdri/forest.exr"), "-o", out});
        CHECK(r.exitCode == 0);
        CHECK(r.output.find("inferring a full spherical panorama") != std::string::npos);
        const ImageInfo info = ProbeImage(out);
        CHECK(info.attributes.at("softcam:projection") == "spherical");
        CHECK(info.attributes.at("softcam:theta_min") == "-180");
        CHECK(info.attributes.at("softcam:phi_max") == "90");
        CHECK(info.attributes.at("softcam:exposure") == "0");
    }
    SUBCASE("explicit flags win and are recorded") {
        const std::string out = dir + "/planar.exr";
        const test::ProcessResult r =
            test::RunSoftcam({"build", test::SharedData("openexr/Desk.exr"), "-o", out, "--projection", "planar",
                              "--hfov", "70", "--colorspace", "p3", "--pose", "5,0,0", "--float", "--compression",
                              "piz", "-q"});
        CHECK(r.exitCode == 0);
        CHECK(r.output.empty());
        const ImageInfo info = ProbeImage(out);
        CHECK(info.attributes.at("softcam:projection") == "planar");
        CHECK(info.attributes.at("softcam:hfov") == "70");
        CHECK(info.attributes.at("softcam:pose") == "5,0,0");
        CHECK(info.pixelType == "float");
        REQUIRE(info.chromaticities);
        CHECK(info.chromaticities->Near(color::DisplayP3(), 1e-6));
    }
    SUBCASE("bad flags exit 2, data errors exit 1, and nothing is left behind") {
        const std::string in = WriteInput(dir, "in.exr", 64, 32);
        CHECK(test::RunSoftcam({"build", in, "-o", dir + "/o.exr", "--compression", "lzw"}).exitCode == 2);
        CHECK(test::RunSoftcam({"build", in, "-o", dir + "/o.exr", "--tile-size", "5"}).exitCode == 2);
        CHECK(test::RunSoftcam({"build", in, "-o", dir + "/o.png"}).exitCode == 2);
        CHECK(test::RunSoftcam({"build", in, "-o", dir + "/o.exr", "--half", "--float"}).exitCode == 2);
        CHECK(test::RunSoftcam({"build", in, "-o", in}).exitCode == 2);
        const test::ProcessResult dzi = test::RunSoftcam({"build", in, "-o", dir + "/o.exr", "--format", "dzi"});
        CHECK(dzi.exitCode == 2);
        CHECK(dzi.output.find("must end in .dzi") != std::string::npos);  // --format dzi wants NAME.dzi
        const test::ProcessResult missing = test::RunSoftcam({"build", dir + "/none.exr", "-o", dir + "/o.exr"});
        CHECK(missing.exitCode == 1);
        CHECK(missing.output.find("none.exr") != std::string::npos);
        CHECK(test::RunSoftcam({"build", "--help"}).exitCode == 0);
        CHECK(FilesIn(dir) == std::vector<std::string>{"in.exr"});
    }
}

}  // namespace softcam
