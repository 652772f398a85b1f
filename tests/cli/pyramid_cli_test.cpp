// End-to-end tests of pyramids through the CLI (issue 3): `softcam build` then `render` and
// `info`, and D19's temporary pyramid for plain images larger than the cache budget.
#include <doctest/doctest.h>

#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include "core/image_compare.h"
#include "core/image_io.h"
#include "tests/test_util.h"

using namespace softcam;
using test::RunSoftcam;

namespace {

std::string Forest() { return test::SharedData("hdri/forest.exr"); }
std::string Out(const std::string& name) { return test::TempDir() + "/" + name; }
using test::FileBytes;

/// The temporary pyramids (D19) under `dir`.
std::vector<std::string> TemporaryPyramids(const std::string& dir) {
    std::vector<std::string> found;
    for (const auto& e : std::filesystem::directory_iterator(dir)) {
        if (e.path().filename().string().rfind("softcam-pyramid-", 0) == 0) found.push_back(e.path().string());
    }
    return found;
}

/// Compares two PNGs in their stored code values (ReadImage decodes sRGB to linear light).
ImageComparison ComparePngs(const std::string& a, const std::string& b) {
    return CompareImages(EncodeSrgbForCompare(ReadImage(a).pixels), EncodeSrgbForCompare(ReadImage(b).pixels));
}

const std::vector<std::string> kViews = {
    "lens=perspective,fov=90,yaw=30",           // the forest view
    "lens=perspective,fov=20,yaw=175,pitch=10", // zoomed in across the 360-degree seam
    "lens=spherical,fov=360",                   // the whole panorama: coarse levels
    "lens=fisheye,fov=180,pitch=80",            // the pole
};

}  // namespace

TEST_CASE("A pyramid built with lossless compression renders as its source image within 1 LSB") {
    const std::string pyramid = Out("forest-pyramid.exr");
    test::ProcessResult r = RunSoftcam({"build", Forest(), "-o", pyramid, "--compression", "zip", "-q"});
    REQUIRE_MESSAGE(r.exitCode == 0, r.output);
    for (const std::string& view : kViews) {
        CAPTURE(view);
        const std::string a = Out("from-image.png"), b = Out("from-pyramid.png");
        r = RunSoftcam({"render", Forest(), "-o", a, "--view", view, "--size", "480x270", "-q"});
        REQUIRE_MESSAGE(r.exitCode == 0, r.output);
        r = RunSoftcam({"render", pyramid, "-o", b, "--view", view, "--size", "480x270", "-q"});
        REQUIRE_MESSAGE(r.exitCode == 0, r.output);
        // The pyramid needs no flags: its header carries the projection (no inference notice).
        CHECK(r.output.find("inferring") == std::string::npos);
        const ImageComparison c = ComparePngs(a, b);
        CHECK(c.coverageMismatchCount == 0);
        // Half rounding of the stored texels is the only difference.
        CHECK(MaxLsb(c.colorLsbHistogram) <= 1);
    }
}

TEST_CASE("A float pyramid renders bit-identically to its source image") {
    const std::string pyramid = Out("forest-float.exr");
    test::ProcessResult r = RunSoftcam({"build", Forest(), "-o", pyramid, "--float", "--tile-size", "64", "-q"});
    REQUIRE_MESSAGE(r.exitCode == 0, r.output);
    for (const std::string& view : kViews) {
        CAPTURE(view);
        const std::string a = Out("float-image.exr"), b = Out("float-pyramid.exr");
        REQUIRE(RunSoftcam({"render", Forest(), "-o", a, "--view", view, "--size", "320x180", "--float", "-q"})
                    .exitCode == 0);
        REQUIRE(RunSoftcam({"render", pyramid, "-o", b, "--view", view, "--size", "320x180", "--float", "-q"})
                    .exitCode == 0);
        CHECK(CompareImages(ReadImage(a).pixels, ReadImage(b).pixels).Identical());
    }
}

