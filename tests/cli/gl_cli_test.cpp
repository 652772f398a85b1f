// Issue 7 from the command line: `softcam compare --tolerance/--diff`, `softcam render --renderer gl`
// and `softcam validate` (on Mesa llvmpipe where the build has EGL; otherwise it must refuse).
#include <doctest/doctest.h>

#include <filesystem>
#include <map>
#include <sstream>
#include <nlohmann/json.hpp>
#include <string>

#include "core/image_io.h"
#include "tests/test_util.h"

using namespace softcam;

namespace {

std::string WriteTestPng(const std::string& dir, const std::string& name, int changedX, int delta, bool uncover) {
    PngImage png;
    png.width = 16, png.height = 8, png.channels = 4;
    png.pixels.resize(16 * 8 * 4);
    for (int y = 0; y < 8; ++y)
        for (int x = 0; x < 16; ++x)
            for (int c = 0; c < 4; ++c) png.pixels[size_t((y * 16 + x) * 4 + c)] = c == 3 ? 255 : uint16_t(10 * x + y + 40 * c);
    if (changedX >= 0) png.pixels[size_t((3 * 16 + changedX) * 4 + 1)] += uint16_t(delta);
    if (uncover) png.pixels[size_t((5 * 16 + 2) * 4 + 3)] = 0;
    const std::string path = dir + "/" + name;
    WritePng(path, png);
    return path;
}

}  // namespace

TEST_CASE("compare --tolerance: exact fails on one LSB in one pixel and the histogram shows it, r26 passes") {
    const std::string dir = test::FreshDir("compare-tolerance");
    const std::string a = WriteTestPng(dir, "a.png", -1, 0, false);
    const std::string b = WriteTestPng(dir, "b.png", 7, 1, false);
    const test::ProcessResult exact = test::RunSoftcam({"compare", a, b, "--tolerance", "exact", "--json"});
    CHECK(exact.exitCode == 1);
    const auto j = nlohmann::json::parse(exact.output.substr(0, exact.output.find('\n')));
    CHECK(j["color"]["lsbHistogram"] == nlohmann::json::array({16 * 8 * 3 - 1, 1}));
    CHECK(j["tolerance"]["pass"] == false);
    const test::ProcessResult r26 = test::RunSoftcam({"compare", a, b});
    CHECK(r26.exitCode == 0);
    CHECK(r26.output.find("tolerance r26: pass") != std::string::npos);
    CHECK(test::RunSoftcam({"compare", a, a, "--tolerance", "exact"}).exitCode == 0);
    // Four LSB in one channel breaks R26's every-channel bound.
    const std::string c = WriteTestPng(dir, "c.png", 7, 4, false);
    const test::ProcessResult four = test::RunSoftcam({"compare", a, c});
    CHECK(four.exitCode == 1);
    CHECK(four.output.find("differ by more than 3 LSB") != std::string::npos);
}

TEST_CASE("compare --tolerance: every rule fails on a one-pixel coverage change, --diff writes the heat map") {
    const std::string dir = test::FreshDir("compare-coverage");
    const std::string a = WriteTestPng(dir, "a.png", -1, 0, false);
    const std::string b = WriteTestPng(dir, "b.png", -1, 0, true);
    for (const char* rule : {"r26", "exact", "relative"}) {
        INFO(std::string(rule));
        const test::ProcessResult r = test::RunSoftcam({"compare", a, b, "--tolerance", rule});
        CHECK(r.exitCode == 1);
        CHECK(r.output.find("covered in only one image") != std::string::npos);
    }
    const std::string diff = dir + "/diff.png";
    CHECK(test::RunSoftcam({"compare", a, b, "--diff", diff}).exitCode == 1);
    const LoadedImage heat = ReadImage(diff);
    REQUIRE(heat.pixels.Width() == 16);
    const float* p = heat.pixels.Pixel(2, 5);  // magenta: covered in only one
    CHECK(p[0] > 0.9f);
    CHECK(p[1] < 0.1f);
    CHECK(p[2] > 0.9f);
    CHECK(heat.pixels.Pixel(0, 0)[0] == 0.0f);  // black: equal
    // --diff never overwrites an input.
    CHECK(test::RunSoftcam({"compare", a, b, "--diff", a}).exitCode == 2);
}

