// Tests of the Deep Zoom writer and reader (core/dzi.h, issue 3, D5, D18, D22): the ceil chain,
// a lossless round trip (finest level exact, coarser levels = the area filter of the ceil chain,
// baked), the reader taking every texel from the tile that owns it, the sidecar, JPEG input
// decoded as ReadImage decodes it, thread-count independence (D1), a pyramid made by
// `vips dzsave` (tests/data/dzi), and hostile or damaged pyramids failing cleanly.
#include "core/dzi.h"

#include <doctest/doctest.h>

#include <OpenImageIO/imageio.h>
#include <half.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include "core/color.h"
#include "core/error.h"
#include "core/image_io.h"
#include "core/input_mapping.h"
#include "core/mip.h"
#include "tests/test_util.h"

namespace softcam {
namespace {

namespace fs = std::filesystem;

using test::FreshDir;

using test::FileBytes;

void WriteText(const std::string& path, const std::string& text) {
    std::ofstream out(path, std::ios::binary);
    out << text;
}

/// An 8-bit RGBA PNG with varied colour and alpha (some texels fully transparent).
std::string WriteRgbaPng(const std::string& path, int w, int h) {
    PngImage png;
    png.width = w;
    png.height = h;
    png.channels = 4;
    png.bits = 8;
    png.pixels.resize(static_cast<size_t>(w) * h * 4);
    for (int y = 0; y < h; ++y) {
        for (int x = 0; x < w; ++x) {
            uint16_t* p = &png.pixels[(static_cast<size_t>(y) * w + x) * 4];
            p[0] = static_cast<uint16_t>((x * 37 + y * 11) % 256);
            p[1] = static_cast<uint16_t>((x * x + 3 * y) % 256);
            p[2] = static_cast<uint16_t>((255 - x * 5 + y * y) & 255);
            p[3] = static_cast<uint16_t>((x + y) % 9 == 0 ? 0 : 64 + (x * 13 + y * 7) % 192);
        }
    }
    WritePng(path, png);
    return path;
}

/// The code values of a PNG or JPEG tile as stored (channels as in the file).
std::vector<uint8_t> TileCodes(const std::string& path, int* w, int* h, int* channels) {
    OIIO::ImageSpec config;
    config.attribute("oiio:UnassociatedAlpha", 1);  // the stored values, not premultiplied
    auto in = OIIO::ImageInput::open(path, &config);
    REQUIRE(in);
    const OIIO::ImageSpec& spec = in->spec();
    *w = spec.width;
    *h = spec.height;
    *channels = spec.nchannels;
    std::vector<uint8_t> codes(static_cast<size_t>(spec.width) * spec.height * spec.nchannels);
    REQUIRE(in->read_image(0, 0, 0, spec.nchannels, OIIO::TypeDesc::UINT8, codes.data()));
    return codes;
}

/// One level of a pyramid as one image, assembled from the tiles' owned texels.
ImageRGBA AssembleLevel(const TileSource& source, int level) {
    const PyramidInfo& info = source.Info();
    ImageRGBA out(info.Width(level), info.Height(level));
    for (int ty = 0; ty < info.TilesY(level); ++ty) {
        for (int tx = 0; tx < info.TilesX(level); ++tx) {
            const TileKey key{level, tx, ty};
            const ImageRGBA tile = source.ReadTile(key);
            REQUIRE(tile.Width() == info.TileWidthAt(key));
            REQUIRE(tile.Height() == info.TileHeightAt(key));
            for (int y = 0; y < tile.Height(); ++y) {
                std::copy(tile.Row(y), tile.Row(y) + 4 * static_cast<size_t>(tile.Width()),
                          out.Pixel(tx * info.tileWidth, ty * info.tileHeight + y));
            }
        }
    }
    return out;
}

/// The ceil-chain level below (D5, DZI): ceil(n / 2) texels, the area filter of core/mip.h.
ImageRGBA CeilDownsample(const ImageRGBA& in) {
    const int w = (in.Width() + 1) / 2, h = (in.Height() + 1) / 2;
    const std::vector<AxisFootprint> fx = AreaFootprints(in.Width(), w);
    const std::vector<AxisFootprint> fy = AreaFootprints(in.Height(), h);
    ImageRGBA out(w, h);
    for (int y = 0; y < h; ++y) {
        const float* rows[3] = {nullptr, nullptr, nullptr};
        for (int j = 0; j < fy[static_cast<size_t>(y)].count; ++j)
            rows[j] = in.Row(fy[static_cast<size_t>(y)].first + j);
        FilterRow(rows, fy[static_cast<size_t>(y)], fx, out.Row(y));
    }
    return out;
}

/// The D18 bake of one premultiplied texel to straight 8-bit sRGB RGBA.
std::array<int, 4> Bake(const float* p, double scale) {
    std::array<int, 4> code{0, 0, 0, 0};
    const double a = p[3];
    if (!(a > 0)) return code;
    for (int c = 0; c < 3; ++c) {
        const double v = std::clamp(static_cast<double>(p[c]) / a * scale, 0.0, 1.0);
        code[static_cast<size_t>(c)] = static_cast<int>(std::lround(color::SrgbEncode(v) * 255.0));
    }
    code[3] = static_cast<int>(std::lround(std::min(a, 1.0) * 255.0));
    return code;
}

}  // namespace

TEST_CASE("DZI levels follow the ceil chain: level N full size, each below ceil(n / 2), level 0 1x1 (D5)") {
    CHECK(DziLevelCount(300, 200) == 10);  // 2^9 = 512 >= 300
    CHECK(DziCeilChain(300, 10) == std::vector<int>{1, 2, 3, 5, 10, 19, 38, 75, 150, 300});
    CHECK(DziCeilChain(200, 10) == std::vector<int>{1, 1, 2, 4, 7, 13, 25, 50, 100, 200});
    CHECK(DziLevelCount(1, 1) == 1);
    CHECK(DziLevelCount(2, 1) == 2);
    CHECK(DziLevelCount(256, 256) == 9);
    CHECK(DziLevelCount(257, 3) == 10);
    CHECK(DziLevelCount(1 << 20, 7) == 21);
    CHECK(DziCeilChain(1, 1) == std::vector<int>{1});
    CHECK(DziCeilChain(5, 4) == std::vector<int>{1, 2, 3, 5});
}

TEST_CASE("DZI round trip with PNG tiles: lossless finest level, baked area-filtered coarser levels") {
    struct Case {
        int width, height, tile, overlap;
    };
    // Odd sizes; a last tile row and column lying wholly within the overlap of the one before
    // (33 = 2 x 16 + 1, overlap 3); overlap = tile size; one texel.
    for (const Case k : {Case{77, 45, 16, 2}, Case{34, 33, 16, 3}, Case{5, 70, 4, 4}, Case{1, 1, 254, 1}}) {
        INFO(k.width << "x" << k.height << ", tile " << k.tile << ", overlap " << k.overlap);
        const std::string dir = FreshDir("dzi-roundtrip");
        const std::string input = WriteRgbaPng(dir + "/in.png", k.width, k.height);
        DziBuildOptions o;
        o.format = "png";
        o.tileSize = k.tile;
        o.overlap = k.overlap;
        const DziBuildResult r = BuildDzi(input, dir + "/p.dzi", o);
        CHECK(r.width == k.width);
        CHECK(r.height == k.height);
        CHECK(r.levels == DziLevelCount(k.width, k.height));
        CHECK(r.channels == 4);
        CHECK(fs::is_regular_file(dir + "/p.dzi"));
        CHECK(fs::is_directory(dir + "/p_files/" + std::to_string(r.levels - 1)));
        CHECK(fs::is_regular_file(dir + "/p.softcam.json"));
        // Only the pyramid is left: no temporary folder.
        int entries = 0;
        for (const auto& e : fs::directory_iterator(dir)) entries += e.path().filename().string()[0] == '.' ? 100 : 1;
        CHECK(entries == 4);

        const auto source = OpenDzi(dir + "/p.dzi");
        const PyramidInfo& info = source->Info();
        CHECK(info.format == "dzi");
        CHECK(info.tileWidth == k.tile);
        REQUIRE(info.LevelCount() == r.levels);
        if (k.width == 77) {
            CHECK(info.levelWidths == std::vector<int>{77, 39, 20, 10, 5, 3, 2, 1});
            CHECK(info.levelHeights == std::vector<int>{45, 23, 12, 6, 3, 2, 1, 1});
        }
        CHECK(info.metadata.hasAlpha);

        // Level 0: exactly what ReadImage makes of the input.
        const LoadedImage in = ReadImage(input);
        ImageRGBA level = AssembleLevel(*source, 0);
        int differing = 0;
        for (int y = 0; y < k.height; ++y) {
            for (int x = 0; x < k.width; ++x) {
                for (int c = 0; c < 4; ++c) differing += level.Pixel(x, y)[c] != in.pixels.Pixel(x, y)[c];
            }
        }
        CHECK(differing == 0);

        // Coarser levels: the code values are the bake of the area filter over the unbaked level above.
        ImageRGBA reference = in.pixels.Clone();
        for (int l = 1; l < info.LevelCount(); ++l) {
            reference = CeilDownsample(reference);
            REQUIRE(reference.Width() == info.Width(l));
            REQUIRE(reference.Height() == info.Height(l));
            const int dziLevel = info.LevelCount() - 1 - l;
            int worst = 0;
            for (int ty = 0; ty < info.TilesY(l); ++ty) {
                for (int tx = 0; tx < info.TilesX(l); ++tx) {
                    int w = 0, h = 0, ch = 0;
                    const std::string tile = dir + "/p_files/" + std::to_string(dziLevel) + "/" + std::to_string(tx) +
                                             "_" + std::to_string(ty) + ".png";
                    const std::vector<uint8_t> codes = TileCodes(tile, &w, &h, &ch);
                    REQUIRE(ch == 4);
                    const int x0 = std::max(0, tx * k.tile - k.overlap), y0 = std::max(0, ty * k.tile - k.overlap);
                    CHECK(w == std::min(info.Width(l), (tx + 1) * k.tile + k.overlap) - x0);
                    CHECK(h == std::min(info.Height(l), (ty + 1) * k.tile + k.overlap) - y0);
                    for (int y = 0; y < h; ++y) {
                        for (int x = 0; x < w; ++x) {
                            const std::array<int, 4> want = Bake(reference.Pixel(x0 + x, y0 + y), 1.0);
                            for (int c = 0; c < 4; ++c) {
                                worst = std::max(worst,
                                                 std::abs(codes[(static_cast<size_t>(y) * w + x) * 4 + c] - want[c]));
                            }
                        }
                    }
                }
            }
            INFO("level " << l);
            CHECK(worst == 0);
        }
    }
}

TEST_CASE("DZI round trip with EXR tiles (the HDR layout): radiance kept, coarser levels the area filter in half") {
    struct Case {
        int width, height, tile, overlap;
    };
    for (const Case k : {Case{77, 45, 16, 2}, Case{64, 32, 16, 1}, Case{3, 1, 254, 0}}) {
        INFO(k.width << "x" << k.height << ", tile " << k.tile << ", overlap " << k.overlap);
        const std::string dir = FreshDir("dzi-exr");
        // HDR radiance well above 1 and a NaN (D6: 0 at load), in half so level 0 is exact.
        ImageRGBA pixels = test::Panorama(k.width, k.height);
        for (int y = 0; y < k.height; ++y)
            for (int x = 0; x < k.width; ++x) pixels.Pixel(x, y)[0] *= float(1 + (x * 7 + y) % 40) * 50.0f;
        pixels.Pixel(0, 0)[1] = std::nanf("");
        const std::string input = dir + "/in.exr";
        WriteExr(input, pixels);
        DziBuildOptions o;
        o.format = "exr";
        o.tileSize = k.tile;
        o.overlap = k.overlap;
        const DziBuildResult r = BuildDzi(input, dir + "/p.dzi", o);
        CHECK(r.channels == 4);
        const auto source = OpenDzi(dir + "/p.dzi");
        const PyramidInfo& info = source->Info();
        CHECK(info.metadata.pixelType == "half");
        CHECK_FALSE(info.metadata.srgbEncoded);
        CHECK(info.metadata.attributes.count("softcam:dzi_bake_exposure") == 0);
        const LoadedImage in = ReadImage(input);
        ImageRGBA reference = in.pixels.Clone();
        for (int l = 0; l < info.LevelCount(); ++l) {
            INFO("level " << l);
            if (l > 0) reference = CeilDownsample(reference);
            const ImageRGBA level = AssembleLevel(*source, l);
            REQUIRE(level.Width() == reference.Width());
            int differing = 0;
            for (int y = 0; y < level.Height(); ++y)
                for (int x = 0; x < level.Width(); ++x)
                    for (int c = 0; c < 4; ++c) {
                        const float want = float(Imath::half(reference.Pixel(x, y)[c]));
                        differing += level.Pixel(x, y)[c] != want;
                    }
            CHECK(differing == 0);
        }
    }
    const std::string dir = FreshDir("dzi-exr-options");
    const std::string input = dir + "/in.exr";
    WriteExr(input, test::Panorama(8, 4));
    DziBuildOptions o;
    o.format = "exr";
    o.exposure = 1;
    CHECK_THROWS_AS(BuildDzi(input, dir + "/p.dzi", o), UsageError);
    o.exposure = 0;
    o.white = 4.0;
    CHECK_THROWS_AS(BuildDzi(input, dir + "/p.dzi", o), UsageError);
}

TEST_CASE("An EXR-tile DZI refuses a tile that is not EXR or has the wrong size, naming it") {
    const std::string dir = FreshDir("dzi-exr-damaged");
    const std::string input = dir + "/in.exr";
    WriteExr(input, test::Panorama(40, 20));
    DziBuildOptions o;
    o.format = "exr";
    o.tileSize = 16;
    BuildDzi(input, dir + "/p.dzi", o);
    const int top = DziLevelCount(40, 20) - 1;
    const std::string tile = dir + "/p_files/" + std::to_string(top) + "/0_0.exr";
    WriteExr(tile, test::Panorama(9, 9));  // an EXR of the wrong size
    const auto source = OpenDzi(dir + "/p.dzi");
    try {
        source->ReadTile({0, 0, 0});
        FAIL("no error");
    } catch (const FormatError& e) {
        CHECK(std::string(e.what()).find("0_0.exr") != std::string::npos);
        CHECK(std::string(e.what()).find("expected 17x17") != std::string::npos);
    }
    // A PNG of the right size named .exr (written as .png: the writer picks the format by name).
    fs::copy_file(WriteRgbaPng(dir + "/wrong.png", 18, 17), dir + "/p_files/" + std::to_string(top) + "/1_0.exr",
                  fs::copy_options::overwrite_existing);
    CHECK_THROWS_AS(source->ReadTile({0, 1, 0}), FormatError);
    WriteText(dir + "/p_files/" + std::to_string(top) + "/2_0.exr", "garbage");
    CHECK_THROWS_AS(source->ReadTile({0, 2, 0}), FormatError);
}

TEST_CASE("The DZI reader takes every texel from the tile that owns it, never from a neighbour's overlap (D18)") {
    const std::string dir = FreshDir("dzi-overlap");
    const std::string input = WriteRgbaPng(dir + "/in.png", 40, 20);
    DziBuildOptions o;
    o.format = "png";
    o.tileSize = 16;
    o.overlap = 3;
    BuildDzi(input, dir + "/p.dzi", o);
    const auto source = OpenDzi(dir + "/p.dzi");
    const ImageRGBA before = AssembleLevel(*source, 0);

    // The writer repeats the neighbour's texels verbatim in the overlap (not averaged).
    const std::string tile10 = dir + "/p_files/6/1_0.png";
    int w = 0, h = 0, ch = 0;
    std::vector<uint8_t> right = TileCodes(tile10, &w, &h, &ch);
    REQUIRE(w == 16 + 2 * 3);
    REQUIRE(h == 16 + 3);
    int w0 = 0, h0 = 0, ch0 = 0;
    const std::vector<uint8_t> left = TileCodes(dir + "/p_files/6/0_0.png", &w0, &h0, &ch0);
    REQUIRE(w0 == 16 + 3);
    int mismatches = 0;
    for (int y = 0; y < h; ++y) {
        for (int x = 0; x < 6; ++x) {  // tile 1's columns 0..5 are level columns 13..18
            for (int c = 0; c < 4; ++c) {
                mismatches += right[(static_cast<size_t>(y) * w + x) * 4 + c] !=
                              left[(static_cast<size_t>(y) * w0 + 13 + x) * 4 + c];
            }
        }
    }
    CHECK(mismatches == 0);

    // Poison tile 1's overlap with what a lossy coder might have made of it: the reader must not care.
    for (int y = 0; y < h; ++y) {
        for (int x = 0; x < 3; ++x) {
            uint8_t* p = &right[(static_cast<size_t>(y) * w + x) * 4];
            p[0] = 255, p[1] = 0, p[2] = 255, p[3] = 255;
        }
        for (int x = w - 3; x < w; ++x) {
            uint8_t* p = &right[(static_cast<size_t>(y) * w + x) * 4];
            p[0] = 0, p[1] = 255, p[2] = 0, p[3] = 17;
        }
    }
    for (int x = 0; x < w; ++x) {
        uint8_t* p = &right[(static_cast<size_t>(h - 1) * w + x) * 4];
        p[0] = 1, p[1] = 2, p[2] = 3, p[3] = 4;
    }
    {
        auto out = OIIO::ImageOutput::create(tile10);
        OIIO::ImageSpec spec(w, h, 4, OIIO::TypeDesc::UINT8);
        spec.attribute("oiio:UnassociatedAlpha", 1);
        REQUIRE(out->open(tile10, spec));
        REQUIRE(out->write_image(OIIO::TypeDesc::UINT8, right.data()));
        REQUIRE(out->close());
    }
    const ImageRGBA after = AssembleLevel(*OpenDzi(dir + "/p.dzi"), 0);
    int changed = 0;
    for (int y = 0; y < 20; ++y) {
        for (int x = 0; x < 40; ++x) {
            for (int c = 0; c < 4; ++c) changed += before.Pixel(x, y)[c] != after.Pixel(x, y)[c];
        }
    }
    CHECK(changed == 0);
}

TEST_CASE("The DZI sidecar carries the projection, pose and colour space, HDR input is baked with the exposure (D18)") {
    const std::string dir = FreshDir("dzi-sidecar");
    SUBCASE("explicit mapping and chromaticities") {
        DziBuildOptions o;
        o.format = "png";
        o.mapping = InputMapping::Cylindrical(1024, 512, -2.0, 2.5, 0.6, -0.4);
        o.pose = "10,-5,2";
        o.chromaticities = color::DisplayP3();
        o.exposure = -3;
        const DziBuildResult r = BuildDzi(test::SharedData("hdri/forest.exr"), dir + "/f.dzi", o);
        CHECK(r.channels == 3);
        const auto source = OpenDzi(dir + "/f_files");  // the folder opens too
        const ImageInfo& m = source->Info().metadata;
        CHECK(m.attributes.at("softcam:projection") == "cylindrical");
        CHECK(std::stod(m.attributes.at("softcam:theta_min")) == doctest::Approx(-2.0 * 180 / M_PI).epsilon(1e-9));
        CHECK(std::stod(m.attributes.at("softcam:theta_max")) == doctest::Approx(2.5 * 180 / M_PI).epsilon(1e-9));
        CHECK(std::stod(m.attributes.at("softcam:phi_max")) == doctest::Approx(0.6 * 180 / M_PI).epsilon(1e-9));
        CHECK(m.attributes.at("softcam:pose") == "10,-5,2");
        CHECK(m.attributes.at("softcam:colorspace") == "p3");
        CHECK(m.attributes.at("softcam:dzi_bake_exposure") == "-3");
        REQUIRE(m.chromaticities.has_value());
        CHECK(m.chromaticities->Near(color::DisplayP3(), 1e-12));
        CHECK(m.envmap.empty());

        // The finest level holds the input x 2^-3, clipped and sRGB-encoded.
        const LoadedImage in = ReadImage(test::SharedData("hdri/forest.exr"));
        const ImageRGBA tile = source->ReadTile({0, 1, 1});
        int worst = 0;
        for (int y = 0; y < tile.Height(); ++y) {
            for (int x = 0; x < tile.Width(); ++x) {
                const std::array<int, 4> want = Bake(in.pixels.Pixel(254 + x, 254 + y), 0.125);
                for (int c = 0; c < 3; ++c) {
                    const double got = color::SrgbEncode(tile.Pixel(x, y)[c]) * 255.0;
                    worst =
                        std::max(worst, std::abs(static_cast<int>(std::lround(got)) - want[static_cast<size_t>(c)]));
                }
            }
        }
        CHECK(worst == 0);
    }
    SUBCASE("the input's OpenEXR lat-long mapping and custom chromaticities") {
        DziBuildOptions o;
        o.format = "jpeg";
        o.white = 4.0;
        o.chromaticities = color::Chromaticities{0.7, 0.3, 0.2, 0.7, 0.15, 0.05, 0.3127, 0.329};
        BuildDzi(test::SharedData("openexr/StageEnvLatLong.exr"), dir + "/s.dzi", o);
        const auto source = OpenDzi(dir);  // the one .dzi in the folder
        const ImageInfo& m = source->Info().metadata;
        CHECK(m.envmap == "latlong");
        CHECK(m.attributes.count("softcam:projection") == 0);
        CHECK(m.attributes.at("softcam:colorspace") == "custom");
        REQUIRE(m.chromaticities.has_value());
        CHECK(m.chromaticities->redX == 0.7);
        CHECK(m.chromaticities->whiteY == 0.329);
        CHECK(m.attributes.at("softcam:dzi_bake_exposure") == "-2");
        CHECK(source->Info().Width() == 1000);
        CHECK(source->Info().LevelCount() == 11);
    }
}

TEST_CASE("DZI from JPEG input: the finest level holds ReadImage's decoding, any thread count gives the same files (D1)") {
    const std::string dir = FreshDir("dzi-jpeg");
    const std::string input = test::SharedData("ldr/earth-xplanet.jpg");
    DziBuildOptions o;
    o.format = "png";
    o.tileSize = 510;
    const auto r = BuildDzi(input, dir + "/e.dzi", o);
    CHECK(r.levels == 12);
    const ImageRGBA level = AssembleLevel(*OpenDzi(dir + "/e.dzi"), 0);
    const LoadedImage in = ReadImage(input);
    int differing = 0;
    for (int y = 0; y < 1024; ++y) {
        for (int x = 0; x < 2048; ++x) {
            for (int c = 0; c < 4; ++c) differing += level.Pixel(x, y)[c] != in.pixels.Pixel(x, y)[c];
        }
    }
    CHECK(differing == 0);

    // JPEG tiles, one thread and three: identical bytes.
    DziBuildOptions j;
    j.tileSize = 126;
    j.jpegQuality = 90;
    j.threads = 1;
    BuildDzi(input, dir + "/one.dzi", j);
    j.threads = 3;
    BuildDzi(input, dir + "/three.dzi", j);
    int files = 0, different = 0;
    for (const auto& e : fs::recursive_directory_iterator(dir + "/one_files")) {
        if (!e.is_regular_file()) continue;
        ++files;
        const fs::path other = fs::path(dir) / "three_files" / fs::relative(e.path(), dir + "/one_files");
        different += FileBytes(e.path().string()) != FileBytes(other.string());
    }
    CHECK(files == 17 * 9 + 9 * 5 + 5 * 3 + 3 * 2 + 2 + 7);
    CHECK(different == 0);
    CHECK(FileBytes(dir + "/one.dzi") == FileBytes(dir + "/three.dzi"));
    const auto jpeg = OpenDzi(dir + "/one.dzi");
    const ImageRGBA t = jpeg->ReadTile({0, 16, 8});
    CHECK(t.Width() == 2048 - 16 * 126);
    CHECK(t.Height() == 1024 - 8 * 126);
}

TEST_CASE("A DZI made by vips dzsave opens and reads (tests/data/dzi)") {
    const std::string path = std::string(SOFTCAM_SOURCE_DIR) + "/tests/data/dzi/earth300x200.dzi";
    const auto source = OpenDzi(path);
    const PyramidInfo& info = source->Info();
    CHECK(info.tileWidth == 128);
    CHECK(info.metadata.attributes.at("dzi:overlap") == "1");
    CHECK(info.metadata.attributes.at("dzi:format") == "jpg");
    REQUIRE(info.LevelCount() == 10);
    CHECK(info.levelWidths == std::vector<int>{300, 150, 75, 38, 19, 10, 5, 3, 2, 1});
    CHECK(info.levelHeights == std::vector<int>{200, 100, 50, 25, 13, 7, 4, 2, 1, 1});
    CHECK(info.TilesX(0) == 3);
    CHECK(info.TilesY(0) == 2);
    for (int l = 0; l < info.LevelCount(); ++l) AssembleLevel(*source, l);  // every tile reads

    // The finest level is the crop of earth-xplanet.jpg it was made from, within JPEG's error,
    // and aligned: one texel off is clearly worse.
    const ImageRGBA level = AssembleLevel(*source, 0);
    const LoadedImage earth = ReadImage(test::SharedData("ldr/earth-xplanet.jpg"));
    auto meanError = [&](int dx, int dy) {
        double sum = 0;
        for (int y = 0; y < 200; ++y) {
            for (int x = 0; x < 300; ++x) {
                for (int c = 0; c < 3; ++c) {
                    sum += std::fabs(color::SrgbEncode(level.Pixel(x, y)[c]) -
                                     color::SrgbEncode(earth.pixels.Pixel(1000 + x + dx, 300 + y + dy)[c]));
                }
            }
        }
        return sum / (300 * 200 * 3);
    };
    const double aligned = meanError(0, 0);
    CHECK(aligned < 6.0 / 255);
    CHECK(aligned * 1.5 < meanError(1, 0));
    CHECK(aligned * 1.5 < meanError(0, 1));
    CHECK(std::all_of(level.Data(), level.Data() + 4 * level.PixelCount(), [](float v) { return v >= 0 && v <= 1; }));

    // Owned texels only: tile (1, 1) starts at level texel (128, 128), its file at (127, 127).
    const LoadedImage file =
        ReadImage(std::string(SOFTCAM_SOURCE_DIR) + "/tests/data/dzi/earth300x200_files/9/1_1.jpg");
    CHECK(file.pixels.Width() == 130);
    CHECK(file.pixels.Height() == 73);
    const ImageRGBA tile = source->ReadTile({0, 1, 1});
    CHECK(tile.Width() == 128);
    CHECK(tile.Height() == 72);
    CHECK(std::equal(tile.Row(0), tile.Row(0) + 4 * 128, file.pixels.Pixel(1, 1)));
    CHECK(IsDzi(path));
    CHECK(IsDzi(std::string(SOFTCAM_SOURCE_DIR) + "/tests/data/dzi/earth300x200_files"));
    CHECK(IsDzi("new.DZI"));
    CHECK_FALSE(IsDzi(test::SharedData("ldr/earth-xplanet.jpg")));
}

TEST_CASE("Hostile .dzi files are refused with a FormatError naming the file") {
    const std::string dir = FreshDir("dzi-hostile");
    fs::create_directories(dir + "/h_files/0");
    const std::string path = dir + "/h.dzi";
    const std::string ns = "xmlns=\"http://schemas.microsoft.com/deepzoom/2008\"";
    auto image = [&](const std::string& attributes, const std::string& body) {
        return "<?xml version=\"1.0\"?>\n<Image " + attributes + " " + ns + ">" + body + "</Image>\n";
    };
    const std::string goodImage = "TileSize=\"254\" Overlap=\"1\" Format=\"png\"";
    const std::string goodSize = "<Size Width=\"300\" Height=\"200\"/>";
    WriteText(path, image(goodImage, goodSize));
    CHECK(OpenDzi(path)->Info().Width() == 300);  // the baseline is fine

    const std::vector<std::string> cases = {
        "",
        "not xml at all",
        "\x89PNG\r\n\x1a\n",
        "<?xml version=\"1.0\"?><!DOCTYPE Image [<!ENTITY x \"254\">]><Image TileSize=\"&x;\"/>",
        "<Image " + goodImage + " " + ns + ">" + goodSize,  // unterminated
        "<Picture " + goodImage + ">" + goodSize + "</Picture>",
        image(goodImage, ""),
        image(goodImage, goodSize + goodSize),
        image(goodImage, "<Size Width=\"300\"/>"),
        image(goodImage, "<Size Width=\"99999999999\" Height=\"200\"/>"),
        image(goodImage, "<Size Width=\"4294967297\" Height=\"200\"/>"),
        image(goodImage, "<Size Width=\"-300\" Height=\"200\"/>"),
        image(goodImage, "<Size Width=\"0\" Height=\"200\"/>"),
        image(goodImage, "<Size Width=\"3e2\" Height=\"200\"/>"),
        image(goodImage, "<Size Width=\"300\" Height=\"200\" Width=\"1\"/>"),
        image("TileSize=\"0\" Overlap=\"1\" Format=\"png\"", goodSize),
        image("TileSize=\"100000\" Overlap=\"1\" Format=\"png\"", goodSize),
        image("TileSize=\"254\" Overlap=\"300\" Format=\"png\"", goodSize),
        image("TileSize=\"254\" Overlap=\"1\" Format=\"gif\"", goodSize),
        image("TileSize=\"254\" Overlap=\"1\" Format=\"../../etc/passwd\"", goodSize),
        image("TileSize=\"254\" Overlap=\"1\"", goodSize),
        image(goodImage, "<DisplayRects/>" + goodSize),
        image(goodImage, goodSize + "<Extra/>"),
        image(goodImage, goodSize + "text"),
        image(goodImage, goodSize) + "<Image/>",
        image(goodImage, "<Size Width=\"300\" Height=\"200\">x</Size>"),
        image("TileSize=254 Overlap=\"1\" Format=\"png\"", goodSize),
        "<Image TileSize=\"254\" Overlap=\"1\" Format=\"png\" xmlns=\"http://example.com/\">" + goodSize + "</Image>",
        image(goodImage, "<!-- unterminated comment" + goodSize),
        image(goodImage, "<Size Width=\"300\" Height=\"200\"/" + std::string(1000, ' ')),
        std::string(70000, ' ') + image(goodImage, goodSize),  // too large for a .dzi
    };
    for (size_t i = 0; i < cases.size(); ++i) {
        INFO("case " << i << ": " << cases[i].substr(0, 120));
        WriteText(path, cases[i]);
        try {
            OpenDzi(path);
            FAIL("accepted");
        } catch (const FormatError& e) {
            CHECK(std::string(e.what()).find(path) != std::string::npos);
        }
    }
    // A .dzi without its tile folder, a missing .dzi, a folder with no or two .dzi files.
    WriteText(dir + "/lonely.dzi", image(goodImage, goodSize));
    CHECK_THROWS_AS(OpenDzi(dir + "/lonely.dzi"), IoError);
    CHECK_THROWS_AS(OpenDzi(dir + "/none.dzi"), IoError);
    CHECK_THROWS_AS(OpenDzi(dir), FormatError);  // h.dzi and lonely.dzi
    CHECK_THROWS_AS(OpenDzi(FreshDir("dzi-empty")), FormatError);
    // A hostile sidecar.
    WriteText(path, image(goodImage, goodSize));
    for (const std::string& json : {std::string("{"), std::string("[1,2]"), std::string("{\"attributes\": [1]}"),
                                    std::string("{\"attributes\": {\"softcam:colorspace\": \"nonsense\"}}"),
                                    std::string("{\"attributes\": {\"envmap\": \"cube\"}}"),
                                    std::string("{\"attributes\": {\"softcam:colorspace\": \"custom\", "
                                                "\"softcam:chromaticities\": \"1,2,3\"}}"),
                                    std::string(2 << 20, '[')}) {
        WriteText(dir + "/h.softcam.json", json);
        CHECK_THROWS_AS(OpenDzi(path), FormatError);
    }
}

TEST_CASE("Missing, truncated, corrupt or wrong-sized DZI tiles fail that tile with an error naming it") {
    const std::string dir = FreshDir("dzi-damaged");
    DziBuildOptions o;
    o.tileSize = 64;
    BuildDzi(test::SharedData("ldr/earth-xplanet.jpg"), dir + "/e.dzi", o);
    const auto source = OpenDzi(dir + "/e.dzi");
    const std::string tiles = dir + "/e_files/11/";
    CHECK(source->ReadTile({0, 3, 2}).Width() == 64);

    fs::remove(tiles + "3_2.jpeg");
    CHECK_THROWS_AS(source->ReadTile({0, 3, 2}), IoError);

    const std::string whole = FileBytes(tiles + "4_2.jpeg");
    auto expectFormatError = [&](const std::string& bytes, const std::string& what) {
        INFO(what);
        WriteText(tiles + "4_2.jpeg", bytes);
        try {
            source->ReadTile({0, 4, 2});
            FAIL("accepted");
        } catch (const FormatError& e) {
            CHECK(std::string(e.what()).find("4_2.jpeg") != std::string::npos);
        } catch (const IoError& e) {
            CHECK(std::string(e.what()).find("4_2.jpeg") != std::string::npos);
        }
    };
    expectFormatError(whole.substr(0, whole.size() / 2), "truncated");
    expectFormatError(whole.substr(0, 20), "truncated header");
    expectFormatError("", "empty");
    expectFormatError(FileBytes(tiles + "5_2.jpeg").substr(0, 600) + std::string(4000, '\x55'), "corrupt entropy data");
    expectFormatError(FileBytes(dir + "/e_files/10/0_0.jpeg"), "wrong size");
    {
        PngImage png;
        png.width = png.height = 66;
        png.channels = 3;
        png.pixels.assign(66 * 66 * 3, 7);
        WritePng(dir + "/wrong.png", png);
    }
    expectFormatError(FileBytes(dir + "/wrong.png"), "a PNG where JPEG tiles are declared");
    CHECK_THROWS_AS(source->ReadTile({0, 99, 0}), FormatError);
    CHECK_THROWS_AS(source->ReadTile({12, 0, 0}), FormatError);
    // The other tiles still read.
    CHECK(source->ReadTile({0, 5, 2}).Width() == 64);

    // PNG tiles: truncated.
    DziBuildOptions p;
    p.format = "png";
    p.tileSize = 64;
    BuildDzi(test::SharedData("ldr/mars-spirit-husband-hill.png"), dir + "/m.dzi", p);
    const auto png = OpenDzi(dir + "/m.dzi");
    CHECK(png->ReadTile({0, 4, 2}).Width() == 64);
    const std::string tile = dir + "/m_files/11/4_2.png";
    const std::string bytes = FileBytes(tile);
    WriteText(tile, bytes.substr(0, bytes.size() * 2 / 3));
    try {
        png->ReadTile({0, 4, 2});
        FAIL("accepted");
    } catch (const Error& e) {
        CHECK(std::string(e.what()).find("4_2.png") != std::string::npos);
    }
}

TEST_CASE("BuildDzi refuses bad options and names, never overwrites its input, and leaves nothing on failure") {
    const std::string dir = FreshDir("dzi-refuse");
    const std::string input = test::SharedData("ldr/earth-xplanet.jpg");
    DziBuildOptions o;
    CHECK_THROWS_AS(BuildDzi(input, dir + "/x.png", o), UsageError);
    CHECK_THROWS_AS(BuildDzi(input, dir + "/.dzi", o), UsageError);
    auto with = [&](auto change) {
        DziBuildOptions bad;
        change(bad);
        return bad;
    };
    CHECK_THROWS_AS(BuildDzi(input, dir + "/x.dzi", with([](auto& b) { b.tileSize = 0; })), UsageError);
    CHECK_THROWS_AS(BuildDzi(input, dir + "/x.dzi", with([](auto& b) { b.overlap = -1; })), UsageError);
    CHECK_THROWS_AS(BuildDzi(input, dir + "/x.dzi", with([](auto& b) { b.format = "gif"; })), UsageError);
    CHECK_THROWS_AS(BuildDzi(input, dir + "/x.dzi", with([](auto& b) { b.jpegQuality = 0; })), UsageError);
    CHECK_THROWS_AS(BuildDzi(input, dir + "/x.dzi", with([](auto& b) { b.white = -1.0; })), UsageError);
    CHECK_THROWS_AS(BuildDzi(input, dir + "/x.dzi", with([](auto& b) { b.exposure = NAN; })), UsageError);
    CHECK_THROWS_AS(BuildDzi(dir + "/missing.jpg", dir + "/x.dzi", o), IoError);
    CHECK_THROWS_AS(
        BuildDzi(test::SharedData("damaged/" +
                                  fs::directory_iterator(test::SharedData("damaged"))->path().filename().string()),
                 dir + "/x.dzi", o),
        Error);
    // A truncated JPEG input fails mid-build and leaves nothing behind.
    const std::string whole = FileBytes(input);
    WriteText(dir + "/cut.jpg", whole.substr(0, whole.size() / 2));
    CHECK_THROWS_AS(BuildDzi(dir + "/cut.jpg", dir + "/x.dzi", o), FormatError);
    // An existing folder that is not a pyramid is not replaced.
    fs::create_directories(dir + "/y_files");
    WriteText(dir + "/y_files/precious.txt", "keep");
    CHECK_THROWS_AS(BuildDzi(input, dir + "/y.dzi", o), IoError);
    CHECK(FileBytes(dir + "/y_files/precious.txt") == "keep");
    std::vector<std::string> left;
    for (const auto& e : fs::directory_iterator(dir)) left.push_back(e.path().filename().string());
    std::sort(left.begin(), left.end());
    CHECK(left == std::vector<std::string>{"cut.jpg", "y_files"});

    // A pyramid is replaced whole by a rebuild with other settings.
    BuildDzi(input, dir + "/z.dzi", with([](auto& b) { b.tileSize = 500; }));
    BuildDzi(input, dir + "/z.dzi", with([](auto& b) { b.tileSize = 1000; }));
    CHECK(OpenDzi(dir + "/z.dzi")->Info().tileWidth == 1000);
    CHECK_FALSE(fs::exists(dir + "/z_files/11/4_0.jpeg"));
    CHECK(fs::exists(dir + "/z_files/11/2_1.jpeg"));
}

}  // namespace softcam
