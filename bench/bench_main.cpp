// softcam_bench: benchmarks that print one JSON object per line (machine-readable), never asserted
// in tests. Benchmarks (select with --only, a comma-separated list; default all):
//   exact  the exact reference renderer at 1920x1080 for 1 and 2 threads;
//   cache  a fixed 1920x1080 view through the tile cache (RenderExactComplete, tiles resident) from
//          a 1-megapixel and a 1-terapixel procedural source at the same texel-to-pixel ratio;
//   pan    a pan across the terapixel source through a cache of --cache-mb: peak resident bytes
//          and the process's peak RSS against the budget (it runs first, so the RSS is its own).
//
//   softcam_bench [--only exact,cache,pan] [--input FILE] [--size WxH] [--frames N] [--threads LIST]
//                 [--cache-mb N] [--pan-frames N]
//
// Each timed case renders one warm-up frame, then N timed frames, and reports the median.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include <sys/resource.h>

#include "core/error.h"
#include "core/tile_cache.h"
#include "core/tile_source.h"
#include "raster/exact_renderer.h"
#include "viewer/pipeline.h"

using namespace softcam;

namespace {
struct Args {
    std::string input = std::string(SOFTCAM_SOURCE_DIR) + "/data/sample-courtyard.exr";
    int width = 1920, height = 1080, frames = 5;
    std::vector<int> threads = {1, 2};
    std::set<std::string> only;  // empty: every benchmark
    int cacheMb = 256;           // the pan's cache budget
    int panFrames = 30;
    bool Runs(const std::string& name) const { return only.empty() || only.count(name) != 0; }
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
        } else if (arg == "--only") {
            std::stringstream s(next());
            std::string name;
            while (std::getline(s, name, ',')) {
                if (name != "exact" && name != "cache" && name != "pan")
                    throw UsageError("--only expects exact, cache or pan, not " + name);
                a.only.insert(name);
            }
        } else if (arg == "--cache-mb") {
            a.cacheMb = std::atoi(next().c_str());
            if (a.cacheMb < 1) throw UsageError("--cache-mb expects a positive number of MiB");
        } else if (arg == "--pan-frames") {
            a.panFrames = std::max(2, std::atoi(next().c_str()));
        } else if (arg == "--help" || arg == "-h") {
            std::printf("softcam_bench [--only exact,cache,pan] [--input FILE] [--size WxH] [--frames N] [--threads 1,2]\n"
                        "              [--cache-mb N] [--pan-frames N]\n");
            std::exit(0);
        } else {
            throw UsageError("unknown argument " + arg);
        }
    }
    return a;
}

// ---- Tile cache and scale (issue 3) ----

constexpr int64_t kTeraSize = int64_t{1} << 20;  // 2^20 x 2^20 = 1.1 terapixels
constexpr int kTile = 256;

// A cheap procedural texel (integer hashing only), the same formula for every source size.
void ProceduralTexel(int level, int64_t x, int64_t y, float rgba[4]) {
    rgba[0] = float((x * 3 + y) & 255) / 255.0f;
    rgba[1] = float((x ^ y) & 127) / 127.0f;
    rgba[2] = float(level) / 20.0f;
    rgba[3] = 1.0f;
}

nlohmann::json CacheJson(const TileCacheStats& s) {
    return {{"hits", s.hits},
            {"misses", s.misses},
            {"loads", s.loads},
            {"failures", s.failures},
            {"evictions", s.evictions},
            {"bytes_resident", s.bytesResident},
            {"bytes_pinned", s.bytesPinned},
            {"peak_bytes_resident", s.peakBytesResident},
            {"bytes_budget", s.bytesBudget},
            {"load_seconds", s.loadSeconds}};
}

uint64_t PeakRssBytes() {
    rusage usage{};
    getrusage(RUSAGE_SELF, &usage);
    return uint64_t(usage.ru_maxrss) * 1024;  // Linux: KiB
}

// The tiles a frame samples (the first pass of complete mode), and their decoded bytes.
std::vector<TileKey> TouchedTiles(const PyramidInfo& info, const InputMapping& mapping, const View& view,
                                  const raster::ExactOptions& options, uint64_t* bytes) {
    TileRecorder recorder(info);
    raster::RenderExact(recorder, mapping, view, options);
    std::vector<TileKey> keys = recorder.Touched();
    *bytes = 0;
    for (const TileKey& k : keys) *bytes += info.TileBytes(k);
    return keys;
}