TEST_CASE("A plain image larger than --cache-mb renders through a temporary pyramid, identically (D19)") {
    const std::string tmp = Out("d19-tmp");
    std::filesystem::create_directories(tmp);
    const std::string a = Out("in-memory.png"), b = Out("through-temporary.png");
    const std::string view = "lens=perspective,fov=70,yaw=-120,pitch=-20";
    test::ProcessResult r = RunSoftcam({"render", Forest(), "-o", a, "--view", view, "--size", "400x300"});
    REQUIRE_MESSAGE(r.exitCode == 0, r.output);
    CHECK(r.output.find("temporary pyramid") == std::string::npos);
    // forest.exr decodes to 10.7 MiB of float RGBA mip chain: over a 4 MiB budget.
    r = test::RunProcess({"/usr/bin/env", "TMPDIR=" + tmp, SOFTCAM_EXE, "render", Forest(), "-o", b, "--view", view,
                          "--size", "400x300", "--cache-mb", "4"},
                         120);
    REQUIRE_MESSAGE(r.exitCode == 0, r.output);
    CHECK(r.output.find("temporary pyramid (D19)") != std::string::npos);
    CHECK(FileBytes(a) == FileBytes(b));
    // The temporary pyramid is gone when softcam exits.
    CHECK(TemporaryPyramids(tmp).empty());
}

TEST_CASE("softcam info reports a pyramid's levels, tiles and projection") {
    const std::string pyramid = Out("forest-info.exr");
    REQUIRE(RunSoftcam({"build", Forest(), "-o", pyramid, "--projection", "spherical", "--vfov", "120", "-q"})
                .exitCode == 0);
    test::ProcessResult r = RunSoftcam({"info", pyramid});
    REQUIRE_MESSAGE(r.exitCode == 0, r.output);
    CHECK(r.output.find("pyramid:        openexr, 11 levels of 256x256 tiles: 1024x512 512x256") != std::string::npos);
    CHECK(r.output.find("mapping:        spherical 1024x512") != std::string::npos);
    CHECK(r.output.find("latitude 60..-60") != std::string::npos);
    r = RunSoftcam({"info", pyramid, "--json", "--decode", "--level", "3"});
    REQUIRE_MESSAGE(r.exitCode == 0, r.output);
    CHECK(r.output.find("\"format\": \"openexr\"") != std::string::npos);
    CHECK(r.output.find("\"width\": 128") != std::string::npos);
    r = RunSoftcam({"info", pyramid, "--decode", "--level", "11"});
    CHECK(r.exitCode == 2);
    CHECK(r.output.find("levels 0 to 10") != std::string::npos);
    // A plain image says it is one, and what its projection was inferred from.
    r = RunSoftcam({"info", Forest()});
    REQUIRE(r.exitCode == 0);
    CHECK(r.output.find("pyramid:        none") != std::string::npos);
    CHECK(r.output.find("inferring a full spherical panorama") != std::string::npos);
}

TEST_CASE("A DZI made by vips dzsave renders as the image it was made from (tests/data/dzi)") {
    // The fixture is vips's pyramid of a 300x200 crop of earth-xplanet.jpg at (1000, 300); the
    // same crop, decoded by softcam, is the reference. Both are rendered as a planar input seen
    // through a perspective lens of the same field of view: one texel per pixel.
    const LoadedImage earth = ReadImage(test::SharedData("ldr/earth-xplanet.jpg"));
    ImageRGBA crop(300, 200);
    for (int y = 0; y < 200; ++y)
        for (int x = 0; x < 300; ++x)
            for (int c = 0; c < 4; ++c) crop.Pixel(x, y)[c] = earth.pixels.Pixel(1000 + x, 300 + y)[c];
    const std::string reference = Out("earth-crop.exr");
    ExrWriteOptions w;
    w.halfFloat = false;
    WriteExr(reference, crop, w);

    const std::string dzi = std::string(SOFTCAM_SOURCE_DIR) + "/tests/data/dzi/earth300x200.dzi";
    const std::vector<std::string> flags = {"--projection", "planar", "--hfov", "60", "--lens", "perspective",
                                            "--fov", "60", "--size", "300x200", "-q"};
    std::vector<std::string> a = {"render", dzi, "-o", Out("earth-dzi.png")};
    std::vector<std::string> b = {"render", reference, "-o", Out("earth-ref.png")};
    a.insert(a.end(), flags.begin(), flags.end());
    b.insert(b.end(), flags.begin(), flags.end());
    test::ProcessResult r = RunSoftcam(a);
    REQUIRE_MESSAGE(r.exitCode == 0, r.output);
    r = RunSoftcam(b);
    REQUIRE_MESSAGE(r.exitCode == 0, r.output);
    const ImageComparison c = ComparePngs(Out("earth-dzi.png"), Out("earth-ref.png"));
    CHECK(c.coverageMismatchCount == 0);
    CHECK(c.coveredBoth == 300 * 200);
    // JPEG quality 75 in the tiles is the only difference.
    CHECK(c.psnrDb > 30.0);
    CHECK(c.meanAbsDelta < 0.02);
    // And softcam info knows it for a DZI.
    r = RunSoftcam({"info", dzi});
    REQUIRE_MESSAGE(r.exitCode == 0, r.output);
    CHECK(r.output.find("pyramid:        dzi, 10 levels of 128x128 tiles: 300x200 150x100") != std::string::npos);
}

