// softcam render: one view of an input, written as PNG (display-referred) or EXR (scene-referred).
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>

#include "core/error.h"
#include "core/image_io.h"
#include "core/math.h"
#include "raster/exact_renderer.h"
#include "raster/mesh_renderer.h"
#include "tonemap/display.h"
#include "viewer/cli_common.h"
#include "viewer/pipeline.h"

namespace softcam::cli {

namespace {

struct RenderArgs {
    std::string input;
    std::string output;
    std::string size = "1280x720";
    std::optional<std::string> view;
    std::optional<double> yaw, pitch, roll, fov;
    std::optional<std::string> lens, curved, fisheye;
    InputMappingOptions mapping;
    std::string renderer = "raster";
    RasterFlags raster;
    std::vector<std::string> debug;
    std::string footprint = "gpu";
    bool bilinear = false;
    int threads = 0;
    int cacheMb = 0;
    double exposure = 0;
    std::string tonemap = "fixed";
    std::string display = "srgb";
    int bits = 8;
    bool floatExr = false;
    bool quiet = false;
    std::vector<float> background = {0, 0, 0};
};

void RunRender(const RenderArgs& a) {
    // Validate everything the user typed before touching any file.
    int width = 0, height = 0;
    ParseSize(a.size, "--size", &width, &height);
    ViewSpec spec;
    if (a.view) spec = ViewSpec::Parse(*a.view);
    // Explicit flags win over --view.
    if (a.lens) spec.lens = *ParseLensChoice(*a.lens);
    if (a.curved) spec.curved = *ParseLensType(*a.curved);
    if (a.fisheye) spec.fisheye = *ParseFisheyeMapping(*a.fisheye);
    if (a.fov) spec.fov = *a.fov;
    if (a.yaw) spec.yaw = *a.yaw;
    if (a.pitch) spec.pitch = *a.pitch;
    if (a.roll) spec.roll = *a.roll;
    ApplyRasterFlags(a.raster);
    if (!a.debug.empty() && a.renderer != "raster") throw UsageError("--debug needs --renderer raster");
    std::vector<std::string> debugPaths;
    if (a.tonemap != "fixed") {
        throw UsageError("--tonemap " + a.tonemap + " is not available in this build yet; use --tonemap fixed");
    }
    if (!std::isfinite(a.exposure) || std::fabs(a.exposure) > 64) {
        throw UsageError("--exposure must be a finite number of stops within [-64, 64]");
    }
    const std::string extension = std::filesystem::path(a.output).extension().string();
    const bool png = extension == ".png" || extension == ".PNG";
    const bool exr = extension == ".exr" || extension == ".EXR";
    if (!png && !exr) throw UsageError("-o " + a.output + ": the output must end in .png or .exr");
    const auto display = tonemap::DisplayByName(a.display);
    if (!display) throw UsageError("--display must be srgb, p3 or rec2020, not '" + a.display + "'");
    RefuseToOverwriteInputs(a.output, {a.input});
    for (const std::string& kind : a.debug) {
        // OUT.png -> OUT.coverage.exr and so on, beside the output.
        const std::filesystem::path out(a.output);
        debugPaths.push_back((out.parent_path() / (out.stem().string() + "." + kind + ".exr")).string());
        RefuseToOverwriteInputs(debugPaths.back(), {a.input});
    }

    const auto start = std::chrono::steady_clock::now();
    SceneOptions sceneOptions;
    sceneOptions.cacheBytes = uint64_t(a.cacheMb) << 20;
    BuildProgressBar bar(!a.quiet);
    sceneOptions.buildProgress = [&bar](const BuildProgress& p) { bar.Update(p); };
    Scene scene = LoadScene(a.input, a.mapping, sceneOptions);
    bar.Finish();
    for (const std::string& note : scene.notes) Notice(note);
    const View view = ResolveView(spec, width, height, scene.mapping.projection);

    raster::ExactOptions options;
    options.footprint = *raster::ParseFootprintPolicy(a.footprint);
    options.trilinear = !a.bilinear;
    options.threads = a.threads;
    if (a.background.size() != 3) throw UsageError("--background expects three values R,G,B");
    for (int c = 0; c < 3; ++c) {
        if (!std::isfinite(a.background[c])) throw UsageError("--background values must be finite");
        options.background[c] = a.background[c];
    }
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
        if (!a.debug.empty()) r.debug = &debug;
        frame = RenderScene(scene, view, r, &fallbacks);
        for (size_t k = 0; k < a.debug.size(); ++k) {
            const ImageRGBA& buffer = a.debug[k] == "coverage" ? debug.coverage : a.debug[k] == "uv" ? debug.uv : debug.lod;
            ExrWriteOptions w;
            w.halfFloat = false;  // texel coordinates need float
            w.attributes["softcam:debug"] = a.debug[k];
            WriteExr(debugPaths[k], buffer, w);
        }
    } else {
        frame = RenderScene(scene, view, options, &fallbacks);
    }
    if (fallbacks > 0) {
        Notice(std::to_string(fallbacks) + " texel fetches came from coarser levels because tiles failed to load");
    }
    const double renderSeconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - renderStart).count();

