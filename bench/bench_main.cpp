// softcam_bench: benchmarks that print one JSON object per line (machine-readable), never asserted
// in tests. First benchmark: the exact reference renderer at 1920x1080 for 1 and 2 threads.
//
//   softcam_bench [--input FILE] [--size WxH] [--frames N] [--threads LIST]
//
// Each case renders one warm-up frame, then N timed frames, and reports the median.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "core/error.h"
#include "raster/exact_renderer.h"
#include "viewer/pipeline.h"

using namespace softcam;

namespace {
struct Args {
    std::string input = std::string(SOFTCAM_SOURCE_DIR) + "/data/sample-courtyard.exr";
    int width = 1920, height = 1080, frames = 5;
    std::vector<int> threads = {1, 2};
};

Args Parse(int argc, char** argv) {
    Args a;
    for (int i = 1; i < argc; ++i) {
        const std::string arg = argv[i];
        auto next = [&]() -> std::string {
            if (i + 1 >= argc) throw UsageError(arg + " needs a value");
            return argv[++i];
        };
        if (arg == "--input") {
            a.input = next();
        } else if (arg == "--size") {
            if (std::sscanf(next().c_str(), "%dx%d", &a.width, &a.height) != 2 || a.width < 1 || a.height < 1)
                throw UsageError("--size expects WxH");
        } else if (arg == "--frames") {
            a.frames = std::max(1, std::atoi(next().c_str()));
        } else if (arg == "--threads") {
            a.threads.clear();
            std::stringstream s(next());
            std::string t;
            while (std::getline(s, t, ',')) a.threads.push_back(std::max(1, std::atoi(t.c_str())));
        } else if (arg == "--help" || arg == "-h") {
            std::printf("softcam_bench [--input FILE] [--size WxH] [--frames N] [--threads 1,2]\n");
            std::exit(0);
        } else {
            throw UsageError("unknown argument " + arg);
        }
    }
    return a;
}
}  // namespace

int main(int argc, char** argv) {
    try {
        const Args args = Parse(argc, argv);
        Scene scene = LoadScene(args.input, {});
        for (const char* viewText : {"lens=perspective,fov=90,yaw=30", "lens=auto,fov=100,yaw=-60",
                                     "lens=spherical,fov=360", "lens=fisheye,fov=180"}) {
            const View view = ResolveView(ViewSpec::Parse(viewText), args.width, args.height, scene.mapping.projection);
            for (int threads : args.threads) {
                raster::ExactOptions options;
                options.threads = threads;
                raster::RenderExact(scene.mips, scene.mapping, view, options);  // warm-up
                std::vector<double> ms;
                for (int f = 0; f < args.frames; ++f) {
                    const auto t0 = std::chrono::steady_clock::now();
                    const ImageRGBA frame = raster::RenderExact(scene.mips, scene.mapping, view, options);
                    ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
                }
                std::sort(ms.begin(), ms.end());
                const double median = ms[ms.size() / 2];
                nlohmann::json j = {{"benchmark", "exact_renderer"},
                                    {"input", args.input.substr(args.input.find_last_of('/') + 1)},
                                    {"view", viewText},
                                    {"size", std::to_string(args.width) + "x" + std::to_string(args.height)},
                                    {"threads", threads},
                                    {"footprint", "gpu"},
                                    {"frames", args.frames},
                                    {"ms_per_frame", median},
                                    {"ms_min", ms.front()},
                                    {"ms_max", ms.back()},
                                    {"mpix_per_s", args.width * double(args.height) / (median * 1000.0)}};
                std::printf("%s\n", j.dump().c_str());
                std::fflush(stdout);
            }
        }
    } catch (const std::exception& e) {
        std::fprintf(stderr, "softcam_bench: %s\n", e.what());
        return 1;
    }
    return 0;
}
