// End-to-end tests of the softcam executable: flags, exit codes (D20), outputs.
#include <doctest/doctest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>

#include "core/image_compare.h"
#include "core/image_io.h"
#include "core/math.h"
#include "core/mip.h"
#include "raster/exact_renderer.h"
#include "tests/test_util.h"

using namespace softcam;
using test::RunSoftcam;

namespace {
std::string Forest() { return test::SharedData("hdri/forest.exr"); }
std::string Out(const std::string& name) { return test::TempDir() + "/" + name; }
using test::FileBytes;
bool Exists(const std::string& path) { return std::filesystem::exists(path); }
}  // namespace

TEST_CASE("softcam --help and render --help exit 0 and document the subcommands and --fov") {
    test::ProcessResult r = RunSoftcam({"--help"});
    CHECK(r.exitCode == 0);
    CHECK(r.output.find("render") != std::string::npos);
    CHECK(r.output.find("compare") != std::string::npos);
    r = RunSoftcam({"render", "--help"});
    CHECK(r.exitCode == 0);
    CHECK(r.output.find("Hugin") != std::string::npos);
    CHECK(r.output.find("--view") != std::string::npos);
    CHECK(r.output.find("--projection") != std::string::npos);
}

TEST_CASE("softcam version prints the dependency versions and the SIMD targets, best first") {
    const test::ProcessResult r = RunSoftcam({"version"});
    CHECK(r.exitCode == 0);
    CHECK(r.output.find("OpenImageIO") != std::string::npos);
    CHECK(r.output.find("Highway 1.0.3") != std::string::npos);
    const size_t simd = r.output.find("simd: ");
    REQUIRE(simd != std::string::npos);
    // The 1-lane fallback is HWY_SCALAR with g++ 12 and HWY_EMU128 with clang 14 (RASTER_RULES 0).
    CHECK((r.output.find("SCALAR", simd) != std::string::npos || r.output.find("EMU128", simd) != std::string::npos));
}

TEST_CASE("Bad flags and values exit 2 and write nothing (D20)") {
    const std::string out = Out("never.png");
    for (const std::vector<std::string>& args : std::vector<std::vector<std::string>>{
             {"render", Forest(), "-o", out, "--bogus"},
             {"render", Forest(), "-o", out, "--size", "0x5"},
             {"render", Forest(), "-o", out, "--size", "12"},
             {"render", Forest(), "-o", out, "--fov", "abc"},
             {"render", Forest(), "-o", out, "--lens", "perspective", "--fov", "179"},
             {"render", Forest(), "-o", out, "--lens", "toric"},
             {"render", Forest(), "-o", out, "--view", "lens=auto,zoom=2"},
             {"render", Forest(), "-o", out, "--pose", "1;2;3"},
             {"render", Forest(), "-o", Out("never.jpg")},
             {"render", Forest(), "-o", out, "--projection", "planar", "--theta-min", "-10", "--theta-max", "10"},
             {"render", Forest(), "-o", out, "--hfov", "90", "--theta-min", "-45", "--theta-max", "45"},
             {"render", Forest(), "-o", out, "--pose", "1,2"},
             {"render", Forest()},
             {"render", Forest(), "-o", out, "--renderer", "gpu"},
             {"render", Forest(), "-o", out, "--tile-size", "7"},
             {"render", Forest(), "-o", out, "--size", "40000x20"},
             {"render", Forest(), "-o", out, "--tile-size", "0"},
             {"render", Forest(), "-o", out, "--simd-target", "NEON"},
             {"render", Forest(), "-o", out, "--debug", "normals"},
             {"render", Forest(), "-o", out, "--renderer", "exact", "--debug", "uv"},
             {"bench", Forest(), "--frames", "0"},
             {"bench", Forest(), "--stage", "display"},
             {"nosuchcommand"},
         }) {
        std::string joined;
        for (const auto& a : args) joined += a + " ";
        CAPTURE(joined);
        const test::ProcessResult r = RunSoftcam(args);
        CHECK(r.exitCode == 2);
        CHECK(r.signal == 0);
        CHECK_FALSE(r.output.empty());
        CHECK_FALSE(Exists(out));
    }
}