TEST_CASE("procedural:WxH renders as softcam pattern panorama's image of the same size where level 0 is sampled") {
    const std::string image = Out("panorama-2048.exr");
    REQUIRE(RunSoftcam({"pattern", "panorama", "--size", "2048x1024", "-o", image}).exitCode == 0);
    // Magnified views sample level 0 only, where the procedural pyramid is the pattern's image.
    for (const std::string view : {"lens=perspective,fov=20,yaw=40,pitch=25", "lens=perspective,fov=30,yaw=-100,pitch=-20"}) {
        CAPTURE(view);
        const std::string a = Out("procedural-a.exr"), b = Out("procedural-b.exr");
        test::ProcessResult r = RunSoftcam({"render", "procedural:2048x1024", "-o", a, "--view", view, "--size", "320x180",
                                            "--float", "-q"});
        REQUIRE_MESSAGE(r.exitCode == 0, r.output);
        REQUIRE(RunSoftcam({"render", image, "-o", b, "--view", view, "--size", "320x180", "--float", "-q"}).exitCode == 0);
        CHECK(CompareImages(ReadImage(a).pixels, ReadImage(b).pixels).Identical());
    }
    // A gigapixel and a 140-terapixel one render too; bad sizes are refused, naming the input.
    REQUIRE(RunSoftcam({"render", "procedural:65536x32768", "-o", Out("giga.png"), "--size", "160x90", "-q"}).exitCode == 0);
    REQUIRE(RunSoftcam({"render", "procedural:16777216x8388608", "-o", Out("tera.png"), "--size", "160x90", "--view",
                        "lens=perspective,fov=0.001,yaw=40,pitch=25", "-q"})
                .exitCode == 0);
    for (const std::string bad : {"procedural:", "procedural:0x10", "procedural:100", "procedural:16777217x10",
                                  "procedural:10x10x", "procedural:-5x10"}) {
        CAPTURE(bad);
        const test::ProcessResult r = RunSoftcam({"render", bad, "-o", Out("bad.png"), "-q"});
        CHECK(r.exitCode == 2);
        CHECK(r.output.find(bad + ": a procedural input is procedural:WIDTHxHEIGHT") != std::string::npos);
    }
}

TEST_CASE("build procedural:WxH streams the panorama's rows into a DZI: the same tiles as building the pattern's EXR") {
    const std::string dir = softcam::test::FreshDir("dzi-procedural");
    REQUIRE(softcam::test::RunSoftcam({"pattern", "panorama", "--size", "1024x512", "-o", dir + "/p.exr"}).exitCode == 0);
    REQUIRE(softcam::test::RunSoftcam({"build", dir + "/p.exr", "-o", dir + "/file.dzi", "-q"}).exitCode == 0);
    REQUIRE(softcam::test::RunSoftcam({"build", "procedural:1024x512", "-o", dir + "/rows.dzi", "-q"}).exitCode == 0);
    size_t tiles = 0;
    for (const auto& e : std::filesystem::recursive_directory_iterator(dir + "/file_files")) {
        if (!e.is_regular_file()) continue;
        const std::string relative = std::filesystem::relative(e.path(), dir + "/file_files").string();
        CHECK_MESSAGE(softcam::test::FileBytes(e.path().string()) == softcam::test::FileBytes(dir + "/rows_files/" + relative), relative);
        ++tiles;
    }
    CHECK(tiles > 10);
    const softcam::test::ProcessResult info = softcam::test::RunSoftcam({"info", dir + "/rows.dzi"});
    CHECK(info.output.find("spherical") != std::string::npos);
    // Only DZI: an EXR pyramid of a procedural input is refused before anything is written.
    const softcam::test::ProcessResult exr = softcam::test::RunSoftcam({"build", "procedural:1024x512", "-o", dir + "/p2.exr"});
    CHECK(exr.exitCode == 2);
    CHECK(exr.output.find("DZI pyramid only") != std::string::npos);
    CHECK(softcam::test::RunSoftcam({"build", "procedural:0x512", "-o", dir + "/bad.dzi"}).exitCode == 2);
}
