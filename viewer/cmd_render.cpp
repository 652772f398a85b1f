// softcam render: one view of an input, written as PNG (display-referred) or EXR (scene-referred).
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <optional>
#include <nlohmann/json.hpp>
#include <sstream>

#include "core/error.h"
#include "core/image_io.h"
#include "core/math.h"
#include "raster/exact_renderer.h"
#include "raster/gl_renderer.h"
#include "raster/mesh_renderer.h"
#include "tonemap/color_pipeline.h"
#include "tonemap/exposure.h"
#include "tonemap/hud.h"
#include "tonemap/statistics.h"
#include "viewer/cli_common.h"
#include "viewer/display_flags.h"
#include "viewer/pipeline.h"

namespace softcam::cli {

namespace {

struct RenderArgs {
    std::string input;
    std::string output;
    std::string size = "1280x720";
    CameraFlags camera;
    InputMappingOptions mapping;
    std::string renderer = "raster";
    RasterFlags raster;
    std::vector<std::string> debug;
    std::string footprint = "gpu";
    bool bilinear = false;
    int threads = 0;
    int cacheMb = 0;
    HttpFlags http;
    std::string tonemap = "fixed";
    std::optional<double> exposure, white, evBias;
    double whiteOctaves = 5, snapCap = 2;
    std::string statsPath;
    int frames = 0;
    double dt = 1.0 / 30;
    std::optional<std::string> path;
    int lockAfter = 0;
    bool hud = false;
    DisplayFlags display;
    bool floatExr = false;
    bool quiet = false;
    std::vector<float> background = {0, 0, 0};
};

/// One keyframe of --path: yaw, pitch and fov in degrees.
struct PathKey {
    double yaw = 0, pitch = 0, fov = 90;
};

std::vector<PathKey> ParsePath(const std::string& text) {
    std::vector<PathKey> keys;
    std::stringstream all(text);
    std::string item;
    while (std::getline(all, item, ';')) {
        if (item.find_first_not_of(" \t") == std::string::npos) continue;
        std::stringstream s(item);
        PathKey k;
        char comma1 = 0, comma2 = 0;
        if (!(s >> k.yaw >> comma1 >> k.pitch >> comma2 >> k.fov) || comma1 != ',' || comma2 != ',' ||
            !(s >> std::ws).eof() || !std::isfinite(k.yaw + k.pitch + k.fov)) {
            throw UsageError("--path expects \"yaw,pitch,fov;yaw,pitch,fov;...\" in degrees, got '" + item + "'");
        }
        keys.push_back(k);
    }
    if (keys.empty()) throw UsageError("--path holds no keyframe");
    return keys;
}

/// Frame i of n along the keyframes, linear in each angle, the keyframes evenly spaced.
PathKey AlongPath(const std::vector<PathKey>& keys, int i, int n) {
    if (keys.size() == 1 || n <= 1) return keys.front();
    const double s = double(i) * double(keys.size() - 1) / double(n - 1);
    const size_t k = std::min(size_t(s), keys.size() - 2);
    const double t = s - double(k);
    auto mix = [t](double a, double b) { return a + t * (b - a); };
    return {mix(keys[k].yaw, keys[k + 1].yaw), mix(keys[k].pitch, keys[k + 1].pitch), mix(keys[k].fov, keys[k + 1].fov)};
}

/// OUT.png -> OUT.0007.png for frame 7 of a sequence (at least four digits).
std::string SequencePath(const std::string& output, int frame, int frames) {
    const std::filesystem::path out(output);
    const int digits = std::max(4, int(std::to_string(frames - 1).size()));
    std::string number = std::to_string(frame);
    number.insert(0, size_t(digits) - std::min(number.size(), size_t(digits)), '0');
    return (out.parent_path() / (out.stem().string() + "." + number + out.extension().string())).string();
}

/// A histogram as {"first_bin", "counts"}: the bins from the first to the last non-zero one.
template <typename Counts>
nlohmann::json HistogramJson(const Counts& counts) {
    size_t first = 0, last = counts.size();
    while (first < last && counts[first] == 0) ++first;
    while (last > first && counts[last - 1] == 0) --last;
    nlohmann::json values = nlohmann::json::array();
    for (size_t b = first; b < last; ++b) values.push_back(counts[b]);
    return {{"first_bin", first}, {"counts", values}};
}

/// --stats: what the frame's metering found and what the tone stage applied (linear luminance
/// unless a name says log2; histogram bins are 1/16 stop from 2^-32, tonemap/histogram.h).
nlohmann::json StatisticsJson(int frame, double time, const std::string& view, const tonemap::FrameHistograms& h,
                              const tonemap::ExposureStatistics& s, const tonemap::ToneParameters& p) {
    nlohmann::json modes = nlohmann::json::array();
    for (const tonemap::HistogramMode& m : s.modes) {
        modes.push_back({{"low", dmath::Exp2(m.lowLog2)}, {"high", dmath::Exp2(m.highLog2)}, {"low_log2", m.lowLog2},
                         {"high_log2", m.highLog2}, {"mass", m.mass}});
    }
    const double lMax = 1.0 / p.finalScale;
    return {
        {"frame", frame},
        {"time", time},
        {"view", view},
        {"tonemap", tonemap::ToString(p.mode)},
        {"empty", s.empty},
        {"metered", p.metered},
        {"locked", p.locked},
        {"median", s.median},
        {"range_min", s.rangeMin},
        {"range_max", s.rangeMax},
        {"context_from_view", s.contextFromView},
        {"g_min", s.gMin},
        {"dark_weighting", s.darkWeighting},
        {"modes", modes},
        {"zone", p.target.zone},
        {"l_max0", p.target.lMax0},
        {"l_max", lMax},
        {"scale", p.target.scale},
        {"finalscale", p.finalScale},
        {"c", p.contrast},
        {"l_white", p.lWhite},
        {"l_white_scene", p.lWhite * lMax},
        {"view_level", h.plan.viewLevel},
        {"context_level", h.plan.contextLevel},
        {"histograms",
         {{"bins_per_stop", tonemap::kBinsPerStop},
          {"min_log2", tonemap::kHistogramMinStop},
          {"weight_one", tonemap::kWeightOne},
          {"view", HistogramJson(h.view.counts)},
          {"view_underflow", h.view.underflow},
          {"view_dark_weighted", HistogramJson(s.weighted)},
          {"context", HistogramJson(h.context.counts)},
          {"gradient", HistogramJson(h.gradient.counts)}}},
    };
}

void RunRender(const RenderArgs& a) {
    // Validate everything the user typed before touching any file.
    int width = 0, height = 0;
    ParseSize(a.size, "--size", &width, &height);
    const ViewSpec spec = a.camera.Spec();  // explicit flags win over --view
    ApplyRasterFlags(a.raster);
    if (!a.debug.empty() && a.renderer != "raster") throw UsageError("--debug needs --renderer raster");

    tonemap::ToneSettings tone;
    tone.mode = *tonemap::ParseToneMode(a.tonemap);
    auto stops = [](const std::optional<double>& v, const char* flag, double limit) {
        if (v && (!std::isfinite(*v) || std::fabs(*v) > limit)) {
            throw UsageError(std::string(flag) + " must be a finite number of stops within [-" + std::to_string(int(limit)) +
                             ", " + std::to_string(int(limit)) + "]");
        }
    };
    stops(a.exposure, "--exposure", 64);
    stops(a.evBias, "--ev-bias", 16);
    if (a.white && !(std::isfinite(*a.white) && *a.white > 0 && *a.white < 0x1p64)) {
        throw UsageError("--white must be a positive finite luminance");
    }
    if (tone.mode == tonemap::ToneMode::Fixed) {
        if (a.white && a.exposure) throw UsageError("give --white or --exposure, not both");
        if (a.evBias) throw UsageError("--ev-bias applies to --tonemap auto and compressive; use --exposure");
        if (a.exposure) tone.exposureEv = *a.exposure;
        tone.white = a.white;
    } else {
        if (a.white || a.exposure) {
            throw UsageError("--white and --exposure set the fixed mode's exposure; with --tonemap " + a.tonemap +
                             " use --ev-bias");
        }
        if (a.evBias) tone.evBias = *a.evBias;
    }
    if (!(a.whiteOctaves >= 0 && a.whiteOctaves <= 16)) throw UsageError("--white-octaves must be within [0, 16]");
    if (!(a.snapCap >= 0 && a.snapCap <= 16)) throw UsageError("--snap-cap must be within [0, 16] stops");
    tone.whiteOctaves = a.whiteOctaves;
    tone.snapCapStops = a.snapCap;
    if (!(std::isfinite(a.dt) && a.dt >= 0 && a.dt <= 3600)) throw UsageError("--dt must be within [0, 3600] seconds");
    const int frames = std::max(a.frames, 1);
    const bool sequence = a.frames > 0;
    if (!sequence && (a.path || a.lockAfter > 0)) throw UsageError("--path and --lock-after need --frames N");
    const std::vector<PathKey> path = a.path ? ParsePath(*a.path) : std::vector<PathKey>{};

    const std::string extension = std::filesystem::path(a.output).extension().string();
    const bool exr = extension == ".exr" || extension == ".EXR";
    if (!exr && DisplayOutputFor(a.output) == DisplayOutputKind::None) {
        throw UsageError("-o " + a.output + ": the output must end in .png, .tif/.tiff (display-referred) or .exr");
    }
    const tonemap::DisplaySpec displaySpec =
        ToDisplaySpec(a.display, a.mapping.colorspace ? *a.mapping.colorspace : std::string());
    std::vector<std::string> outputs;
    for (int i = 0; i < frames; ++i) outputs.push_back(sequence ? SequencePath(a.output, i, frames) : a.output);
    std::vector<std::string> protectedInputs = {a.input};
    if (!a.display.displayIcc.empty()) protectedInputs.push_back(a.display.displayIcc);
    for (const std::string& out : outputs) RefuseToOverwriteInputs(out, protectedInputs);
    if (!a.statsPath.empty()) RefuseToOverwriteInputs(a.statsPath, protectedInputs);
    std::vector<std::string> debugPaths;
    for (const std::string& kind : a.debug) {
        // OUT.png -> OUT.coverage.exr and so on, beside the output.
        const std::filesystem::path out(a.output);
        debugPaths.push_back((out.parent_path() / (out.stem().string() + "." + kind + ".exr")).string());
        RefuseToOverwriteInputs(debugPaths.back(), protectedInputs);
    }

    const auto start = std::chrono::steady_clock::now();
    SceneOptions sceneOptions;
    sceneOptions.cacheBytes = uint64_t(a.cacheMb) << 20;
    sceneOptions.remote = a.http.Options();
    BuildProgressBar bar(!a.quiet);
    sceneOptions.buildProgress = [&bar](const BuildProgress& p) { bar.Update(p); };
    Scene scene = LoadScene(a.input, a.mapping, sceneOptions);
    bar.Finish();
    for (const std::string& note : scene.notes) Notice(note);
    const tonemap::ColorPipeline colour = tonemap::ColorPipeline::Create(scene.primaries, displaySpec);
    const tonemap::LumaWeights luma = colour.LuminanceWeights();

    raster::ExactOptions options;
    options.footprint = *raster::ParseFootprintPolicy(a.footprint);
    options.trilinear = !a.bilinear;
    options.threads = a.threads;
    if (a.background.size() != 3) throw UsageError("--background expects three values R,G,B");
    for (int c = 0; c < 3; ++c) {
        if (!std::isfinite(a.background[c])) throw UsageError("--background values must be finite");
        options.background[c] = a.background[c];
    }

    // The GL path (issue 7): the frame's mesh drawn by OpenGL ES 3 from the half-float levels.
    std::unique_ptr<gl::GlRenderer> glRenderer;
    std::optional<MipChain> glLevels;
    if (a.renderer == "gl") {
        if (!scene.mips) {
            throw UsageError(a.input + ": the GL path draws one texture, and this input is a " + scene.storage +
                             "; use --renderer raster");
        }
        glRenderer = std::make_unique<gl::GlRenderer>();
        glLevels = scene.mips->RoundedToHalf();
        glRenderer->UploadTexture(*glLevels, scene.mapping.WrapU());
    }

    tonemap::ExposureController controller(tone);
    nlohmann::json statsFrames = nlohmann::json::array();
    double renderSeconds = 0;
    for (int i = 0; i < frames; ++i) {
        ViewSpec frameSpec = spec;
        if (!path.empty()) {
            const PathKey k = AlongPath(path, i, frames);
            frameSpec.yaw = k.yaw, frameSpec.pitch = k.pitch, frameSpec.fov = k.fov;
        }
        const View view = ResolveView(frameSpec, width, height, scene.mapping.projection);
        const auto renderStart = std::chrono::steady_clock::now();
        size_t fallbacks = 0;
        ImageRGBA frame;
        if (a.renderer == "raster") {
            raster::RasterRenderOptions r;
            r.tileSize = a.raster.tileSize;
            r.threads = a.threads;
            r.trilinear = options.trilinear;
            r.background = options.background;
            raster::RasterDebug debug;
            const bool writeDebug = !a.debug.empty() && i == 0;
            if (writeDebug) r.debug = &debug;
            frame = RenderScene(scene, view, r, &fallbacks);
            for (size_t k = 0; writeDebug && k < a.debug.size(); ++k) {
                const ImageRGBA& buffer = a.debug[k] == "coverage" ? debug.coverage : a.debug[k] == "uv" ? debug.uv : debug.lod;
                ExrWriteOptions w;
                w.halfFloat = false;  // texel coordinates need float
                w.attributes["softcam:debug"] = a.debug[k];
                WriteExr(debugPaths[k], buffer, w);
            }
        } else if (glRenderer) {
            raster::RasterRenderOptions r;
            r.threads = a.threads;
            const raster::SnappedMesh mesh = raster::BuildSnappedMesh(scene.mapping, view, r);
            gl::GlDrawOptions draw;
            draw.trilinear = options.trilinear;
            draw.background = options.background;
            frame = glRenderer->Draw(mesh, width, height, draw);
        } else {
            frame = RenderScene(scene, view, options, &fallbacks);
        }
        if (fallbacks > 0) {
            Notice(std::to_string(fallbacks) + " texel fetches came from coarser levels because tiles failed to load");
        }

        // Meter the scene-referred frame, then tone the same frame (ALGORITHMS §4.8: no lag).
        const double time = i * a.dt;
        const tonemap::FrameHistograms histograms = MeterFrame(scene, view, frame, luma);
        const tonemap::ExposureStatistics stats = tonemap::AnalyseHistograms(histograms);
        const tonemap::ToneParameters params = controller.Update(stats, time);
        if (a.lockAfter > 0 && i + 1 == a.lockAfter) controller.SetLocked(true);
        tonemap::ApplyTone(frame, params, luma);
        if (a.hud) tonemap::DrawHud(frame, stats, params);
        renderSeconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - renderStart).count();
        if (!a.statsPath.empty()) statsFrames.push_back(StatisticsJson(i, time, frameSpec.ToString(), histograms, stats, params));

        if (exr) {
            // The tone stage's linear output in the input's colour space: for fixed and auto, the
            // scene radiance times the exposure.
            ExrWriteOptions w;
            w.halfFloat = !a.floatExr;
            w.chromaticities = scene.primaries;
            w.attributes["softcam:view"] = frameSpec.ToString();
            w.attributes["softcam:tonemap"] = tonemap::ToString(params.mode);
            w.attributes["softcam:exposure"] = std::to_string(dmath::Log2(params.finalScale));
            WriteExr(outputs[size_t(i)], frame, w);
        } else {
            WriteDisplayOutput(outputs[size_t(i)], colour, frame);
        }
        if (!a.quiet) {
            std::printf("softcam: %s -> %s: %dx%d, %s, view %s, %s EV %+.3f\n", a.input.c_str(),
                        outputs[size_t(i)].c_str(), width, height, view.lens.ToString().c_str(),
                        frameSpec.ToString().c_str(), tonemap::ToString(params.mode).c_str(),
                        dmath::Log2(params.finalScale));
        }
    }
    if (!a.statsPath.empty()) {
        const nlohmann::json j = sequence ? nlohmann::json{{"frames", statsFrames}} : statsFrames[0];
        WriteTextFile(a.statsPath, j.dump(1) + "\n", "statistics");
    }
    if (!a.quiet) {
        const double total = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
        std::printf("softcam: %s; render %.3f s, total %.3f s\n", colour.Describe().c_str(), renderSeconds, total);
    }
}

}  // namespace