TEST_CASE("A missing or unreadable input exits 1 with a message naming the file") {
    const std::string missing = Out("no-such-file.exr");
    test::ProcessResult r = RunSoftcam({"render", missing, "-o", Out("x.png")});
    CHECK(r.exitCode == 1);
    CHECK(r.output.find("no-such-file.exr") != std::string::npos);
    const std::string garbage = Out("garbage.exr");
    std::ofstream(garbage) << "this is not an image";
    r = RunSoftcam({"render", garbage, "-o", Out("x.png")});
    CHECK(r.exitCode == 1);
    CHECK(r.output.find("garbage.exr") != std::string::npos);
    CHECK_FALSE(Exists(Out("x.png")));
}

TEST_CASE("softcam render refuses to overwrite its input") {
    const std::string copy = Out("input-copy.exr");
    std::filesystem::copy_file(Forest(), copy, std::filesystem::copy_options::overwrite_existing);
    const std::string before = FileBytes(copy);
    const test::ProcessResult r = RunSoftcam({"render", copy, "-o", copy});
    CHECK(r.exitCode == 2);
    CHECK(FileBytes(copy) == before);
}

TEST_CASE("render --lens perspective --fov 90 --yaw 30 shows the forest 30 degrees to the right") {
    const std::string out = Out("yaw30.exr");
    const test::ProcessResult r = RunSoftcam({"render", Forest(), "--lens", "perspective", "--fov", "90", "--yaw",
                                              "30", "--size", "1279x719", "--float", "-o", out});
    REQUIRE(r.exitCode == 0);
    LoadedImage rendered = ReadImage(out);
    REQUIRE(rendered.pixels.Width() == 1279);
    LoadedImage input = ReadImage(Forest());
    const MipChain chain(std::move(input.pixels));
    // The centre pixel looks at longitude 30 degrees on the horizon: u = (30 + 180) / 360 W.
    const auto expected = raster::SampleBilinear(chain, 0, 210.0 / 360.0 * 1024, 256, true);
    for (int c = 0; c < 3; ++c) CHECK(rendered.pixels.Pixel(639, 359)[c] == doctest::Approx(expected[c]).epsilon(1e-4));
    CHECK(rendered.info.chromaticities.has_value());
    CHECK(rendered.info.attributes.count("softcam:view") == 1);
}

TEST_CASE("render --lens spherical --fov 360 at the input's size shows the whole panorama") {
    const std::string out = Out("whole.exr");
    REQUIRE(RunSoftcam({"render", Forest(), "--lens", "spherical", "--fov", "360", "--size", "1024x512", "--float",
                        "-o", out}).exitCode == 0);
    LoadedImage rendered = ReadImage(out);
    LoadedImage input = ReadImage(Forest());
    double worst = 0;
    for (int y = 0; y < 512; ++y)
        for (int x = 0; x < 1024; ++x)
            for (int c = 0; c < 3; ++c) {
                const double a = rendered.pixels.Pixel(x, y)[c], b = input.pixels.Pixel(x, y)[c];
                worst = std::max(worst, std::fabs(a - b) / std::max(1.0, std::fabs(b)));
            }
    CHECK(worst < 1e-4);
}

TEST_CASE("render gives the same bytes for --view and for the same flags, and for any thread count") {
    const std::string a = Out("view-a.png"), b = Out("view-b.png"), c = Out("view-c.png");
    REQUIRE(RunSoftcam({"render", Forest(), "--size", "320x200", "--view", "lens=auto,fov=130,yaw=-40,pitch=15,roll=0",
                        "-o", a, "--threads", "1"}).exitCode == 0);
    REQUIRE(RunSoftcam({"render", Forest(), "--size", "320x200", "--lens", "auto", "--fov", "130", "--yaw", "-40",
                        "--pitch", "15", "-o", b, "--threads", "2"}).exitCode == 0);
    REQUIRE(RunSoftcam({"render", Forest(), "--size", "320x200", "--view", "lens=auto,fov=10,yaw=-40", "--fov", "130",
                        "--pitch", "15", "-o", c, "--threads", "3"}).exitCode == 0);
    CHECK(FileBytes(a) == FileBytes(b));
    CHECK(FileBytes(a) == FileBytes(c));
}

