// softcam bench: frame times of one view, with the rasterizer or the exact renderer, in complete
// mode (D1: every tile the frame samples resident), as a table or one JSON line per run.
#include <nlohmann/json.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <optional>

#include "core/error.h"
#include "core/image_io.h"
#include "raster/gl_renderer.h"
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
    std::string mode = "complete";
    int frames = 20;
    int warmup = 2;
    int threads = 0;
    RasterFlags raster;
    int cacheMb = 0;
    HttpFlags http;
    bool json = false;
    bool suite = false;
    bool framesSet = false;
    std::string plot;
};

double Median(std::vector<double> v) {
    if (v.empty()) return 0;
    std::sort(v.begin(), v.end());
    const size_t n = v.size();
    return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

// What one timed case runs: the renderer, the stage and its tone mode, frames and threads.
struct CaseConfig {
    std::string renderer = "raster";
    std::string stage = "raster";
    std::string tonemap = "auto";
    /// complete (every tile loaded first: render's path) or progressive (the viewer's: one pass
    /// draws from the resident tiles and records what it touches; metered from resident tiles).
    std::string mode = "complete";
    int frames = 20, warmup = 2, threads = 0, tileSize = raster::kDefaultTileSize;
};

using Clock = std::chrono::steady_clock;
double MsSince(Clock::time_point t) { return std::chrono::duration<double, std::milli>(Clock::now() - t).count(); }

// Times frames of one view of `scene` and returns the JSON record (ms_per_frame is the median).
nlohmann::json TimeCase(Scene& scene, const std::string& inputName, const ViewSpec& requested, int width, int height,
                        const CaseConfig& c) {
    const ViewSpec spec = ApplyViewLimits(requested, width, height, scene.mapping);
    const View view = ResolveView(spec, width, height, scene.mapping.projection);
    raster::RasterRenderOptions rasterOptions;
    rasterOptions.threads = c.threads;
    rasterOptions.tileSize = c.tileSize;
    raster::ExactOptions exactOptions;
    exactOptions.threads = c.threads;
    // Inside the timed arena (below) the renderers use it, as the viewer's frame does: an arena of
    // their own would split the workers between two.
    raster::RasterRenderOptions rasterInArena = rasterOptions;
    rasterInArena.threads = 0;
    raster::ExactOptions exactInArena = exactOptions;
    exactInArena.threads = 0;
    // The frame stage: statistics, tone and display encode (below: as the viewer runs them).
    tonemap::ToneSettings toneSettings;
    toneSettings.mode = *tonemap::ParseToneMode(c.tonemap);
    tonemap::ExposureController controller(toneSettings);
    const tonemap::ColorPipeline colour = tonemap::ColorPipeline::Create(scene.primaries, tonemap::DisplaySpec{});
    const tonemap::LumaWeights luma = colour.LuminanceWeights();
    // Every stage runs in one arena of --threads workers.
    tbb::task_arena arena(c.threads > 0 ? c.threads : tbb::task_arena::automatic);

    std::vector<double> total, mesh, setup, binning, rasterize, statisticsMs, toneMs, encodeMs;
    raster::RasterFrameStats stats;
    ImageRGBA completeImage;
    const bool frameStage = c.stage == "frame";
    const bool progressive = c.mode == "progressive" && scene.cache && c.renderer == "raster";
    raster::ProgressiveFrame progressiveFrame;
    if (progressive) {
        // Every tile of the view resident first (the viewer at rest), so that each timed frame
        // draws the same complete picture in the viewer's one pass.
        const ImageRGBA loading = RenderScene(scene, view, rasterOptions, nullptr, &stats);
        if (frameStage) (void)MeterFrame(scene, view, loading, luma);  // and the metering's tiles
    }
    ImageRGBA& image = progressive ? progressiveFrame.image : completeImage;
    // The frame stage as the viewer runs it (docs/viewer.md): where the texels are in memory or
    // resident (progressive mode), the metering's texel half runs beside the rendering; the
    // display encode writes the window's 8-bit pixels into a buffer reused across frames.
    // Complete mode over a pyramid meters after rendering, as softcam render does.
    const bool meterBeside = frameStage && (progressive || (c.renderer == "raster" && scene.mips));
    std::vector<uint8_t> window;
    for (int frame = 0; frame < c.warmup + c.frames; ++frame) {
        double statisticsTime = 0, toneTime = 0, encodeTime = 0;
        const auto t0 = Clock::now();
        arena.execute([&] {
            std::optional<TexelMeterBeside> meter;
            if (meterBeside) meter.emplace(scene, view, luma);
            if (progressive) {
                raster::RenderRasterProgressiveInto(*scene.cache, scene.mapping, view, rasterInArena, progressiveFrame,
                                                    &stats);
                if (!progressiveFrame.complete) throw std::logic_error("bench: a progressive frame lacks tiles");
            } else if (c.renderer == "raster" && scene.mips) {
                // In-memory texels: one frame buffer reused, and the view histograms counted tile
                // by tile as the frame is drawn, as the viewer does.
                raster::RasterRenderOptions frameOptions = rasterInArena;
                if (meter) meter->CountViewWhileRendering(frameOptions, view.width, view.height);
                raster::RenderRasterInto(MipChainTexels(*scene.mips), scene.mapping, view, frameOptions, image, &stats);
            } else {
                image = c.renderer == "raster" ? RenderScene(scene, view, rasterInArena, nullptr, &stats)
                                               : RenderScene(scene, view, exactInArena);
            }
            if (!frameStage) return;
            const auto s0 = Clock::now();
            const tonemap::ExposureStatistics exposure =
                tonemap::AnalyseHistograms(meter ? meter->Finish(image) : MeterFrame(scene, view, image, luma));
            const tonemap::ToneParameters params = controller.Update(exposure, frame / 60.0);
            statisticsTime = MsSince(s0);
            const auto m0 = Clock::now();
            tonemap::ApplyTone(image, params, luma);
            toneTime = MsSince(m0);
            const auto e0 = Clock::now();
            window.resize(image.PixelCount() * 4);
            colour.EncodeRgba8(image, window.data());
            encodeTime = MsSince(e0);
            if (image.Width() != width) throw std::logic_error("bench: unexpected frame size");
        });
        const double ms = MsSince(t0);
        if (frame < c.warmup) continue;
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
    const bool raster = c.renderer == "raster";
    const auto stage = [](bool on, double v) { return on ? nlohmann::json(v) : nlohmann::json(nullptr); };
    nlohmann::json j = {
        {"bench", "softcam"},
        {"input", inputName},
        {"renderer", c.renderer},
        {"stage", c.stage},
        {"mode", progressive ? "progressive" : "complete"},
        {"width", width},
        {"height", height},
        {"view", spec.ToString()},
        {"frames", c.frames},
        {"threads", c.threads},
        {"tile_size", c.tileSize},
        {"simd_target", raster::ActiveSimdTarget()},
        {"ms_per_frame", msPerFrame},
        {"ms_min", *std::min_element(total.begin(), total.end())},
        {"mpix_per_s", double(width) * height / (msPerFrame * 1e3)},
        {"fps", 1000.0 / msPerFrame},
        {"tonemap", frameStage ? nlohmann::json(c.tonemap) : nlohmann::json(nullptr)},
        // Per-stage medians in ms; statistics (metering: histograms and their analysis; with
        // metering_beside_render only what is left of it after rendering: the wait for the texel
        // half, the view histograms (for in-memory texels counted during the raster stage, so
        // only their sum here), the analysis), tone and display encode (the built-in sRGB
        // display, dithered to 8 bits, into the window's 8-bit pixels) with --stage frame only.
        {"metering_beside_render", frameStage ? nlohmann::json(meterBeside) : nlohmann::json(nullptr)},
        {"stages_ms",
         {{"mesh", stage(raster, Median(mesh))},
          {"setup", stage(raster, Median(setup))},
          {"binning", stage(raster, Median(binning))},
          {"raster_sampling", stage(raster, Median(rasterize))},
          {"statistics", stage(frameStage, Median(statisticsMs))},
          {"tone", stage(frameStage, Median(toneMs))},
          {"display_encode", stage(frameStage, Median(encodeMs))}}},
    };
    if (raster) {
        j["triangles"] = stats.setupTriangles;
        j["mesh_triangles"] = stats.meshTriangles;
    }
    return j;
}

// Times the GL path on the same view: the CPU's snapped mesh (built once, outside the timing) drawn
// and read back as a float frame per frame. The scene's levels must already be uploaded.
nlohmann::json TimeGlCase(gl::GlRenderer& renderer, Scene& scene, const std::string& inputName, const ViewSpec& requested,
                          int width, int height, int frames, int warmup) {
    const ViewSpec spec = ApplyViewLimits(requested, width, height, scene.mapping);
    const View view = ResolveView(spec, width, height, scene.mapping.projection);
    const raster::SnappedMesh mesh = raster::BuildSnappedMesh(scene.mapping, view);
    std::vector<double> total;
    for (int frame = 0; frame < warmup + frames; ++frame) {
        const auto t0 = Clock::now();
        const ImageRGBA image = renderer.Draw(mesh, width, height, {});
        const double ms = MsSince(t0);
        if (frame >= warmup) total.push_back(ms);
    }
    const double msPerFrame = Median(total);
    return {{"bench", "gl"},
            {"input", inputName},
            {"renderer", "gl"},
            {"gl_renderer", renderer.Info().renderer},
            {"lp_num_threads", renderer.Info().lpNumThreads},
            {"width", width},
            {"height", height},
            {"view", spec.ToString()},
            {"frames", frames},
            {"triangles", mesh.triangles.size()},
            {"ms_per_frame", msPerFrame},
            {"mpix_per_s", double(width) * height / (msPerFrame * 1e3)},
            {"fps", 1000.0 / msPerFrame}};
}

void PrintCase(const nlohmann::json& j) {
    std::printf("softcam bench: %s, %dx%d, %s renderer, %s stage, %s, %d frames, threads %d, tile %d, SIMD %s\n",
                j["input"].get<std::string>().c_str(), j["width"].get<int>(), j["height"].get<int>(),
                j["renderer"].get<std::string>().c_str(), j["stage"].get<std::string>().c_str(),
                j["view"].get<std::string>().c_str(), j["frames"].get<int>(), j["threads"].get<int>(),
                j["tile_size"].get<int>(), j["simd_target"].get<std::string>().c_str());
    std::printf("  %.2f ms per frame (median), %.1f Mpx/s\n", j["ms_per_frame"].get<double>(), j["mpix_per_s"].get<double>());
    const nlohmann::json& st = j["stages_ms"];
    if (j.contains("triangles")) {
        std::printf("  mesh %.2f ms, setup %.2f ms, binning %.2f ms, raster+sampling %.2f ms; %zu triangles\n",
                    st["mesh"].get<double>(), st["setup"].get<double>(), st["binning"].get<double>(),
                    st["raster_sampling"].get<double>(), j["triangles"].get<size_t>());
    }
    if (!st["statistics"].is_null()) {
        std::printf("  %s: statistics %.2f ms, tone %.2f ms, display encode %.2f ms\n",
                    j["tonemap"].get<std::string>().c_str(), st["statistics"].get<double>(), st["tone"].get<double>(),
                    st["display_encode"].get<double>());
    }
}

// --suite: the standard set (docs/benchmarks.md "The suite"). Cases run one after another and
// print as they finish; every record also goes to the JSON lines and the plot.
struct SuiteInput {
    std::string name, path;
    InputMappingOptions mapping;
};

struct SuiteRow {
    std::string group, label;
    nlohmann::json record;
};

void PrintSuiteRow(const SuiteRow& row) {
    const nlohmann::json& j = row.record;
    if (j.contains("skipped")) {
        std::printf("%-6s %-44s skipped: %s\n", row.group.c_str(), row.label.c_str(), j["skipped"].get<std::string>().c_str());
        return;
    }
    std::printf("%-6s %-44s %-6s %9.2f ms %8.1f Mpx/s", row.group.c_str(), row.label.c_str(),
                j["renderer"].get<std::string>().c_str(), j["ms_per_frame"].get<double>(), j["mpix_per_s"].get<double>());
    if (j.contains("cpu_over_gl")) std::printf("  CPU/GL %.2f", j["cpu_over_gl"].get<double>());
    std::printf("\n");
    std::fflush(stdout);
}

std::string XmlEscape(const std::string& s) {
    std::string out;
    for (char ch : s) {
        if (ch == '<') out += "&lt;";
        else if (ch == '>') out += "&gt;";
        else if (ch == '&') out += "&amp;";
        else out += ch;
    }
    return out;
}

// Throughput by case as horizontal bars (CPU blue, GL orange), one per timed record.
void WritePlot(const std::string& path, const std::vector<SuiteRow>& rows, const std::string& title) {
    std::vector<const SuiteRow*> timed;
    double peak = 1;
    for (const SuiteRow& r : rows) {
        if (r.record.contains("skipped")) continue;
        timed.push_back(&r);
        peak = std::max(peak, r.record["mpix_per_s"].get<double>());
    }
    const int barHeight = 14, gap = 4, left = 420, barWidth = 520, top = 40;
    const int height = top + int(timed.size()) * (barHeight + gap) + 40;
    std::string svg = "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" + std::to_string(left + barWidth + 120) +
                      "\" height=\"" + std::to_string(height) + "\" font-family=\"sans-serif\" font-size=\"11\">\n";
    svg += "<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n";
    svg += "<text x=\"10\" y=\"20\" font-size=\"14\">" + XmlEscape(title) + "</text>\n";
    char buffer[512];
    for (size_t k = 0; k < timed.size(); ++k) {
        const nlohmann::json& j = timed[k]->record;
        const double mpix = j["mpix_per_s"].get<double>();
        const int y = top + int(k) * (barHeight + gap);
        const bool glRow = j["renderer"] == "gl";
        std::snprintf(buffer, sizeof buffer,
                      "<text x=\"%d\" y=\"%d\" text-anchor=\"end\">%s %s</text>"
                      "<rect x=\"%d\" y=\"%d\" width=\"%.1f\" height=\"%d\" fill=\"%s\"/>"
                      "<text x=\"%.1f\" y=\"%d\">%.1f</text>\n",
                      left - 6, y + barHeight - 3, XmlEscape(timed[k]->group).c_str(), XmlEscape(timed[k]->label).c_str(),
                      left, y, barWidth * mpix / peak, barHeight, glRow ? "#e8871e" : "#2f6db5",
                      left + barWidth * mpix / peak + 4, y + barHeight - 3, mpix);
        svg += buffer;
    }
    std::snprintf(buffer, sizeof buffer, "<text x=\"%d\" y=\"%d\">Mpx/s (median frame); blue: softcam CPU, orange: GL path</text>\n",
                  left, height - 12);
    svg += buffer;
    svg += "</svg>\n";
    WriteTextFile(path, svg, "plot");
}

void RunSuite(const BenchArgs& a) {
    if (!a.input.empty()) throw UsageError("--suite runs its own inputs; leave out INPUT (" + a.input + ")");
    const auto suiteStart = Clock::now();
    const int frames = a.framesSet ? a.frames : 10;
    const int warmup = std::min(a.warmup, 1);  // the suite's cases warm up once at most
    std::vector<SuiteInput> inputs = {{"sample", std::string(SOFTCAM_DATA_DIR) + "/sample-courtyard.exr", {}},
                                      {"sphere-16k", "procedural:16384x8192", {}},
                                      {"planar-1tpx", "procedural:1048576x1048576", {}}};
    if (!a.plot.empty()) RefuseToOverwriteInputs(a.plot, {inputs[0].path});
    inputs[2].mapping.projection = "planar";
    inputs[2].mapping.hfov = 90;
    const char* const lenses[] = {"perspective", "cylindrical", "spherical", "fisheye"};
    const double fovs[] = {60, 150, 300};
    const char* const tones[] = {"fixed", "auto", "compressive"};
    const std::pair<int, int> sizes[] = {{1280, 720}, {1920, 1080}, {3840, 2160}};
    std::vector<SuiteRow> rows;
    const auto emit = [&](SuiteRow row) {
        row.record["group"] = row.group;
        if (a.json) {
            std::printf("%s\n", row.record.dump().c_str());
            std::fflush(stdout);
        } else {
            PrintSuiteRow(row);
        }
        rows.push_back(std::move(row));
    };
    const auto viewOf = [](const char* lens, double fov) {
        ViewSpec v = ViewSpec::Parse(std::string("lens=") + lens);
        v.fov = fov;
        return v;
    };
    CaseConfig frame;
    frame.stage = "frame";
    frame.frames = frames, frame.warmup = warmup, frame.threads = a.threads, frame.tileSize = a.raster.tileSize;
    if (!a.json) {
        std::printf("softcam bench --suite: %d frames per case after %d warm-up, SIMD %s\n", frames, warmup,
                    raster::ActiveSimdTarget().c_str());
        std::printf("%-6s %-44s %-6s %12s %14s\n", "group", "case", "path", "median", "throughput");
    }

    // Every input, lens and field of view: the full frame (auto exposure) at 1920x1080.
    for (const SuiteInput& input : inputs) {
        Scene scene = LoadScene(input.path, input.mapping);
        for (const char* lens : lenses) {
            for (double fov : fovs) {
                char label[160];
                std::snprintf(label, sizeof label, "%s %s %g 1920x1080", input.name.c_str(), lens, fov);
                if (std::string(lens) == "perspective" && fov >= 180) {
                    emit({"lens", label, {{"skipped", "a perspective lens cannot show 180 degrees or more"}}});
                    continue;
                }
                emit({"lens", label, TimeCase(scene, input.name, viewOf(lens, fov), 1920, 1080, frame)});
            }
        }
    }
    Scene sample = LoadScene(inputs[0].path, inputs[0].mapping);
    // Each tone mode, the full frame.
    for (const char* tone : tones) {
        CaseConfig c = frame;
        c.tonemap = tone;
        emit({"tone", std::string("sample perspective 90 1920x1080 ") + tone,
              TimeCase(sample, "sample", viewOf("perspective", 90), 1920, 1080, c)});
    }
    // Each size with 1 and 2 threads.
    for (const auto& [w, h] : sizes) {
        for (int threads : {1, 2}) {
            CaseConfig c = frame;
            c.threads = threads;
            char label[160];
            std::snprintf(label, sizeof label, "sample perspective 90 %dx%d, %d thread%s", w, h, threads, threads > 1 ? "s" : "");
            emit({"size", label, TimeCase(sample, "sample", viewOf("perspective", 90), w, h, c)});
        }
    }
    // The GL path beside the CPU's raster stage, same mesh, same levels (docs/gpu-validation.md).
    std::vector<double> ratios;
    std::unique_ptr<gl::GlRenderer> renderer;
    std::string glProblem;
    if (!std::getenv("LP_NUM_THREADS")) setenv("LP_NUM_THREADS", "2", 1);  // llvmpipe reads it at context creation
    if (!std::getenv("GALLIVM_PERF")) setenv("GALLIVM_PERF", "", 1);
    try {
        renderer = std::make_unique<gl::GlRenderer>();
        renderer->UploadTexture(sample.mips->RoundedToHalf(), sample.mapping.WrapU());
    } catch (const Error& e) {
        glProblem = e.what();
        renderer.reset();
    }
    for (const char* lens : lenses) {
        for (double fov : fovs) {
            if (std::string(lens) == "perspective" && fov >= 180) continue;
            char label[160];
            std::snprintf(label, sizeof label, "sample %s %g 1920x1080", lens, fov);
            if (!renderer) {
                emit({"gl", label, {{"skipped", glProblem}}});
                continue;
            }
            CaseConfig c = frame;
            c.stage = "raster";
            c.threads = 2;
            nlohmann::json cpu = TimeCase(sample, "sample", viewOf(lens, fov), 1920, 1080, c);
            nlohmann::json g = TimeGlCase(*renderer, sample, "sample", viewOf(lens, fov), 1920, 1080, frames, warmup);
            const double ratio = cpu["mpix_per_s"].get<double>() / g["mpix_per_s"].get<double>();
            ratios.push_back(ratio);
            cpu["cpu_over_gl"] = ratio;
            emit({"gl", label, std::move(cpu)});
            emit({"gl", label, std::move(g)});
        }
    }
    const double seconds = MsSince(suiteStart) / 1000.0;
    nlohmann::json summary = {{"bench", "suite"}, {"seconds", seconds}, {"cases", rows.size()}, {"frames", frames},
                              {"simd_target", raster::ActiveSimdTarget()}};
    if (!ratios.empty()) {
        summary["gl_renderer"] = renderer->Info().renderer;
        summary["lp_num_threads"] = renderer->Info().lpNumThreads;
        summary["cpu_over_gl_median"] = Median(ratios);
        summary["cpu_over_gl_min"] = *std::min_element(ratios.begin(), ratios.end());
        summary["cpu_over_gl_max"] = *std::max_element(ratios.begin(), ratios.end());
    } else {
        summary["gl"] = glProblem;
    }
    if (a.json) {
        std::printf("%s\n", summary.dump().c_str());
    } else {
        std::printf("suite: %zu cases in %.1f s", rows.size(), seconds);
        if (!ratios.empty()) {
            std::printf("; CPU/%s throughput ratio (2 threads each): median %.2f, range %.2f-%.2f",
                        renderer->Info().renderer.c_str(), Median(ratios), summary["cpu_over_gl_min"].get<double>(),
                        summary["cpu_over_gl_max"].get<double>());
        } else {
            std::printf("; GL path not measured: %s", glProblem.c_str());
        }
        std::printf("\n");
    }
    if (!a.plot.empty()) WritePlot(a.plot, rows, "softcam bench --suite (" + raster::ActiveSimdTarget() + ")");
}

void RunBench(const BenchArgs& a) {
    if (a.suite) return RunSuite(a);
    if (a.input.empty()) throw UsageError("bench needs an INPUT (or --suite)");
    if (!a.plot.empty()) throw UsageError("--plot goes with --suite");
    int width = 0, height = 0;
    ParseSize(a.size, "--size", &width, &height);
    const ViewSpec spec = a.camera.Spec();
    if (a.frames < 1) throw UsageError("--frames must be at least 1");
    ApplyRasterFlags(a.raster);
    SceneOptions sceneOptions;
    sceneOptions.cacheBytes = uint64_t(a.cacheMb) << 20;
    sceneOptions.remote = a.http.Options();
    Scene scene = LoadScene(a.input, a.mapping, sceneOptions);
    CaseConfig c;
    c.renderer = a.renderer, c.stage = a.stage, c.tonemap = a.tonemap, c.mode = a.mode;
    c.frames = a.frames, c.warmup = a.warmup, c.threads = a.threads, c.tileSize = a.raster.tileSize;
    const nlohmann::json j = TimeCase(scene, a.input, spec, width, height, c);
    if (a.json) {
        std::printf("%s\n", j.dump().c_str());
    } else {
        PrintCase(j);
    }
}

}  // namespace

void AddBenchCommand(CLI::App& app) {
    auto args = std::make_shared<BenchArgs>();
    CLI::App* c = app.add_subcommand("bench", "Time frames of one view (complete mode, median of N after a warm-up)");
    c->footer("Prints ms_per_frame (median), mpix_per_s and per-stage times; --json prints one JSON line.\n"
              "Exit codes: 0 success, 1 I/O or data error, 2 bad flag or value.");
    c->add_option("input", args->input, "Input image or pyramid (not with --suite)");
    c->add_flag("--suite", args->suite,
                "Run the standard set: the sample, a 16K procedural sphere and a terapixel procedural planar image; "
                "each lens at fov 60, 150, 300; each tone mode; 1280x720, 1920x1080, 3840x2160 with 1 and 2 threads; "
                "the GL path beside the CPU (their throughput ratio)");
    c->add_option("--plot", args->plot, "With --suite: write throughput by case as an SVG bar chart");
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
                  "raster (render only) or frame (render, statistics, tone and display encode to 8-bit window "
                  "pixels: the viewer's full frame)")
        ->check(CLI::IsMember({"raster", "frame"}))->capture_default_str();
    c->add_option("--mode", args->mode,
                  "A pyramid's frames: complete (every tile loaded first, as render draws) or progressive (the "
                  "viewer's one pass over the resident tiles, recording what it touches; its tiles loaded before "
                  "the timing)")
        ->check(CLI::IsMember({"complete", "progressive"}))->capture_default_str();
    c->add_option("--tonemap", args->tonemap, "The frame stage's tone mode")
        ->check(CLI::IsMember({"fixed", "auto", "compressive"}))->capture_default_str();
    c->add_option("--frames", args->frames, "Timed frames (--suite: 10 unless given)")
        ->check(CLI::Range(1, 100000))
        ->capture_default_str()
        ->each([args](const std::string&) { args->framesSet = true; });
    c->add_option("--warmup", args->warmup, "Untimed frames first")->check(CLI::Range(0, 1000))->capture_default_str();
    c->add_option("--threads", args->threads, "Worker threads (0 = all cores)")->check(CLI::Range(0, 1024));
    AddRasterOptions(c, &args->raster);
    AddHttpOptions(c, &args->http);
    c->add_option("--cache-mb", args->cacheMb, "Tile cache budget in MiB (0 = default)")->check(CLI::Range(0, 1 << 20));
    c->add_flag("--json", args->json, "Print one JSON line");
    c->callback([args] { RunBench(*args); });
}

}  // namespace softcam::cli