TEST_CASE("bench --suite runs every group, skips what cannot be drawn, and writes JSON lines and a plot") {
    const std::string dir = test::FreshDir("bench-suite");
    const std::string plot = dir + "/suite.svg";
    const test::ProcessResult r =
        test::RunSoftcam({"bench", "--suite", "--frames", "1", "--warmup", "0", "--json", "--plot", plot}, 590);
    REQUIRE(r.exitCode == 0);
    std::map<std::string, int> timed, skipped;
    nlohmann::json summary;
    std::istringstream lines(r.output);
    for (std::string line; std::getline(lines, line);) {
        if (line.empty() || line[0] != '{') continue;
        const nlohmann::json j = nlohmann::json::parse(line);
        if (j.value("bench", "") == "suite") {
            summary = j;
        } else if (j.contains("skipped")) {
            ++skipped[j["group"].get<std::string>()];
        } else {
            ++timed[j["group"].get<std::string>()];
            CHECK(j["ms_per_frame"].get<double>() > 0);
        }
    }
    CHECK(timed["lens"] == 3 * 11);    // 3 inputs x (4 lenses x 3 fovs - perspective 300)
    CHECK(skipped["lens"] == 3);
    CHECK(timed["tone"] == 3);
    CHECK(timed["size"] == 6);
    REQUIRE(summary.is_object());
    CHECK(summary["cases"].get<int>() >= 45);
#ifdef SOFTCAM_TEST_HAVE_GL
    CHECK(timed["gl"] == 2 * 11);      // CPU and GL for each drawable lens and fov of the sample
    CHECK(summary["cpu_over_gl_median"].get<double>() > 0);
#else
    CHECK(skipped["gl"] == 11);
#endif
    CHECK(test::FileBytes(plot).find("<svg") == 0);
}

#ifdef SOFTCAM_TEST_HAVE_GL

TEST_CASE("validate --sweep passes on llvmpipe for every lens on the real panoramas") {
    for (const auto& entry : std::filesystem::directory_iterator(test::SharedData("hdri"))) {
        if (entry.path().extension() != ".exr") continue;
        const std::string where = entry.path().filename().string();
        INFO(where);
        const test::ProcessResult r =
            test::RunSoftcam({"validate", entry.path().string(), "--sweep", "--size", "320x180"}, 300);
        CHECK(r.exitCode == 0);
        CHECK(r.output.find("validate: 11 views pass") != std::string::npos);
        if (r.exitCode != 0) MESSAGE(r.output);
    }
}

TEST_CASE("validate fails with evidence when the device LOD is llvmpipe's approximation") {
    const std::string dir = test::FreshDir("validate-evidence");
    const test::ProcessResult r = test::RunSoftcam({"validate", "--lod", "device", "--lens", "cylindrical", "--fov", "250",
                                                    "--yaw", "45", "--evidence", dir + "/e"});
    CHECK(r.exitCode == 1);
    CHECK(r.output.find("views failed") != std::string::npos);
    for (const char* f : {"view0.cpu.png", "view0.gl.png", "view0.diff.png", "view0.cpu.exr", "view0.gl.exr"}) {
        CHECK(std::filesystem::exists(dir + "/e/" + f));
    }
}

TEST_CASE("render --renderer gl draws the raster path's frame within R26") {
    const std::string dir = test::FreshDir("render-gl");
    const std::string input = test::SharedData("hdri/forest.exr");
    for (const char* renderer : {"gl", "raster"}) {
        CHECK(test::RunSoftcam({"render", input, "-o", dir + "/" + renderer + ".png", "--size", "320x180", "--renderer",
                                renderer, "--view", "lens=fisheye,fov=200,yaw=30,pitch=20", "--no-dither"})
                  .exitCode == 0);
    }
    const test::ProcessResult r = test::RunSoftcam({"compare", dir + "/raster.png", dir + "/gl.png"});
    CHECK(r.exitCode == 0);
    if (r.exitCode != 0) MESSAGE(r.output);
}

TEST_CASE("validate without a usable EGL vendor says so and exits 1") {
    const test::ProcessResult r = test::RunProcess(
        {SOFTCAM_EXE, "validate"}, 60, 0, {"__EGL_VENDOR_LIBRARY_FILENAMES=/nonexistent/vendor.json", "EGL_PLATFORM=surfaceless"});
    CHECK(r.exitCode == 1);
    CHECK(r.output.find("GL path") != std::string::npos);
}

#else

TEST_CASE("validate in a build without EGL says it cannot run and exits 1") {
    const test::ProcessResult r = test::RunSoftcam({"validate"});
    CHECK(r.exitCode == 1);
    CHECK(r.output.find("built without the GL path") != std::string::npos);
}

#endif