    const double scale = dmath::Exp2(a.exposure);
    if (exr) {
        tonemap::ScaleExposure(frame, scale);
        ExrWriteOptions w;
        w.halfFloat = !a.floatExr;
        w.chromaticities = scene.primaries;
        w.attributes["softcam:view"] = spec.ToString();
        w.attributes["softcam:exposure"] = std::to_string(a.exposure);
        WriteExr(a.output, frame, w);
    } else {
        tonemap::EncodeOptions e;
        e.exposureScale = scale;
        e.inputPrimaries = scene.primaries;
        e.display = *display;
        e.bits = a.bits;
        WritePng(a.output, tonemap::EncodeForDisplay(frame, e));
    }
    if (!a.quiet) {
        const double total = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
        std::printf("softcam: %s -> %s: %dx%d, %s, view %s; render %.3f s, total %.3f s\n", a.input.c_str(),
                    a.output.c_str(), width, height, view.lens.ToString().c_str(), spec.ToString().c_str(),
                    renderSeconds, total);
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
        "Output: .png is display-referred (fixed exposure, sRGB curve or the --display's, dithered\n"
        "to 8 bits); .exr is scene-referred (after the exposure scale, in the input's colour space).\n"
        "Exit codes: 0 success, 1 I/O or data error, 2 bad flag or value.");
    c->add_option("input", args->input, "Input image (EXR, HDR, TIFF, PNG, JPEG, ...)")->required();
    c->add_option("-o,--output", args->output, "Output file: .png or .exr")->required();
    c->add_option("--size", args->size, "Output size WxH")->capture_default_str();
    c->add_option("--view", args->view, "The whole camera: lens=...,curved=...,fisheye=...,fov=...,yaw=...,pitch=...,roll=...");
    c->add_option("--yaw", args->yaw, "Yaw in degrees (default 0)");
    c->add_option("--pitch", args->pitch, "Pitch in degrees (default 0)");
    c->add_option("--roll", args->roll, "Roll in degrees (default 0)");
    c->add_option("--fov", args->fov, "Field of view in degrees (default 90; meaning depends on --lens)");
    c->add_option("--lens", args->lens, "Output lens")
        ->check(CLI::IsMember({"auto", "perspective", "cylindrical", "spherical", "fisheye"}));
    c->add_option("--curved", args->curved, "With --lens auto: the curved lens to blend towards")
        ->check(CLI::IsMember({"cylindrical", "spherical", "fisheye"}));
    c->add_option("--fisheye", args->fisheye, "Fisheye mapping (default equidistant)")
        ->check(CLI::IsMember({"equidistant", "stereographic", "equisolid", "orthographic"}));
    AddInputMappingOptions(c, &args->mapping);
    c->add_option("--renderer", args->renderer,
                  "Renderer: raster (the GPU path: proxy mesh, tiled rasterizer, trilinear sampling) or exact "
                  "(the per-pixel reference)")
        ->check(CLI::IsMember({"exact", "raster"}))->capture_default_str();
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
    c->add_option("--cache-mb", args->cacheMb,
                  "Tile cache budget in MiB (0 = a quarter of memory, 256 to 4096); a plain image whose mip chain "
                  "exceeds it is built into a temporary on-disk pyramid first")
        ->check(CLI::Range(0, 1 << 20));
    c->add_option("--exposure", args->exposure, "Exposure in stops (radiance x 2^EV)")->capture_default_str();
    c->add_option("--tonemap", args->tonemap, "Tone mode: fixed")
        ->check(CLI::IsMember({"fixed", "auto", "compressive"}))->capture_default_str();
    c->add_option("--display", args->display, "PNG display: srgb, p3 or rec2020")->capture_default_str();
    c->add_option("--bits", args->bits, "PNG bits per channel: 8 (dithered) or 16")
        ->check(CLI::IsMember({8, 16}))->capture_default_str();
    c->add_flag("--float", args->floatExr, "EXR output in 32-bit float instead of half");
    c->add_option("--background", args->background,
                  "Linear colour (in the input's colour space) where nothing is seen; alpha is 0 there")
        ->delimiter(',')->expected(3);
    c->add_flag("-q,--quiet", args->quiet, "Print nothing on success");
    c->callback([args] { RunRender(*args); });
}

}  // namespace softcam::cli
