// softcam_bench: benchmarks that print one JSON object per line (machine-readable), never asserted
// in tests. Benchmarks (select with --only, a comma-separated list; default all):
//   exact  the exact reference renderer at 1920x1080 for 1 and 2 threads;
//   cache  a fixed 1920x1080 view through the tile cache (RenderExactComplete, tiles resident) from
//          a 1-megapixel and a 1-terapixel procedural source at the same texel-to-pixel ratio;
//   pan    a pan across the terapixel source through a cache of --cache-mb: peak resident bytes
//          and the process's peak RSS against the budget (it runs first, so the RSS is its own);
//   kernels  the rasterizer's kernels on their own, once per Highway target this build and CPU
//          support: coverage (int32 and int64 edges), texcoord interpolation, trilinear sampling,
//          and the display encode (display_encode: matrix, clip, curve, dither, 8-bit codes).
//
//   softcam_bench [--only exact,cache,pan,kernels] [--input FILE] [--size WxH] [--frames N]
//                 [--threads LIST] [--cache-mb N] [--pan-frames N]
//
// Each timed case renders one warm-up frame, then N timed frames, and reports the median; the
// kernels report the best of 5 repetitions of at least 50 ms each.
#include <algorithm>
#include <array>
#include <bit>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <nlohmann/json.hpp>
#include <optional>
#include <set>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include <hwy/targets.h>
#include <sys/resource.h>