void AddRenderCommand(CLI::App& app) {
    auto args = std::make_shared<RenderArgs>();
    CLI::App* c = app.add_subcommand("render", "Render one view of an input image to PNG or EXR");
    c->footer(
        "Field of view (--fov, degrees; D8):\n"
        "  --lens perspective                 the angle between the rays through the left and right\n"
        "                                     edges; must be below 179.\n"
        "  --lens cylindrical|spherical|fisheye  the horizontal angular extent of the image (as in\n"
        "                                     Hugin and PTGui); fisheye up to 360 (orthographic 180).\n"
        "  --lens auto (default)              the nominal Phi = W/f: perspective below 60 degrees,\n"
        "                                     blending smoothly into the curved lens that matches\n"
        "                                     the input (spherical or cylindrical; --curved overrides)\n"
        "                                     until it is fully curved above 120 degrees.\n"
        "View: +yaw looks right (towards larger u), +pitch looks up, +roll turns the camera's x axis\n"
        "towards its y axis. --view takes the whole camera as one string, e.g.\n"
        "  --view lens=auto,fov=90,yaw=30,pitch=0,roll=0\n"
        "and individual flags override its fields.\n"
        "Output: .png (8, 10 or 16 bits) and .tif/.tiff (float) are display-referred (after the\n"
        "tone mode, through the --display's colour transform and curve; 8 bits dithered); .exr is\n"
        "the tone stage's linear output in the\n"
        "input's colour space (for fixed and auto: the radiance times the exposure).\n"
        "Exit codes: 0 success, 1 I/O or data error, 2 bad flag or value.");
    c->add_option("input", args->input, "Input image (EXR, HDR, TIFF, PNG, JPEG, ...)")->required();
    c->add_option("-o,--output", args->output, "Output file: .png or .exr")->required();
    c->add_option("--size", args->size, "Output size WxH")->capture_default_str();
    AddCameraOptions(c, &args->camera);
    AddInputMappingOptions(c, &args->mapping);
    c->add_option("--renderer", args->renderer,
                  "Renderer: raster (the GPU path: proxy mesh, tiled rasterizer, trilinear sampling), exact "
                  "(the per-pixel reference) or gl (the raster path's mesh drawn by OpenGL ES 3 through EGL, on the "
                  "GPU or Mesa llvmpipe; plain images up to 16384 texels a side, see softcam validate)")
        ->check(CLI::IsMember({"exact", "raster", "gl"}))->capture_default_str();
    AddRasterOptions(c, &args->raster);
    c->add_option("--debug", args->debug,
                  "Raster: also write per-pixel buffers as EXR beside the output (OUT.KIND.exr): coverage "
                  "(triangles per pixel), uv (level-0 texel coordinates), lod (lambda, level, delta)")
        ->delimiter(',')->check(CLI::IsMember({"coverage", "uv", "lod"}));
    c->add_option("--footprint", args->footprint,
                  "Exact renderer's footprint policy (D13): gpu (2x2 quads, LOD in 1/256) or ideal (per pixel)")
        ->check(CLI::IsMember({"ideal", "gpu"}))->capture_default_str();
    c->add_flag("--bilinear", args->bilinear, "Bilinear on the nearest level instead of trilinear");
    c->add_option("--threads", args->threads, "Worker threads (0 = all cores)")->check(CLI::Range(0, 1024));
    AddHttpOptions(c, &args->http);
    c->add_option("--cache-mb", args->cacheMb,
                  "Tile cache budget in MiB (0 = a quarter of memory, 256 to 4096); a plain image whose mip chain "
                  "exceeds it is built into a temporary on-disk pyramid first")
        ->check(CLI::Range(0, 1 << 20));
    c->add_option("--tonemap", args->tonemap,
                  "Tone mode (paper 3.3): fixed (--white or --exposure), auto (linear exposure metered from the "
                  "view and its 9x9 context, snapped to a histogram mode, with 0.75 s hysteresis) or compressive "
                  "(contrast boost, white point snapped up to --white-octaves, Reinhard)")
        ->check(CLI::IsMember({"fixed", "auto", "compressive"}))->capture_default_str();
    c->add_option("--exposure", args->exposure, "Fixed mode: exposure in stops (radiance x 2^EV; default 0)");
    c->add_option("--white", args->white, "Fixed mode: the scene luminance shown as display white");
    c->add_option("--ev-bias", args->evBias, "Automatic modes: exposure compensation in stops (default 0)");
    c->add_option("--white-octaves", args->whiteOctaves, "Compressive mode: how far L_white may snap above L_max")
        ->capture_default_str();
    c->add_option("--snap-cap", args->snapCap, "Auto mode: the largest snap of L_max to its mode's top, in stops")
        ->capture_default_str();
    c->add_option("--stats", args->statsPath,
                  "Write the frame's statistics as JSON (median, range_min, range_max, g_min, modes, l_max, scale, "
                  "finalscale, c, l_white, histograms); with --frames, {\"frames\": [...]}");
    c->add_option("--frames", args->frames,
                  "Render a sequence of N frames (OUT.0000.png, ...) along --path, the exposure's hysteresis "
                  "running on --dt")
        ->check(CLI::Range(1, 100000));
    c->add_option("--dt", args->dt, "Seconds between frames of a sequence")->capture_default_str();
    c->add_option("--path", args->path,
                  "Camera keyframes \"yaw,pitch,fov;yaw,pitch,fov;...\" in degrees, evenly spaced over the frames");
    c->add_option("--lock-after", args->lockAfter, "Lock the exposure after this many frames of a sequence")
        ->check(CLI::Range(1, 100000));
    c->add_flag("--hud", args->hud, "Burn the exposure HUD (histogram, modes, L_max) into the output");
    AddDisplayOptions(c, &args->display);
    c->add_flag("--float", args->floatExr, "EXR output in 32-bit float instead of half");
    c->add_option("--background", args->background,
                  "Linear colour (in the input's colour space) where nothing is seen; alpha is 0 there")
        ->delimiter(',')->expected(3);
    c->add_flag("-q,--quiet", args->quiet, "Print nothing on success");
    c->callback([args] { RunRender(*args); });
}

}  // namespace softcam::cli
