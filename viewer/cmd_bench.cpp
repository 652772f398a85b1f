// softcam bench: frame times of one view, with the rasterizer or the exact renderer, in complete
// mode (D1: every tile the frame samples resident), as a table or one JSON line per run.
#include <nlohmann/json.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <memory>

#include "core/error.h"
#include "raster/simd.h"
#include <tbb/task_arena.h>

#include "tonemap/color_pipeline.h"
#include "tonemap/exposure.h"
#include "viewer/cli_common.h"
#include "viewer/pipeline.h"

namespace softcam::cli {

namespace {

struct BenchArgs {
    std::string input;
    std::string size = "1920x1080";
    CameraFlags camera;
    InputMappingOptions mapping;
    std::string renderer = "raster";
    std::string stage = "raster";
    std::string tonemap = "auto";
    int frames = 20;
    int warmup = 2;
    int threads = 0;
    RasterFlags raster;
    int cacheMb = 0;
    bool json = false;
};

double Median(std::vector<double> v) {
    if (v.empty()) return 0;
    std::sort(v.begin(), v.end());
    const size_t n = v.size();
    return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

void RunBench(const BenchArgs& a) {
    int width = 0, height = 0;
    ParseSize(a.size, "--size", &width, &height);
    ViewSpec spec = a.camera.Spec();
    if (a.frames < 1) throw UsageError("--frames must be at least 1");
    ApplyRasterFlags(a.raster);

    SceneOptions sceneOptions;
    sceneOptions.cacheBytes = uint64_t(a.cacheMb) << 20;
    Scene scene = LoadScene(a.input, a.mapping, sceneOptions);
    const View view = ResolveView(ApplyViewLimits(spec, width, height, scene.mapping), width, height,
                                  scene.mapping.projection);

    raster::RasterRenderOptions rasterOptions;
    rasterOptions.threads = a.threads;
    rasterOptions.tileSize = a.raster.tileSize;
    raster::ExactOptions exactOptions;
    exactOptions.threads = a.threads;
    // The frame stage: statistics, tone and display encode as the render command runs them.
    tonemap::ToneSettings toneSettings;
    toneSettings.mode = *tonemap::ParseToneMode(a.tonemap);
    tonemap::ExposureController controller(toneSettings);
    const tonemap::ColorPipeline colour = tonemap::ColorPipeline::Create(scene.primaries, tonemap::DisplaySpec{});
    const tonemap::LumaWeights luma = colour.LuminanceWeights();
    // Every stage runs in one arena of --threads workers.
    tbb::task_arena arena(a.threads > 0 ? a.threads : tbb::task_arena::automatic);

    using Clock = std::chrono::steady_clock;
    auto since = [](Clock::time_point t) { return std::chrono::duration<double, std::milli>(Clock::now() - t).count(); };
    std::vector<double> total, mesh, setup, binning, rasterize, statisticsMs, toneMs, encodeMs;
    raster::RasterFrameStats stats;
    ImageRGBA image;
    for (int frame = 0; frame < a.warmup + a.frames; ++frame) {
        double statisticsTime = 0, toneTime = 0, encodeTime = 0;
        const auto t0 = Clock::now();
        arena.execute([&] {
            if (a.renderer == "raster" && scene.mips) {
                // In-memory texels: one frame buffer reused, as the viewer does.
                raster::RenderRasterInto(MipChainTexels(*scene.mips), scene.mapping, view, rasterOptions, image, &stats);
            } else {
                image = a.renderer == "raster" ? RenderScene(scene, view, rasterOptions, nullptr, &stats)
                                               : RenderScene(scene, view, exactOptions);
            }
            if (a.stage != "frame") return;
            const auto s0 = Clock::now();
            const tonemap::ExposureStatistics exposure = tonemap::AnalyseHistograms(MeterFrame(scene, view, image, luma));
            const tonemap::ToneParameters params = controller.Update(exposure, frame / 60.0);
            statisticsTime = since(s0);
            const auto m0 = Clock::now();
            tonemap::ApplyTone(image, params, luma);
            toneTime = since(m0);
            const auto e0 = Clock::now();
            const PngImage png = colour.Encode(image);
            encodeTime = since(e0);
            if (png.width != width) throw std::logic_error("bench: unexpected frame size");
        });
        const double ms = since(t0);
        if (frame < a.warmup) continue;
        total.push_back(ms);
        mesh.push_back(stats.meshMs);
        setup.push_back(stats.setupMs);
        binning.push_back(stats.binMs);
        rasterize.push_back(stats.rasterMs);
        statisticsMs.push_back(statisticsTime);
        toneMs.push_back(toneTime);
        encodeMs.push_back(encodeTime);
    }
    const double msPerFrame = Median(total);
    const double mpix = double(width) * height / (msPerFrame * 1e3);
    const bool raster = a.renderer == "raster";
    nlohmann::json j = {
        {"bench", "softcam"},
        {"input", a.input},
        {"renderer", a.renderer},
        {"stage", a.stage},
        {"width", width},
        {"height", height},
        {"view", spec.ToString()},
        {"frames", a.frames},
        {"threads", a.threads},
        {"tile_size", a.raster.tileSize},
        {"simd_target", raster::ActiveSimdTarget()},
        {"ms_per_frame", msPerFrame},
        {"ms_min", *std::min_element(total.begin(), total.end())},
        {"mpix_per_s", mpix},
        {"fps", 1000.0 / msPerFrame},
        {"tonemap", a.stage == "frame" ? nlohmann::json(a.tonemap) : nlohmann::json(nullptr)},
        // Per-stage medians in ms; statistics (metering: histograms and their analysis), tone and
        // display encode (the built-in sRGB display, dithered to 8 bits) with --stage frame only.
        {"stages_ms",
         {{"mesh", raster ? nlohmann::json(Median(mesh)) : nlohmann::json(nullptr)},
          {"setup", raster ? nlohmann::json(Median(setup)) : nlohmann::json(nullptr)},
          {"binning", raster ? nlohmann::json(Median(binning)) : nlohmann::json(nullptr)},
          {"raster_sampling", raster ? nlohmann::json(Median(rasterize)) : nlohmann::json(nullptr)},
          {"statistics", a.stage == "frame" ? nlohmann::json(Median(statisticsMs)) : nlohmann::json(nullptr)},
          {"tone", a.stage == "frame" ? nlohmann::json(Median(toneMs)) : nlohmann::json(nullptr)},
          {"display_encode", a.stage == "frame" ? nlohmann::json(Median(encodeMs)) : nlohmann::json(nullptr)}}},
    };
    if (raster) {
        j["triangles"] = stats.setupTriangles;
        j["mesh_triangles"] = stats.meshTriangles;
    }
    if (a.json) {
        std::printf("%s\n", j.dump().c_str());
        return;
    }
    std::printf("softcam bench: %s, %dx%d, %s renderer, %s stage, %s, %d frames, threads %d, tile %d, SIMD %s\n",
                a.input.c_str(), width, height, a.renderer.c_str(), a.stage.c_str(), spec.ToString().c_str(),
                a.frames, a.threads, a.raster.tileSize, raster::ActiveSimdTarget().c_str());
    std::printf("  %.2f ms per frame (median), %.1f Mpx/s\n", msPerFrame, mpix);
    if (raster) {
        std::printf("  mesh %.2f ms, setup %.2f ms, binning %.2f ms, raster+sampling %.2f ms; %zu triangles\n",
                    Median(mesh), Median(setup), Median(binning), Median(rasterize), stats.setupTriangles);
    }
    if (a.stage == "frame") {
        std::printf("  %s: statistics %.2f ms, tone %.2f ms, display encode %.2f ms\n", a.tonemap.c_str(),
                    Median(statisticsMs), Median(toneMs), Median(encodeMs));
    }
}

}  // namespace

void AddBenchCommand(CLI::App& app) {
    auto args = std::make_shared<BenchArgs>();
    CLI::App* c = app.add_subcommand("bench", "Time frames of one view (complete mode, median of N after a warm-up)");
    c->footer("Prints ms_per_frame (median), mpix_per_s and per-stage times; --json prints one JSON line.\n"
              "Exit codes: 0 success, 1 I/O or data error, 2 bad flag or value.");
    c->add_option("input", args->input, "Input image or pyramid")->required();
    c->add_option("--size", args->size, "Frame size WxH")->capture_default_str();
    c->add_option("--view", args->camera.view, "The whole camera (as softcam render --view)");
    c->add_option("--lens", args->camera.lens, "Output lens")
        ->check(CLI::IsMember({"auto", "perspective", "cylindrical", "spherical", "fisheye"}));
    c->add_option("--fov", args->camera.fov, "Field of view in degrees");
    c->add_option("--yaw", args->camera.yaw, "Yaw in degrees");
    c->add_option("--pitch", args->camera.pitch, "Pitch in degrees");
    AddInputMappingOptions(c, &args->mapping);
    c->add_option("--renderer", args->renderer, "raster or exact")
        ->check(CLI::IsMember({"raster", "exact"}))->capture_default_str();
    c->add_option("--stage", args->stage,
                  "raster (render only) or frame (render, statistics, tone and display encode: the full frame)")
        ->check(CLI::IsMember({"raster", "frame"}))->capture_default_str();
    c->add_option("--tonemap", args->tonemap, "The frame stage's tone mode")
        ->check(CLI::IsMember({"fixed", "auto", "compressive"}))->capture_default_str();
    c->add_option("--frames", args->frames, "Timed frames")->check(CLI::Range(1, 100000))->capture_default_str();
    c->add_option("--warmup", args->warmup, "Untimed frames first")->check(CLI::Range(0, 1000))->capture_default_str();
    c->add_option("--threads", args->threads, "Worker threads (0 = all cores)")->check(CLI::Range(0, 1024));
    AddRasterOptions(c, &args->raster);
    c->add_option("--cache-mb", args->cacheMb, "Tile cache budget in MiB (0 = default)")->check(CLI::Range(0, 1 << 20));
    c->add_flag("--json", args->json, "Print one JSON line");
    c->callback([args] { RunBench(*args); });
}

}  // namespace softcam::cli
