// Tests of OpenExrPyramid (core/exr_pyramid.h): OpenEXR's own multi-resolution files with both
// rounding modes (D5) and 64x64 tiles, single-level and grey files, D6 on tiles, damaged files
// (FormatError, never a crash), concurrent reads, and the IsTiledExr family.
#include "core/exr_pyramid.h"

#include <doctest/doctest.h>

#include <ImfChannelList.h>
#include <ImfFrameBuffer.h>
#include <ImfHeader.h>
#include <ImfTiledOutputFile.h>

#include <atomic>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <string>
#include <thread>
#include <vector>

#include "core/error.h"
#include "core/image_io.h"
#include "core/pyramid_builder.h"
#include "tests/test_util.h"

namespace softcam {
namespace {

namespace fs = std::filesystem;

using test::FreshDir;

using test::FileBytes;

ImageRGBA AssembleLevel(const TileSource& source, int level) {
    const PyramidInfo& info = source.Info();
    ImageRGBA img(info.Width(level), info.Height(level));
    for (int ty = 0; ty < info.TilesY(level); ++ty) {
        for (int tx = 0; tx < info.TilesX(level); ++tx) {
            const ImageRGBA tile = source.ReadTile({level, tx, ty});
            for (int y = 0; y < tile.Height(); ++y) {
                std::memcpy(img.Pixel(tx * info.tileWidth, ty * info.tileHeight + y), tile.Row(y),
                            sizeof(float) * 4 * static_cast<size_t>(tile.Width()));
            }
        }
    }
    return img;
}

bool SameImage(const ImageRGBA& a, const ImageRGBA& b) {
    return a.Width() == b.Width() && a.Height() == b.Height() &&
           std::memcmp(a.Data(), b.Data(), a.PixelCount() * 4 * sizeof(float)) == 0;
}

std::vector<int> CeilChain(int size, int levels) {
    std::vector<int> s;
    for (int l = 0; l < levels; ++l) s.push_back(std::max(1, (size + (1 << l) - 1) >> l));
    return s;
}

/// Writes a one-channel ("Y") float tiled file, one level, with a NaN, +Inf and -Inf.
std::string WriteGreyTiled(const std::string& path, int w, int h, int tile) {
    Imf::Header header(w, h);
    header.setTileDescription(Imf::TileDescription(static_cast<unsigned>(tile), static_cast<unsigned>(tile), Imf::ONE_LEVEL));
    header.channels().insert("Y", Imf::Channel(Imf::FLOAT));
    std::vector<float> y(static_cast<size_t>(w) * static_cast<size_t>(h));
    for (size_t i = 0; i < y.size(); ++i) y[i] = static_cast<float>(i % 97) * 0.125f;
    y[0] = std::numeric_limits<float>::quiet_NaN();
    y[1] = std::numeric_limits<float>::infinity();
    y[2] = -std::numeric_limits<float>::infinity();
    y[3] = 1e6f;
    Imf::TiledOutputFile out(path.c_str(), header);
    Imf::FrameBuffer fb;
    fb.insert("Y", Imf::Slice(Imf::FLOAT, reinterpret_cast<char*>(y.data()), sizeof(float),
                              sizeof(float) * static_cast<size_t>(w)));
    out.setFrameBuffer(fb);
    out.writeTiles(0, out.numXTiles() - 1, 0, out.numYTiles() - 1);
    return path;
}

}  // namespace

TEST_CASE("StageEnvLatLong.exr opens with OpenEXR's round-up levels and 64x64 tiles") {
    const std::string path = test::SharedData("openexr/StageEnvLatLong.exr");
    const auto pyramid = OpenExrPyramid(path);
    const PyramidInfo& info = pyramid->Info();
    CHECK(info.format == "openexr");
    CHECK(info.tileWidth == 64);
    CHECK(info.tileHeight == 64);
    REQUIRE(info.LevelCount() == 11);  // ceil(log2(1000)) + 1
    CHECK(info.levelWidths == CeilChain(1000, 11));
    CHECK(info.levelHeights == CeilChain(500, 11));
    CHECK(info.Width(4) == 63);  // rounded up, where the floor chain has 62
    CHECK(info.metadata.envmap == "latlong");
    CHECK(info.metadata.attributes.at("openexr:roundingmode") == "up");
    // Every level's tiles decode to what ReadImage reads of that level.
    for (int l = 0; l < info.LevelCount(); ++l) {
        CAPTURE(l);
        ReadOptions o;
        o.mipLevel = l;
        CHECK(SameImage(AssembleLevel(*pyramid, l), ReadImage(path, o).pixels));
    }
}

TEST_CASE("KernerEnvLatLong.exr opens with round-down levels and its alpha") {
    const std::string path = test::SharedData("openexr/KernerEnvLatLong.exr");
    const auto pyramid = OpenExrPyramid(path);
    const PyramidInfo& info = pyramid->Info();
    REQUIRE(info.LevelCount() == 11);
    CHECK(info.levelWidths == PyramidInfo::FloorChain(1024, 11));
    CHECK(info.levelHeights == PyramidInfo::FloorChain(512, 11));
    CHECK(info.tileWidth == 64);
    CHECK(info.metadata.hasAlpha);
    CHECK(info.metadata.attributes.at("openexr:roundingmode") == "down");
    for (int l = 0; l < info.LevelCount(); l += 2) {
        CAPTURE(l);
        ReadOptions o;
        o.mipLevel = l;
        CHECK(SameImage(AssembleLevel(*pyramid, l), ReadImage(path, o).pixels));
    }
    CHECK(IsTiledExr(path));
    CHECK(IsTiledMipmappedExr(path));
}

TEST_CASE("a single-level grey float tiled file opens as one level, sanitised (D6)") {
    const std::string dir = FreshDir("exrpyr_grey");
    const std::string path = WriteGreyTiled(dir + "/grey.exr", 150, 70, 64);
    CHECK(IsTiledExr(path));
    CHECK_FALSE(IsTiledMipmappedExr(path));
    const auto pyramid = OpenExrPyramid(path);
    const PyramidInfo& info = pyramid->Info();
    REQUIRE(info.LevelCount() == 1);
    CHECK(info.Width(0) == 150);
    CHECK(info.Height(0) == 70);
    CHECK(info.TilesX(0) == 3);
    CHECK(info.TilesY(0) == 2);
    const ImageRGBA corner = pyramid->ReadTile({0, 2, 1});
    CHECK(corner.Width() == 150 - 128);
    CHECK(corner.Height() == 70 - 64);
    const ImageRGBA first = pyramid->ReadTile({0, 0, 0});
    const float expected[4][3] = {{0, 0, 0}, {65504, 65504, 65504}, {-65504, -65504, -65504}, {65504, 65504, 65504}};
    for (int x = 0; x < 4; ++x) {
        for (int c = 0; c < 3; ++c) CHECK(first.Pixel(x, 0)[c] == expected[x][c]);
        CHECK(first.Pixel(x, 0)[3] == 1.0f);
    }
    CHECK(first.Pixel(5, 0)[1] == 0.625f);  // grey copied to G and B
    CHECK(first.Pixel(5, 0)[2] == 0.625f);
    CHECK(SameImage(AssembleLevel(*pyramid, 0), ReadImage(path).pixels));
}

TEST_CASE("tiles outside the pyramid, scanline files and other formats are refused") {
    const auto pyramid = OpenExrPyramid(test::SharedData("openexr/KernerEnvLatLong.exr"));
    CHECK_THROWS_AS(pyramid->ReadTile({11, 0, 0}), FormatError);
    CHECK_THROWS_AS(pyramid->ReadTile({0, 16, 0}), FormatError);
    CHECK_THROWS_AS(pyramid->ReadTile({0, 0, -1}), FormatError);
    CHECK_THROWS_AS(OpenExrPyramid(test::SharedData("hdri/forest.exr")), FormatError);
    CHECK_THROWS_AS(OpenExrPyramid(test::SharedData("ldr/earth-xplanet.jpg")), FormatError);
    CHECK_THROWS_AS(OpenExrPyramid(test::TempDir() + "/no-such-file.exr"), IoError);
    CHECK_FALSE(IsTiledExr(test::SharedData("hdri/forest.exr")));
    CHECK_FALSE(IsTiledMipmappedExr(test::SharedData("ldr/earth-xplanet.jpg")));
    try {
        OpenExrPyramid(test::SharedData("hdri/forest.exr"));
    } catch (const FormatError& e) {
        CHECK(std::string(e.what()).find("forest.exr") != std::string::npos);
    }
}

TEST_CASE("truncated and corrupted pyramids give FormatError and never crash") {
    const std::string dir = FreshDir("exrpyr_damaged");
    std::vector<std::string> sources = {test::SharedData("openexr/KernerEnvLatLong.exr")};
    {
        // One of ours too (RANDOM_Y, 256x256 tiles, zip).
        ImageRGBA img(700, 300);
        for (size_t i = 0; i < img.PixelCount() * 4; ++i) img.Data()[i] = static_cast<float>(i % 1013) / 1013.0f;
        WriteExr(dir + "/plain.exr", img);
        BuildExrPyramid(dir + "/plain.exr", dir + "/ours.exr");
        sources.push_back(dir + "/ours.exr");
    }
    for (const std::string& source : sources) {
        CAPTURE(source);
        const std::string bytes = FileBytes(source);
        int failures = 0, variants = 0;
        auto attempt = [&](const std::string& damaged) {
            const std::string path = dir + "/damaged.exr";
            std::ofstream(path, std::ios::binary | std::ios::trunc) << damaged;
            ++variants;
            try {
                const auto pyramid = OpenExrPyramid(path);
                const PyramidInfo& info = pyramid->Info();
                for (int l = 0; l < info.LevelCount(); ++l) AssembleLevel(*pyramid, l);
            } catch (const FormatError& e) {
                ++failures;
                CHECK(std::string(e.what()).find("damaged.exr") != std::string::npos);
            }
            // Any other exception type fails the test case; a crash fails the whole run.
        };
        for (const double fraction : {0.999, 0.9, 0.5, 0.1, 0.01}) {
            attempt(bytes.substr(0, static_cast<size_t>(static_cast<double>(bytes.size()) * fraction)));
        }
        CHECK(failures == variants);  // every truncation is detected
        // Garbage over part of the tile data (chunk headers may survive or not).
        for (const double at : {0.3, 0.6, 0.95}) {
            std::string damaged = bytes;
            const size_t from = static_cast<size_t>(static_cast<double>(bytes.size()) * at);
            for (size_t i = from; i < std::min(bytes.size(), from + 4096); ++i) damaged[i] = static_cast<char>(i * 131 + 7);
            attempt(damaged);
        }
    }
}

TEST_CASE("a tile whose compressed data is garbage names the file and the tile") {
    // Zip-compressed tiles: garbling the deflate stream of one tile, chunk header intact.
    const std::string path = test::SharedData("openexr/KernerEnvLatLong.exr");
    const std::string bytes = FileBytes(path);
    const auto good = OpenExrPyramid(path);
    int64_t tiles = 0;
    for (int l = 0; l < good->Info().LevelCount(); ++l) tiles += int64_t{good->Info().TilesX(l)} * good->Info().TilesY(l);
    // The offset table: `tiles` offsets right before the first tile.
    const size_t tableBytes = 8 * static_cast<size_t>(tiles);
    size_t table = 0;
    for (size_t p = 8; p + tableBytes <= bytes.size() && table == 0; ++p) {
        uint64_t first = 0;
        std::memcpy(&first, bytes.data() + p, 8);
        if (first == p + tableBytes) table = p;
    }
    REQUIRE(table != 0);
    uint64_t offset = 0;  // the first tile of the file: level 0, tile (0, 0) (INCREASING_Y)
    std::memcpy(&offset, bytes.data() + table, 8);
    int32_t header[5];
    std::memcpy(header, bytes.data() + offset, sizeof header);
    REQUIRE(header[0] == 0);
    REQUIRE(header[2] == 0);
    std::string damaged = bytes;
    for (int32_t i = 0; i < header[4]; ++i) damaged[offset + 20 + static_cast<size_t>(i)] = static_cast<char>(i * 53 + 1);
    const std::string out = FreshDir("exrpyr_tile") + "/bad-tile.exr";
    std::ofstream(out, std::ios::binary) << damaged;
    const auto pyramid = OpenExrPyramid(out);  // the structure is intact
    try {
        pyramid->ReadTile({0, header[0], header[1]});
        FAIL("the garbage tile decoded");
    } catch (const FormatError& e) {
        const std::string what = e.what();
        CHECK(what.find("bad-tile.exr") != std::string::npos);
        CHECK(what.find("tile (level 0, 0, 0)") != std::string::npos);
    }
    // Its neighbours still decode, also after the failure.
    CHECK(SameImage(pyramid->ReadTile({0, 1, 0}), good->ReadTile({0, 1, 0})));
}

TEST_CASE("concurrent ReadTile calls give the same tiles as sequential reads") {
    const auto pyramid = OpenExrPyramid(test::SharedData("openexr/KernerEnvLatLong.exr"));
    const PyramidInfo& info = pyramid->Info();
    std::vector<TileKey> keys;
    for (int l = 0; l < info.LevelCount(); ++l)
        for (int y = 0; y < info.TilesY(l); ++y)
            for (int x = 0; x < info.TilesX(l); ++x) keys.push_back({l, x, y});
    std::vector<ImageRGBA> sequential;
    for (const TileKey& k : keys) sequential.push_back(pyramid->ReadTile(k));
    std::vector<ImageRGBA> concurrent(keys.size());
    std::atomic<size_t> next{0};
    std::atomic<int> errors{0};
    std::vector<std::thread> threads;
    for (int t = 0; t < 6; ++t) {
        threads.emplace_back([&, t] {
            // Each thread walks the keys in its own order, twice, so reads of one tile overlap.
            for (int pass = 0; pass < 2; ++pass) {
                for (size_t i = next.fetch_add(1) % keys.size(), n = 0; n < keys.size(); ++n, i = (i + 7 + t) % keys.size()) {
                    try {
                        ImageRGBA tile = pyramid->ReadTile(keys[i]);
                        if (!SameImage(tile, sequential[i])) errors.fetch_add(1);
                        if (t == 0 && pass == 0) concurrent[i] = std::move(tile);
                    } catch (...) {
                        errors.fetch_add(1);
                    }
                }
            }
        });
    }
    for (std::thread& th : threads) th.join();
    CHECK(errors.load() == 0);
    for (size_t i = 0; i < keys.size(); ++i) CHECK(SameImage(concurrent[i], sequential[i]));
}

TEST_CASE("a maketx texture opens with its own tile size and rounding") {
    if (!fs::exists("/usr/bin/maketx")) {
        MESSAGE("maketx is not installed; skipped");
        return;
    }
    const std::string out = FreshDir("exrpyr_maketx") + "/city.tx.exr";
    const test::ProcessResult r = test::RunProcess(
        {"/usr/bin/maketx", test::SharedData("hdri/city.exr"), "-o", out, "--tile", "32", "32", "--filter", "box"}, 60);
    REQUIRE(r.exitCode == 0);
    const auto pyramid = OpenExrPyramid(out);
    const PyramidInfo& info = pyramid->Info();
    CHECK(info.tileWidth == 32);
    CHECK(info.LevelCount() == 11);
    CHECK(info.levelWidths == PyramidInfo::FloorChain(1024, 11));
    for (int l = 0; l < info.LevelCount(); l += 3) {
        ReadOptions o;
        o.mipLevel = l;
        CHECK(SameImage(AssembleLevel(*pyramid, l), ReadImage(out, o).pixels));
    }
}

}  // namespace softcam