double Milliseconds(std::chrono::steady_clock::time_point t0) {
    return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

// (a) A fixed perspective view from a 1-megapixel (1024^2) and a 1-terapixel (2^20 x 2^20)
// procedural planar source at the same texel-to-pixel ratio. The 1-MP source is narrower than
// the 1920-pixel frame, so no level of it fills the frame at one texel per pixel or more; the
// view instead magnifies level 0 twofold (0.5 texel per pixel, lambda = -1, trilinear clamped to
// level 0) in both. Each view looks along its source's optical axis, where a perspective view of
// a planar image is a uniform scaling, and the principal points are aligned identically to the
// tile grid, so both frames sample the same number of tiles at the same sub-texel phases; only
// the magnitude of the coordinates and the depth of the pyramid differ. Tiles are resident (a
// warm-up frame loads them); the two sources' frames are timed alternately, so that load from
// elsewhere on the machine falls on both alike.
void BenchCache(const Args& args) {
    constexpr double kTexelsPerPixel = 0.5;
    struct Case {
        const char* name;
        int64_t size;
        double cx, cy;  // principal point (texels): where the view looks
        std::shared_ptr<const TileSource> source;
        std::unique_ptr<TileCache> cache;
        InputMapping mapping;
        ViewSpec spec;
        View view;
        size_t touched = 0;
        uint64_t touchedBytes = 0;
        TileCacheStats warm;
        std::vector<double> ms;
    };
    Case cases[2];
    cases[0].name = "procedural 1024x1024 (1 MP)", cases[0].size = 1024, cases[0].cx = cases[0].cy = 512;
    // (3906, 2735) x 256 texels: near (1000000, 700000), aligned to the tile grid like (512, 512).
    cases[1].name = "procedural 1048576x1048576 (1.1 TP)", cases[1].size = kTeraSize;
    cases[1].cx = 999936, cases[1].cy = 700160;
    for (int threads : args.threads) {
        raster::ExactOptions options;
        options.threads = threads;
        for (Case& c : cases) {
            c.source = MakeProceduralPyramid(c.size, c.size, kTile, ProceduralTexel, c.name);
            c.cache = std::make_unique<TileCache>(c.source, TileCache::Options{uint64_t{256} << 20, 2});
            c.mapping = InputMapping::Planar(int(c.size), int(c.size), 90 * kDegrees, c.cx, c.cy);
            // View focal length (pixels per unit on the plane z = 1) = image focal / texels per pixel.
            c.spec.lens = LensChoice::Perspective;
            c.spec.fov = 2 * std::atan(0.5 * args.width * kTexelsPerPixel / c.mapping.focal) / kDegrees;
            c.view = ResolveView(c.spec, args.width, args.height, Projection::Planar);
            c.touched = TouchedTiles(c.source->Info(), c.mapping, c.view, options, &c.touchedBytes).size();
            raster::RenderExactComplete(*c.cache, c.mapping, c.view, options);  // warm-up: tiles resident
            c.warm = c.cache->Stats();
            c.ms.clear();
        }
        for (int f = 0; f < args.frames; ++f) {
            for (Case& c : cases) {
                const auto t0 = std::chrono::steady_clock::now();
                const ImageRGBA frame = raster::RenderExactComplete(*c.cache, c.mapping, c.view, options);
                c.ms.push_back(Milliseconds(t0));
            }
        }
        for (Case& c : cases) {
            std::sort(c.ms.begin(), c.ms.end());
            const double median = c.ms[c.ms.size() / 2];
            const TileCacheStats stats = c.cache->Stats();
            nlohmann::json j = {{"benchmark", "tile_cache"},
                                {"source", c.name},
                                {"texels", double(c.size) * double(c.size)},
                                {"levels", c.source->Info().LevelCount()},
                                {"tile_size", kTile},
                                {"view", c.spec.ToString()},
                                {"look_at_texel", {c.cx, c.cy}},
                                {"texels_per_pixel", kTexelsPerPixel},
                                {"size", std::to_string(args.width) + "x" + std::to_string(args.height)},
                                {"threads", threads},
                                {"footprint", "gpu"},
                                {"frames", args.frames},
                                {"ms_per_frame", median},
                                {"ms_min", c.ms.front()},
                                {"ms_max", c.ms.back()},
                                {"mpix_per_s", args.width * double(args.height) / (median * 1000.0)},
                                {"tiles_touched", c.touched},
                                {"tile_bytes_touched", c.touchedBytes},
                                {"loads_while_timed", stats.loads - c.warm.loads},
                                {"cache", CacheJson(stats)}};
            std::printf("%s\n", j.dump().c_str());
            std::fflush(stdout);
        }
    }
}

// (b) A pan across the terapixel source through one cache of --cache-mb: every frame looks
// somewhere new (yaw -40 to +40 degrees, pitch swinging +-25), about one texel per pixel at
// the centre, so nearly every tile is a fresh load and the cache must evict to stay in budget.
void BenchPan(const Args& args) {
    auto source = std::shared_ptr<const TileSource>(
        MakeProceduralPyramid(kTeraSize, kTeraSize, kTile, ProceduralTexel, "procedural 1048576x1048576"));
    const PyramidInfo& info = source->Info();
    const InputMapping mapping = InputMapping::Planar(int(kTeraSize), int(kTeraSize), 90 * kDegrees, NAN, NAN);
    const uint64_t budget = uint64_t(args.cacheMb) << 20;
    const uint64_t rssBefore = PeakRssBytes();
    TileCache cache(source, {budget, 2});
    raster::ExactOptions options;
    options.threads = *std::max_element(args.threads.begin(), args.threads.end());
    std::vector<double> ms;
    uint64_t maxFrameBytes = 0;
    for (int k = 0; k < args.panFrames; ++k) {
        ViewSpec spec;
        spec.lens = LensChoice::Perspective;
        spec.fov = 2 * std::atan(0.5 * args.width / mapping.focal) / kDegrees;
        spec.yaw = -40 + 80.0 * k / (args.panFrames - 1);
        spec.pitch = 25 * std::sin(0.7 * k);
        const View view = ResolveView(spec, args.width, args.height, Projection::Planar);
        uint64_t frameBytes = 0;
        TouchedTiles(info, mapping, view, options, &frameBytes);
        maxFrameBytes = std::max(maxFrameBytes, frameBytes);
        const auto t0 = std::chrono::steady_clock::now();
        const ImageRGBA frame = raster::RenderExactComplete(cache, mapping, view, options);
        ms.push_back(Milliseconds(t0));
    }
    std::sort(ms.begin(), ms.end());
    const TileCacheStats stats = cache.Stats();
    const uint64_t rss = PeakRssBytes();
    nlohmann::json j = {{"benchmark", "tile_cache_pan"},
                        {"source", "procedural 1048576x1048576 (1.1 TP)"},
                        {"size", std::to_string(args.width) + "x" + std::to_string(args.height)},
                        {"threads", options.threads},
                        {"frames", args.panFrames},
                        {"cache_mb", args.cacheMb},
                        {"budget_bytes", budget},
                        {"peak_bytes_resident", stats.peakBytesResident},
                        {"max_frame_tile_bytes", maxFrameBytes},
                        // tile_cache.h: resident <= max(budget, pinned (<= budget/8) + tiles held)
                        {"bound_bytes", std::max(budget, budget / 8 + maxFrameBytes)},
                        {"peak_rss_bytes", rss},
                        {"peak_rss_before_pan_bytes", rssBefore},
                        {"rss_over_budget_bytes", int64_t(rss) - int64_t(budget)},
                        {"ms_per_frame_median", ms[ms.size() / 2]},
                        {"ms_per_frame_max", ms.back()},
                        {"cache", CacheJson(stats)}};
    std::printf("%s\n", j.dump().c_str());
    std::fflush(stdout);
}
}  // namespace

int main(int argc, char** argv) {
    try {
        const Args args = Parse(argc, argv);
        if (args.Runs("pan")) BenchPan(args);  // first, so that its peak RSS is its own
        if (args.Runs("cache")) BenchCache(args);
        if (!args.Runs("exact")) return 0;
        Scene scene = LoadScene(args.input, {});
        for (const char* viewText : {"lens=perspective,fov=90,yaw=30", "lens=auto,fov=100,yaw=-60",
                                     "lens=spherical,fov=360", "lens=fisheye,fov=180"}) {
            const View view = ResolveView(ViewSpec::Parse(viewText), args.width, args.height, scene.mapping.projection);
            for (int threads : args.threads) {
                raster::ExactOptions options;
                options.threads = threads;
                RenderScene(scene, view, options);  // warm-up
                std::vector<double> ms;
                for (int f = 0; f < args.frames; ++f) {
                    const auto t0 = std::chrono::steady_clock::now();
                    const ImageRGBA frame = RenderScene(scene, view, options);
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