TEST_CASE("render infers a full sphere from a 2:1 image and says so (D20)") {
    const test::ProcessResult r = RunSoftcam({"render", Forest(), "--size", "64x32", "-o", Out("infer.png")});
    CHECK(r.exitCode == 0);
    CHECK(r.output.find("inferring a full spherical panorama") != std::string::npos);
    const test::ProcessResult explicitFlag =
        RunSoftcam({"render", Forest(), "--size", "64x32", "--projection", "spherical", "-o", Out("explicit.png")});
    CHECK(explicitFlag.exitCode == 0);
    CHECK(explicitFlag.output.find("inferring") == std::string::npos);
}

// --- softcam build --format dzi (issue 3, D18) ---------------------------------------------

TEST_CASE("build -o NAME.dzi writes a Deep Zoom pyramid with its sidecar, HDR input is baked") {
    const std::string dir = Out("dzi-cli");
    std::filesystem::create_directories(dir);
    const std::string earth = test::SharedData("ldr/earth-xplanet.jpg");
    test::ProcessResult r = RunSoftcam({"build", earth, "-o", dir + "/earth.dzi"});
    REQUIRE(r.exitCode == 0);
    CHECK(r.output.find("inferring a full spherical panorama") != std::string::npos);
    CHECK(Exists(dir + "/earth.dzi"));
    CHECK(Exists(dir + "/earth_files/11/8_4.jpeg"));
    CHECK(FileBytes(dir + "/earth.softcam.json").find("\"softcam:projection\": \"spherical\"") != std::string::npos);
    CHECK(RunSoftcam({"info", dir + "/earth.dzi"}).exitCode == 0);

    r = RunSoftcam({"build", Forest(), "-o", dir + "/forest.dzi", "--format", "dzi", "--exposure", "-2", "--dzi-format",
                    "png", "--tile-size", "126", "--overlap", "2", "--projection", "cylindrical", "--theta-min", "-180",
                    "--theta-max", "180", "--phi-min", "-60", "--phi-max", "60", "-q"});
    REQUIRE(r.exitCode == 0);
    CHECK(r.output.empty());
    CHECK(FileBytes(dir + "/forest.dzi").find("TileSize=\"126\" Overlap=\"2\" Format=\"png\"") != std::string::npos);
    const std::string sidecar = FileBytes(dir + "/forest.softcam.json");
    CHECK(sidecar.find("\"softcam:projection\": \"cylindrical\"") != std::string::npos);
    CHECK(sidecar.find("\"softcam:dzi_bake_exposure\": \"-2\"") != std::string::npos);
    const LoadedImage tile = ReadImage(dir + "/forest_files/10/4_2.png");
    CHECK(tile.pixels.Width() == 126 + 4);
}

TEST_CASE("build refuses DZI flags that do not fit, with exit 2 and nothing written (D20)") {
    const std::string dir = Out("dzi-cli-bad");
    std::filesystem::create_directories(dir);
    for (const std::vector<std::string>& args : std::vector<std::vector<std::string>>{
             {"build", Forest(), "-o", dir + "/x.exr", "--format", "dzi"},
             {"build", Forest(), "-o", dir + "/x.dzi", "--format", "exr"},
             {"build", Forest(), "-o", dir + "/x.dzi", "--exposure", "1", "--white", "2"},
             {"build", Forest(), "-o", dir + "/x.exr", "--exposure", "1"},
             {"build", Forest(), "-o", dir + "/x.dzi", "--dzi-format", "gif"},
             {"build", Forest(), "-o", dir + "/x.dzi", "--quality", "101"},
             {"build", Forest(), "-o", dir + "/x.dzi", "--white", "-1"}}) {
        INFO(args[3] << " " << args[4]);
        CHECK(RunSoftcam(args).exitCode == 2);
    }
    CHECK(std::filesystem::is_empty(dir));
}

