// softcam render's tone flags: --tonemap, --stats, --frames/--path/--dt, --hud, and their errors.
#include <doctest/doctest.h>
#include <nlohmann/json.hpp>

#include <cmath>
#include <filesystem>
#include <fstream>

#include "tests/test_util.h"

using namespace softcam;
using test::RunSoftcam;

namespace {

nlohmann::json ReadJson(const std::string& path) {
    std::ifstream in(path);
    return nlohmann::json::parse(in);
}

}  // namespace

TEST_CASE("render --tonemap auto|compressive --stats writes the frame's statistics") {
    const std::string dir = test::FreshDir("tone-cli");
    const std::string input = test::SharedData("hdri/interior.exr");
    for (const char* mode : {"fixed", "auto", "compressive"}) {
        const std::string out = dir + "/" + mode + ".png", stats = dir + "/" + mode + ".json";
        const test::ProcessResult r = RunSoftcam({"render", input, "-o", out, "--size", "160x90", "--tonemap", mode,
                                                  "--stats", stats, "--hud", "-q"});
        INFO(r.output);
        REQUIRE(r.exitCode == 0);
        CHECK(std::filesystem::file_size(out) > 0);
        const nlohmann::json j = ReadJson(stats);
        for (const char* key : {"median", "range_min", "range_max", "g_min", "modes", "l_max", "scale", "finalscale",
                                "c", "l_white", "histograms"}) {
            CHECK(j.contains(key));
        }
        CHECK(j["tonemap"] == mode);
        CHECK(j["median"].get<double>() > 0);
        CHECK(j["range_max"].get<double>() > j["range_min"].get<double>());
        CHECK(j["histograms"]["view"]["counts"].size() > 0);
        if (std::string(mode) == "fixed") CHECK(j["finalscale"].get<double>() == 1.0);
        if (std::string(mode) == "compressive") CHECK(j["l_white"].get<double>() >= 1.0);
    }
}

TEST_CASE("panning onto a bright window in a --frames sequence: the exposure glides, it does not jump") {
    const std::string dir = test::FreshDir("tone-glide");
    const std::string stats = dir + "/glide.json";
    // interior.exr: yaw 90 is a dim corner, yaw 45 a bright window; the camera cuts over within two frames and
    // then holds, at 25 frames per second.
    const double dt = 0.04;  // exactly what the decimal string "0.04" parses to
    const test::ProcessResult r =
        RunSoftcam({"render", test::SharedData("hdri/interior.exr"), "-o", dir + "/glide.png", "--size", "160x90",
                    "--tonemap", "auto", "--frames", "48", "--dt", "0.04", "--path",
                    "90,0,60;45,0,60;45,0,60;45,0,60;45,0,60;45,0,60;45,0,60;45,0,60;45,0,60;45,0,60;45,0,60;45,0,60;"
                    "45,0,60;45,0,60;45,0,60;45,0,60;45,0,60;45,0,60;45,0,60;45,0,60;45,0,60;45,0,60;45,0,60;45,0,60",
                    "--stats", stats, "-q"},
                   300);
    INFO(r.output);
    REQUIRE(r.exitCode == 0);
    CHECK(std::filesystem::exists(dir + "/glide.0000.png"));
    CHECK(std::filesystem::exists(dir + "/glide.0047.png"));
    const nlohmann::json frames = ReadJson(stats)["frames"];
    REQUIRE(frames.size() == 48);
    const double beta = 1 - std::exp(-dt / 0.75);
    double largestTargetStep = 0;
    for (size_t i = 1; i < frames.size(); ++i) {
        const double previous = std::log2(frames[i - 1]["finalscale"].get<double>());
        const double now = std::log2(frames[i]["finalscale"].get<double>());
        const double target = std::log2(frames[i]["scale"].get<double>());
        largestTargetStep = std::max(largestTargetStep, std::fabs(target - std::log2(frames[i - 1]["scale"].get<double>())));
        // Each frame moves the fraction beta of the way to its target, no more: no jump, no overshoot.
        CHECK(std::fabs(now - previous) <= beta * std::fabs(target - previous) + 1e-9);
        CHECK((now - previous) * (target - previous) >= 0);
    }
    CHECK(largestTargetStep > 0.5);  // the metering itself jumps by more than half a stop
    // Two seconds after the cut the exposure has nearly arrived.
    const double last = std::log2(frames.back()["finalscale"].get<double>());
    const double goal = std::log2(frames.back()["scale"].get<double>());
    const double first = std::log2(frames[0]["finalscale"].get<double>());
    CHECK(std::fabs(last - goal) < 0.1 * std::fabs(goal - first));
}

TEST_CASE("render's tone flags reject bad values with exit code 2, naming the flag") {
    const std::string dir = test::FreshDir("tone-errors");
    const std::string input = test::SharedData("hdri/interior.exr");
    const std::string out = dir + "/x.png";
    struct Case {
        std::vector<std::string> args;
        const char* expected;
    };
    const Case cases[] = {
        {{"--tonemap", "auto", "--white", "2"}, "--ev-bias"},
        {{"--white", "2", "--exposure", "1"}, "not both"},
        {{"--ev-bias", "1"}, "--ev-bias"},
        {{"--white", "-3"}, "--white"},
        {{"--tonemap", "auto", "--ev-bias", "nan"}, "--ev-bias"},
        {{"--path", "0,0,60"}, "--frames"},
        {{"--frames", "3", "--path", "0,0"}, "--path"},
        {{"--tonemap", "median"}, "--tonemap"},
        {{"--dt", "-1", "--frames", "2"}, "--dt"},
    };
    for (const Case& c : cases) {
        std::vector<std::string> args = {"render", input, "-o", out, "--size", "32x32"};
        args.insert(args.end(), c.args.begin(), c.args.end());
        const test::ProcessResult r = RunSoftcam(args);
        INFO(r.output);
        CHECK(r.exitCode == 2);
        CHECK(r.output.find(c.expected) != std::string::npos);
        CHECK_FALSE(std::filesystem::exists(out));
    }
}