#include "core/error.h"
#include "core/level_texels.h"
#include "core/mip.h"
#include "core/tile_cache.h"
#include "core/tile_source.h"
#include "raster/exact_renderer.h"
#include "raster/interpolation.h"
#include "raster/quad_coverage.h"
#include "raster/setup.h"
#include "raster/texel_addressing.h"
#include "raster/texture_sampler.h"
#include "core/color.h"
#include "tonemap/display_kernel.h"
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
                if (name != "exact" && name != "cache" && name != "pan" && name != "kernels")
                    throw UsageError("--only expects exact, cache, pan or kernels, not " + name);
                a.only.insert(name);
            }
        } else if (arg == "--cache-mb") {
            a.cacheMb = std::atoi(next().c_str());
            if (a.cacheMb < 1) throw UsageError("--cache-mb expects a positive number of MiB");
        } else if (arg == "--pan-frames") {
            a.panFrames = std::max(2, std::atoi(next().c_str()));
        } else if (arg == "--help" || arg == "-h") {
            std::printf("softcam_bench [--only exact,cache,pan,kernels] [--input FILE] [--size WxH] [--frames N]\n"
                        "              [--threads 1,2] [--cache-mb N] [--pan-frames N]\n");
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

// ---- Kernel micro-benchmarks (per Highway target) ----

// The nanoseconds one call of `pass` takes: one warm-up call (it also resolves the dynamic
// dispatch for the current target), then the best of 5 repetitions, each of which calls `pass`
// in doubling batches until at least 50 ms have elapsed (so the clock is read rarely).
template <class Pass>
double BestNsPerPass(Pass&& pass) {
    using Clock = std::chrono::steady_clock;
    constexpr Clock::duration kMinTime = std::chrono::milliseconds(50);
    pass();
    double best = INFINITY;
    for (int rep = 0; rep < 5; ++rep) {
        int64_t passes = 0, batch = 1;
        Clock::duration elapsed{};
        const auto t0 = Clock::now();
        do {
            for (int64_t k = 0; k < batch; ++k) pass();
            passes += batch;
            batch *= 2;
            elapsed = Clock::now() - t0;
        } while (elapsed < kMinTime);
        best = std::min(best, std::chrono::duration<double, std::nano>(elapsed).count() / double(passes));
    }
    return best;
}

// The quad rows of a triangle's quad-aligned bounds, as the rasterizer walks them for a tile that
// contains the whole triangle (rasterizer.cpp): x0 = bounds.x0 rounded down to even, every row
// the same number of quads. The masks of all rows stay in one buffer, so the last pass's results
// are still there to be checked.
struct CoverageRows {
    std::string triangle;  // "WxH" of the bounds
    std::vector<raster::QuadRowEdges<int64_t>> edges;
    size_t quadCount = 0, capacity = 0;
    int x0 = 0, y0 = 0;  // quad (0, 0)'s P0
    std::vector<uint8_t> masks;

    explicit CoverageRows(const raster::TriangleSetup& t) {
        const raster::PixelRect& b = t.bounds;
        triangle = std::to_string(b.Width()) + "x" + std::to_string(b.Height());
        x0 = b.x0 & ~1;
        y0 = b.y0 & ~1;
        quadCount = size_t(b.x1 - x0 + 1) / 2;
        capacity = raster::QuadMaskCapacity(quadCount);
        for (int y = b.y0 & ~1; y < b.y1; y += 2) edges.push_back(raster::MakeQuadRowEdges(t, x0, y));
        masks.assign(edges.size() * capacity, 0);
    }
    size_t Quads() const { return edges.size() * quadCount; }
    // Covered pixels of the last pass: the same on every target (the kernels are exact).
    uint64_t CoveredPixels() const {
        uint64_t n = 0;
        for (size_t r = 0; r < edges.size(); ++r)
            for (size_t q = 0; q < quadCount; ++q) n += uint64_t(std::popcount(unsigned(masks[r * capacity + q])));
        return n;
    }
};

raster::TriangleSetup BenchTriangle(const std::array<raster::ScreenPosition, 3>& corners) {
    raster::TriangleSetup t;
    if (raster::SetupTriangle(corners, 1920, 1080, 0, &t) != raster::SetupResult::Accepted)
        throw std::runtime_error("kernel benchmark: the triangle was not set up");
    return t;
}

void PrintKernel(nlohmann::json j) {
    std::printf("%s\n", j.dump().c_str());
    std::fflush(stdout);
}

// The coverage kernel (QuadRowCoverage, int32 and int64 edges) over every quad row of a
// triangle's bounds, texcoord interpolation (InterpolateTexcoords, perspective planes) of 4096
// pixels inside a triangle, and trilinear sampling (SampleTrilinearFixed over DirectLevels, scalar
// code: reported per target only to show that the dispatch does not change it) of 4096 coherent
// samples along a row at LOD 0.5; once per target in hwy::SupportedAndGeneratedTargets().
void BenchKernels() {
    // Triangles with 300x200-pixel bounds (int64 edges: too large for int32) and 120x100 (fitsInt32).
    const raster::TriangleSetup large = BenchTriangle({{{100.3f, 100.3f}, {400.1f, 180.4f}, {210.6f, 300.4f}}});
    const raster::TriangleSetup small = BenchTriangle({{{100.3f, 100.3f}, {220.1f, 150.4f}, {160.6f, 200.4f}}});
    if (large.fitsInt32 || !small.fitsInt32)
        throw std::runtime_error("kernel benchmark: unexpected fitsInt32 of the benchmark triangles");
    CoverageRows largeRows(large), smallRows(small);
    std::vector<raster::QuadRowEdges<int32_t>> smallEdges32;
    for (const raster::QuadRowEdges<int64_t>& e : smallRows.edges) smallEdges32.push_back(raster::NarrowQuadRowEdges(e));

    // Interpolation: the first 4096 covered pixels of the large triangle (row by row), their edge
    // values shifted as the mesh renderer does (EdgeShiftFor of their largest magnitude), and
    // perspective planes: w = 1, 2, 3.5 with texcoord offsets of a few hundred texels (D4).
    constexpr size_t kPixels = 4096;
    std::array<std::vector<int64_t>, 3> edge64;
    for (int y = large.bounds.y0; y < large.bounds.y1 && edge64[0].size() < kPixels; ++y)
        for (int x = large.bounds.x0; x < large.bounds.x1 && edge64[0].size() < kPixels; ++x)
            if (large.CoversPixel(x, y)) {
                const std::array<int64_t, 3> e = large.EdgeValuesAt(x, y);
                for (int i = 0; i < 3; ++i) edge64[size_t(i)].push_back(e[size_t(i)]);
            }
    if (edge64[0].size() != kPixels) throw std::runtime_error("kernel benchmark: triangle too small");
    int64_t maxAbsEdge = 0;
    for (const auto& column : edge64)
        for (int64_t e : column) maxAbsEdge = std::max(maxAbsEdge, std::abs(e));
    const int shift = raster::EdgeShiftFor(maxAbsEdge);
    std::array<std::vector<int32_t>, 3> e32;
    for (int i = 0; i < 3; ++i)
        for (int64_t e : edge64[size_t(i)]) e32[size_t(i)].push_back(int32_t(e >> shift));
    raster::AttributePlanes planes;
    const std::array<float, 3> w{1.0f, 2.0f, 3.5f}, u{10.5f, 310.25f, 150.75f}, v{20.0f, 40.5f, 230.125f};
    for (int i = 0; i < 3; ++i) {
        planes.r[size_t(i)] = 1.0f / w[size_t(i)];
        planes.pu[size_t(i)] = u[size_t(i)] * planes.r[size_t(i)];
        planes.pv[size_t(i)] = v[size_t(i)] * planes.r[size_t(i)];
    }
    std::vector<int32_t> qu(kPixels), qv(kPixels);

    // Sampling: a 2048x1024 float mip chain (12 levels) of a deterministic integer pattern, and
    // 4096 samples along level-0 row 400 every 362/256 texels (about sqrt(2): LOD 0.5, i.e.
    // lambda8 = 128, trilinear between levels 0 and 1 at weight 1/2), wrapping in u.
    ImageRGBA level0(2048, 1024);
    for (int y = 0; y < level0.Height(); ++y)
        for (int x = 0; x < level0.Width(); ++x) {
            float* p = level0.Pixel(x, y);
            p[0] = float((x * 3 + y) & 255) / 255.0f;
            p[1] = float((x ^ y) & 127) / 127.0f;
            p[2] = float((x * y) & 63) / 63.0f;
            p[3] = 1.0f;
        }
    const MipChain chain(std::move(level0));
    const MipChainTexels chainTexels(chain);
    const std::optional<raster::DirectLevels> direct = raster::DirectLevels::From(chainTexels);
    if (!direct) throw std::runtime_error("kernel benchmark: DirectLevels::From failed");
    const int32_t lambda8 = 128;
    const raster::LevelSelection levels = raster::SelectLevels(lambda8, direct->LevelCount());
    std::vector<raster::FixedTexcoord> coords(kPixels);
    for (size_t k = 0; k < kPixels; ++k) coords[k] = {int64_t(256 * 3 + 41 + 362 * k), int64_t(256 * 400 + 77)};
    std::vector<std::array<float, 4>> samples(kPixels);

    // The rasterizer's batch path: 1024 quads along a row (offsets from an origin at texel
    // (3, 400), D4), step 362/256 texels per pixel (LOD 0.5, trilinear) or 64/256 (magnified:
    // bilinear from level 0), all pixels covered; first the addressing kernel alone on them.
    constexpr size_t kQuads = kPixels / 4;
    struct QuadRow {
        int step;
        std::vector<int32_t> qu, qv;
    };
    std::vector<QuadRow> quadRows;
    for (int step : {362, 64}) {
        QuadRow row{step, std::vector<int32_t>(kPixels + raster::kAddressBlock, 0),
                    std::vector<int32_t>(kPixels + raster::kAddressBlock, 0)};
        for (size_t q = 0; q < kQuads; ++q)
            for (int p = 0; p < 4; ++p) {
                row.qu[4 * q + size_t(p)] = int32_t((2 * int64_t(q) + (p & 1)) * step);
                row.qv[4 * q + size_t(p)] = int32_t((p >> 1) * step);
            }
        quadRows.push_back(std::move(row));
    }
    const int64_t originU = 256 * 3 + 41, originV = 256 * 400 + 77;
    raster::LevelAddressing addressing;
    if (!raster::MakeLevelAddressing(originU, originV, 0, 2048, 1024, 2048, 1024, true, &addressing))
        throw std::runtime_error("kernel benchmark: MakeLevelAddressing declined level 0");
    std::vector<int32_t> addressBuffer(6 * (kPixels + raster::kAddressBlock));
    const size_t stride = kPixels + raster::kAddressBlock;
    const raster::TexelAddresses addresses{addressBuffer.data(),          addressBuffer.data() + stride,
                                           addressBuffer.data() + 2 * stride, addressBuffer.data() + 3 * stride,
                                           addressBuffer.data() + 4 * stride, addressBuffer.data() + 5 * stride};
    std::vector<uint8_t> quadMasks(kQuads, 0xF);
    // The quads tile a frame two rows high left to right (quad q at (2q, 0)): `samples`, rows of
    // 2 kQuads pixels.
    std::vector<int32_t> quadX(kQuads), quadY(kQuads, 0);
    for (size_t q = 0; q < kQuads; ++q) quadX[q] = int32_t(2 * q);
    const raster::QuadPixels quadPixels{samples[0].data(), 8 * kQuads, quadX.data(), quadY.data(),
                                        samples[0].data() + samples[0].size()};

    struct ResetTargets {
        ~ResetTargets() { hwy::SetSupportedTargetsForTest(0); }
    } resetTargets;
    for (int64_t target : hwy::SupportedAndGeneratedTargets()) {
        hwy::SetSupportedTargetsForTest(target);
        const std::string name = hwy::TargetName(target);

        auto coverage = [&](const char* kernel, CoverageRows& rows, const auto& edges) {
            const double ns = BestNsPerPass([&] {
                for (size_t r = 0; r < edges.size(); ++r)
                    raster::QuadRowCoverage(edges[r], rows.quadCount, rows.masks.data() + r * rows.capacity);
            });
            const double nsPerQuad = ns / double(rows.Quads());
            PrintKernel({{"benchmark", "kernel"},
                         {"kernel", kernel},
                         {"target", name},
                         {"triangle", rows.triangle},
                         {"quad_rows", rows.edges.size()},
                         {"quads_per_row", rows.quadCount},
                         {"ns_per_quad", nsPerQuad},
                         {"ns_per_pixel", nsPerQuad / 4},
                         {"checksum", rows.CoveredPixels()}});
        };
        coverage("coverage_int32", smallRows, smallEdges32);
        coverage("coverage_int64", smallRows, smallRows.edges);
        coverage("coverage_int64", largeRows, largeRows.edges);

        // The covered quads of the 120x100 triangle's masks (the last coverage pass's) gathered
        // into arrays, as the rasterizer does per triangle and tile, and their pixels' edge values
        // (its shift is 0): per quad of the bounds, and per covered quad.
        if (raster::TriangleEdgeShift(small) != 0) throw std::runtime_error("kernel benchmark: the 120x100 triangle needs a shift");
        const size_t room = smallRows.Quads() + raster::kMaxQuadsPerVector;
        std::vector<int32_t> quadXs(room), quadYs(room);
        std::vector<uint8_t> keptMasks(room);
        raster::CompactedQuads kept;
        const double nsCompact = BestNsPerPass([&] {
            kept = raster::CompactQuads(smallRows.masks.data(), smallRows.edges.size(), smallRows.quadCount,
                                        smallRows.capacity, smallRows.x0, smallRows.y0, 1920, 1080, quadXs.data(),
                                        quadYs.data(), keptMasks.data());
        });
        if (kept.quads == 0) throw std::runtime_error("kernel benchmark: the 120x100 triangle covers no quad");
        PrintKernel({{"benchmark", "kernel"},
                     {"kernel", "compact_quads"},
                     {"target", name},
                     {"triangle", smallRows.triangle},
                     {"quads", smallRows.Quads()},
                     {"kept_quads", kept.quads},
                     {"ns_per_quad", nsCompact / double(smallRows.Quads())},
                     {"checksum", kept.coveredPixels}});
        std::array<std::vector<int32_t>, 3> pixelEdges;
        for (std::vector<int32_t>& e : pixelEdges) e.assign(4 * kept.quads, 0);
        const raster::QuadEdgeEquations equations = raster::QuadEdgeEquationsOf(small);
        const double nsEdges = BestNsPerPass([&] {
            raster::QuadPixelEdges(equations, quadXs.data(), quadYs.data(), kept.quads, pixelEdges[0].data(),
                                   pixelEdges[1].data(), pixelEdges[2].data());
        });
        int64_t edgeSum = 0;
        for (const std::vector<int32_t>& e : pixelEdges)
            for (const int32_t value : e) edgeSum += value;
        PrintKernel({{"benchmark", "kernel"},
                     {"kernel", "quad_pixel_edges"},
                     {"target", name},
                     {"triangle", smallRows.triangle},
                     {"quads", kept.quads},
                     {"ns_per_quad", nsEdges / double(kept.quads)},
                     {"checksum", edgeSum}});

        const double nsInterpolate = BestNsPerPass([&] {
            raster::InterpolateTexcoords(planes, e32[0].data(), e32[1].data(), e32[2].data(), kPixels, qu.data(),
                                         qv.data());
        });
        int64_t interpolateSum = 0;
        for (size_t k = 0; k < kPixels; ++k) interpolateSum += int64_t(qu[k]) + int64_t(qv[k]);
        PrintKernel({{"benchmark", "kernel"},
                     {"kernel", "interpolate"},
                     {"target", name},
                     {"pixels", kPixels},
                     {"perspective", true},
                     {"ns_per_pixel", nsInterpolate / double(kPixels)},
                     {"checksum", interpolateSum}});

        const double nsSample = BestNsPerPass([&] {
            for (size_t k = 0; k < kPixels; ++k)
                samples[k] = raster::SampleTrilinearFixed(*direct, levels, coords[k], true);
        });
        double sampleSum = 0;
        for (const std::array<float, 4>& c : samples) sampleSum += double(c[0]) + c[1] + c[2] + c[3];
        PrintKernel({{"benchmark", "kernel"},
                     {"kernel", "sample_trilinear"},
                     {"target", name},
                     {"texture", "2048x1024 mip chain"},
                     {"samples", kPixels},
                     {"lambda8", lambda8},
                     {"ns_per_pixel", nsSample / double(kPixels)},
                     {"checksum", sampleSum}});

        bool accepted = true;
        const double nsAddress = BestNsPerPass([&] {
            accepted = raster::AddressTexels(addressing, quadRows[0].qu.data(), quadRows[0].qv.data(), kPixels, addresses);
        });
        if (!accepted) throw std::runtime_error("kernel benchmark: AddressTexels declined its input");
        int64_t addressSum = 0;
        for (size_t k = 0; k < kPixels; ++k) addressSum += addresses.i0[k] + addresses.j1[k] + addresses.alpha[k];
        PrintKernel({{"benchmark", "kernel"},
                     {"kernel", "texel_address"},
                     {"target", name},
                     {"pixels", kPixels},
                     {"ns_per_pixel", nsAddress / double(kPixels)},
                     {"checksum", addressSum}});

        // The LODs and level selections of the same quads (QuadLods), in batches of 48 quads,
        // about what a triangle gives the sampler per tile at 1920x1080.
        constexpr size_t kLodBatch = 48;
        std::vector<int32_t> lambdas(kQuads);
        std::vector<raster::LevelSelection> selections(kQuads);
        const double nsLods = BestNsPerPass([&] {
            for (size_t q = 0; q < kQuads; q += kLodBatch) {
                const size_t n = std::min(kLodBatch, kQuads - q);
                accepted = accepted && raster::QuadLods(quadRows[0].qu.data() + 4 * q, quadRows[0].qv.data() + 4 * q, n,
                                                        0, 12, lambdas.data() + q, selections.data() + q);
            }
        });
        if (!accepted) throw std::runtime_error("kernel benchmark: QuadLods declined its input");
        int64_t lodSum = 0;
        for (size_t q = 0; q < kQuads; ++q) lodSum += lambdas[q] + selections[q].fine + selections[q].delta;
        PrintKernel({{"benchmark", "kernel"},
                     {"kernel", "quad_lods"},
                     {"target", name},
                     {"quads", kQuads},
                     {"batch", kLodBatch},
                     {"ns_per_quad", nsLods / double(kQuads)},
                     {"checksum", lodSum}});

        // The display encode (tonemap/display_kernel.h): ProPhoto -> sRGB, 8-bit dithered, one row.
        std::vector<float> toned(4 * kPixels);
        for (size_t k = 0; k < toned.size(); ++k) toned[k] = k % 4 == 3 ? 1.0f : float((k * 2654435761u) % 2200) / 1000.0f - 0.2f;
        tonemap::DisplayKernel display;
        const color::Mat3 toSrgb = color::ConversionMatrix(color::ProPhoto(), color::Rec709());
        for (size_t k = 0; k < 9; ++k) display.matrix[k] = float(toSrgb[k / 3][k % 3]);
        display.tables = &tonemap::TablesFor(tonemap::EncodingCurve::Srgb);
        std::vector<uint16_t> codes(4 * kPixels);
        const double nsDisplay = BestNsPerPass([&] { tonemap::EncodeRowCodes(display, toned.data(), kPixels, 0, 7, codes.data()); });
        int64_t codeSum = 0;
        for (uint16_t c : codes) codeSum += c;
        PrintKernel({{"benchmark", "kernel"},
                     {"kernel", "display_encode"},
                     {"target", name},
                     {"pixels", kPixels},
                     {"display", "srgb 8-bit dithered"},
                     {"ns_per_pixel", nsDisplay / double(kPixels)},
                     {"checksum", codeSum}});
        // The same codes as the viewer's window takes them: 8-bit RGBA, alpha 255.
        std::vector<uint8_t> window(4 * kPixels);
        const double nsWindow =
            BestNsPerPass([&] { tonemap::EncodeRowRgba8(display, toned.data(), kPixels, 0, 7, 0, window.data()); });
        int64_t windowSum = 0;
        for (uint8_t c : window) windowSum += c;
        PrintKernel({{"benchmark", "kernel"},
                     {"kernel", "display_encode_rgba8"},
                     {"target", name},
                     {"pixels", kPixels},
                     {"display", "srgb 8-bit dithered, window RGBA"},
                     {"ns_per_pixel", nsWindow / double(kPixels)},
                     {"checksum", windowSum}});

        // A sampler per target, as per frame: it decides its filter when it is made.
        const raster::FrameSampler sampler(chainTexels, true, true);
        for (const QuadRow& row : quadRows) {
            raster::FrameSampler::QuadBatch batch;
            batch.originU = originU;
            batch.originV = originV;
            batch.qu = row.qu.data();
            batch.qv = row.qv.data();
            batch.masks = quadMasks.data();
            batch.out = quadPixels;
            batch.quads = kQuads;
            // NaN first: a pass that wrote nothing shows in the checksum.
            for (std::array<float, 4>& c : samples) c.fill(std::numeric_limits<float>::quiet_NaN());
            const double ns = BestNsPerPass([&] { sampler.SampleQuads(batch); });
            double sum = 0;
            for (const std::array<float, 4>& c : samples) sum += double(c[0]) + c[1] + c[2] + c[3];
            PrintKernel({{"benchmark", "kernel"},
                         {"kernel", row.step == 362 ? "sample_quads_trilinear" : "sample_quads_magnified"},
                         {"target", name},
                         {"texture", "2048x1024 mip chain"},
                         {"pixels", kPixels},
                         {"ns_per_pixel", ns / double(kPixels)},
                         {"checksum", sum}});
        }
    }
}
}  // namespace

int main(int argc, char** argv) {
    try {
        const Args args = Parse(argc, argv);
        if (args.Runs("pan")) BenchPan(args);  // first, so that its peak RSS is its own
        if (args.Runs("cache")) BenchCache(args);
        if (args.Runs("kernels")) BenchKernels();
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