TEST_CASE("A PNG tagged with an ICC profile is read in its colour space (D21)") {
    // forest -> Display P3 PNG (with softcam's lcms2 profile) -> back to sRGB must match forest ->
    // sRGB up to the two 8-bit quantisations; read as if it were sRGB it would not.
    const std::vector<std::string> view = {"--lens", "spherical", "--fov", "360", "--size", "1024x512", "-q"};
    auto render = [&](const std::string& in, const std::string& out, std::vector<std::string> extra) {
        std::vector<std::string> args = {"render", in, "-o", out};
        args.insert(args.end(), view.begin(), view.end());
        args.insert(args.end(), extra.begin(), extra.end());
        const test::ProcessResult r = RunSoftcam(args);
        REQUIRE_MESSAGE(r.exitCode == 0, r.output);
        return r;
    };
    render(Forest(), Out("icc-srgb.png"), {});
    render(Forest(), Out("icc-p3.png"), {"--display", "p3"});
    const test::ProcessResult back = render(Out("icc-p3.png"), Out("icc-back.png"), {"--projection", "spherical"});
    CHECK(back.output.find("ICC") == std::string::npos);  // understood, nothing to say
    render(Out("icc-p3.png"), Out("icc-wrong.png"), {"--projection", "spherical", "--colorspace", "srgb"});
    auto encoded = [](const std::string& path) { return EncodeSrgbForCompare(ReadImage(path).pixels); };
    const ImageComparison right = CompareImages(encoded(Out("icc-srgb.png")), encoded(Out("icc-back.png")));
    const ImageComparison wrong = CompareImages(encoded(Out("icc-srgb.png")), encoded(Out("icc-wrong.png")));
    // Measured: 51.3 dB and mean |d| 0.0016 through the profile; 37.7 dB and 0.0063 ignoring it.
    CHECK(right.psnrDb > 46.0);
    CHECK(right.meanAbsDelta < 0.003);
    CHECK(wrong.psnrDb < 42.0);
}

TEST_CASE("render --renderer raster (the default) matches --renderer exact, and --debug writes its buffers") {
    const std::string raster = Out("raster.exr"), exact = Out("exact.exr");
    const std::vector<std::string> view = {"--size", "160x100", "--lens", "auto", "--fov", "100", "--yaw", "30", "-q",
                                           "--float"};
    std::vector<std::string> a = {"render", Forest(), "-o", raster, "--debug", "coverage,uv,lod"};
    a.insert(a.end(), view.begin(), view.end());
    REQUIRE(RunSoftcam(a).exitCode == 0);
    std::vector<std::string> b = {"render", Forest(), "-o", exact, "--renderer", "exact"};
    b.insert(b.end(), view.begin(), view.end());
    REQUIRE(RunSoftcam(b).exitCode == 0);
    const ImageComparison c = CompareImages(ReadImage(raster).pixels, ReadImage(exact).pixels);
    CHECK(c.coverageMismatchCount == 0);
    CHECK(c.psnrDb >= 45.0);
    // The coverage buffer: every pixel of this all-covering view drawn exactly once.
    const ImageRGBA coverage = ReadImage(Out("raster.coverage.exr")).pixels;
    REQUIRE(coverage.Width() == 160);
    for (int y = 0; y < coverage.Height(); ++y)
        for (int x = 0; x < coverage.Width(); ++x) CHECK(coverage.Pixel(x, y)[0] == 1.0f);
    CHECK(Exists(Out("raster.uv.exr")));
    CHECK(Exists(Out("raster.lod.exr")));
    // Forcing a SIMD target or another tile size changes nothing.
    std::vector<std::string> d = {"render", Forest(), "-o", Out("scalar.exr"), "--simd-target", "SSSE3",
                                  "--tile-size", "16", "--threads", "1"};
    d.insert(d.end(), view.begin(), view.end());
    REQUIRE(RunSoftcam(d).exitCode == 0);
    CHECK(FileBytes(Out("scalar.exr")) == FileBytes(raster));
}

TEST_CASE("softcam bench prints one JSON line with the frame time, throughput, stages and SIMD target") {
    const test::ProcessResult r =
        RunSoftcam({"bench", Forest(), "--size", "96x64", "--frames", "3", "--warmup", "1", "--json"});
    REQUIRE(r.exitCode == 0);
    for (const char* key : {"\"ms_per_frame\"", "\"mpix_per_s\"", "\"simd_target\"", "\"stages_ms\"",
                            "\"raster_sampling\"", "\"threads\""}) {
        CHECK(r.output.find(key) != std::string::npos);
    }
}
