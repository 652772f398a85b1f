// `softcam validate [INPUT] [render options]` (issue 7; raster/gl_validate.h; docs/gpu-validation.md):
// the same view drawn by the CPU rasterizer and by the GL path, compared into RGBA8 with R26 and
// into float with the relative rule; on failure the evidence (both frames and the diff) is written.
#include <CLI/CLI.hpp>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "core/atomic_file.h"
#include "core/error.h"
#include "core/image_io.h"
#include "raster/gl_renderer.h"
#include "raster/gl_validate.h"
#include "viewer/cli_common.h"
#include "viewer/pipeline.h"

namespace softcam::cli {

namespace {

using Json = nlohmann::ordered_json;

struct ValidateArgs {
    std::string input;
    std::string size = "640x360";
    CameraFlags camera;
    bool sweep = false;
    InputMappingOptions mapping;
    RasterFlags raster;
    int threads = 0;
    double exposure = 0;
    std::string lod = "shader";
    bool noInterval = false;
    std::string evidence;
    bool json = false;
};


Json TargetJson(const gl::TargetValidation& t) {
    const ImageComparison& c = t.comparison;
    Json histogram = Json::array();
    for (int k = 0; k <= MaxLsb(c.colorLsbHistogram); ++k) histogram.push_back(c.colorLsbHistogram[size_t(k)]);
    return {{"pass", t.verdict.pass},        {"broken", t.verdict.broken},
            {"coverageMismatch", c.coverageMismatchCount}, {"covered", c.coveredBoth},
            {"channels", t.verdict.channels}, {"withinTight", t.verdict.withinMost},
            {"excusedByInterval", t.verdict.excused}, {"beyond", t.verdict.beyondAll},
            {"maxLsb", MaxLsb(c.colorLsbHistogram)}, {"lsbHistogram", histogram},
            {"worstRelative", t.verdict.worstRelative}, {"maxAbsDelta", c.maxAbsDelta}};
}

void WriteEvidence(const std::string& dir, int index, const gl::ViewValidation& v) {
    std::filesystem::create_directories(dir);
    const std::string stem = dir + "/view" + std::to_string(index);
    WriteCodeValuesPng(stem + ".cpu.png", v.rgba8.cpu, true);
    WriteCodeValuesPng(stem + ".gl.png", v.rgba8.gpu, true);
    WriteCodeValuesPng(stem + ".diff.png", DifferenceHeatMap(v.rgba8.cpu, v.rgba8.gpu), false);
    ExrWriteOptions exr;
    exr.halfFloat = false;
    WriteExr(stem + ".cpu.exr", v.linear.cpu, exr);
    WriteExr(stem + ".gl.exr", v.linear.gpu, exr);
    WriteCodeValuesPng(stem + ".float-diff.png", DifferenceHeatMap(v.linear.cpu, v.linear.gpu), false);
}

void RunValidate(const ValidateArgs& a) {
    int width = 0, height = 0;
    ParseSize(a.size, "--size", &width, &height);
    ApplyRasterFlags(a.raster);
    if (a.sweep && (a.camera.view || a.camera.lens || a.camera.fov || a.camera.yaw || a.camera.pitch)) {
        throw UsageError("--sweep sets the views itself; leave out --view, --lens, --fov, --yaw and --pitch");
    }
    if (!(std::isfinite(a.exposure) && std::fabs(a.exposure) <= 64)) throw UsageError("--exposure must be within [-64, 64] stops");
    std::vector<ViewSpec> specs;
    if (a.sweep) {
        for (const char* text : gl::SweepViews()) specs.push_back(ViewSpec::Parse(text));
    } else {
        specs.push_back(a.camera.Spec());
    }
    const std::string input = a.input.empty() ? std::string(SOFTCAM_DATA_DIR) + "/sample-courtyard.exr" : a.input;

    // Before the input: without the GL path there is nothing to validate (exit 1, never success).
    gl::GlRenderer renderer;
    const gl::GlDeviceInfo& info = renderer.Info();
    Scene scene = LoadScene(input, a.mapping);
    if (!scene.mips) {
        throw UsageError(input + ": the GL path draws one texture, and this input is a " + scene.storage +
                         "; validate a plain image of at most 16384 texels a side");
    }
    const MipChain levels = scene.mips->RoundedToHalf();
    renderer.UploadTexture(levels, scene.mapping.WrapU());

    gl::ValidationOptions options;
    options.exposureScale = float(std::exp2(a.exposure));
    options.lod = a.lod == "device" ? gl::GlLod::Device : gl::GlLod::Shader;
    options.intervalCheck = !a.noInterval;
    options.raster.tileSize = a.raster.tileSize;
    options.raster.threads = a.threads;

    Json report = {{"input", input},
                   {"device", {{"renderer", info.renderer}, {"version", info.version}, {"vendor", info.vendor},
                               {"subpixelBits", info.subpixelBits}, {"maxTextureSize", info.maxTextureSize},
                               {"LP_NUM_THREADS", info.lpNumThreads}, {"GALLIVM_PERF", info.gallivmPerf}}},
                   {"lod", a.lod}, {"exposure", a.exposure}, {"size", a.size}, {"views", Json::array()}};
    if (!a.json) {
        std::printf("GL_RENDERER %s | GL_VERSION %s | GL_SUBPIXEL_BITS %d | LP_NUM_THREADS '%s' | GALLIVM_PERF '%s'\n",
                    info.renderer.c_str(), info.version.c_str(), info.subpixelBits, info.lpNumThreads.c_str(),
                    info.gallivmPerf.c_str());
        std::printf("input %s (%dx%d), %s LOD, exposure %+g EV, %dx%d\n", input.c_str(), levels.Width(0), levels.Height(0),
                    a.lod.c_str(), a.exposure, width, height);
    }
    if (!info.gallivmPerf.empty()) Notice("GALLIVM_PERF=" + info.gallivmPerf + " changes llvmpipe's sampling; pin it empty");

    std::string evidence;
    int failures = 0;
    std::vector<std::string> firstBroken;
    for (size_t k = 0; k < specs.size(); ++k) {
        const View view = ResolveView(specs[k], width, height, scene.mapping.projection);
        const gl::ViewValidation v = gl::ValidateView(renderer, levels, scene.mapping, view, options);
        const std::string viewText = specs[k].ToString();
        Json entry = {{"view", viewText}, {"triangles", v.triangles}, {"pass", v.Pass()},
                      {"rgba8", TargetJson(v.rgba8)}, {"float", TargetJson(v.linear)}};
        if (!v.Pass()) {
            ++failures;
            if (evidence.empty()) evidence = a.evidence.empty() ? MakePrivateFolder("softcam-validate", "the evidence") : a.evidence;
            WriteEvidence(evidence, int(k), v);
            entry["evidence"] = evidence + "/view" + std::to_string(k) + ".*";
            for (const std::string& b : v.rgba8.verdict.broken) firstBroken.push_back("rgba8 (R26): " + b);
            for (const std::string& b : v.linear.verdict.broken) firstBroken.push_back("float (relative): " + b);
        }
        if (!a.json) {
            const auto& r = v.rgba8;
            std::printf("%-46s %6zu tris  rgba8 %s: coverage %llu off, %.4f%% within 1 LSB, max %d LSB, %llu by interval"
                        "  float %s: worst e %.3g, %llu by interval\n",
                        viewText.c_str(), v.triangles, r.verdict.pass ? "pass" : "FAIL",
                        static_cast<unsigned long long>(r.comparison.coverageMismatchCount),
                        r.verdict.channels ? 100.0 * double(r.verdict.withinMost) / double(r.verdict.channels) : 100.0,
                        MaxLsb(r.comparison.colorLsbHistogram), static_cast<unsigned long long>(r.verdict.excused),
                        v.linear.verdict.pass ? "pass" : "FAIL", v.linear.verdict.worstRelative,
                        static_cast<unsigned long long>(v.linear.verdict.excused));
            for (const std::string& b : r.verdict.broken) std::printf("    rgba8 broken: %s\n", b.c_str());
            for (const std::string& b : v.linear.verdict.broken) std::printf("    float broken: %s\n", b.c_str());
        }
        report["views"].push_back(entry);
    }
    report["pass"] = failures == 0;
    if (a.json) std::printf("%s\n", report.dump().c_str());
    std::fflush(stdout);
    if (failures > 0) {
        throw Error(std::to_string(failures) + " of " + std::to_string(specs.size()) + " views failed (" + firstBroken.front() +
                    "); evidence in " + evidence);
    }
    if (!a.json) std::printf("validate: %zu views pass\n", specs.size());
}

}  // namespace

void AddValidateCommand(CLI::App& app) {
    auto args = std::make_shared<ValidateArgs>();
    CLI::App* c = app.add_subcommand(
        "validate",
        "Render the same view with the CPU rasterizer and the GL path (OpenGL ES 3 through EGL: a GPU, or Mesa "
        "llvmpipe) and compare: RGBA8 after a fixed exposure with R26, float with the relative rule");
    c->footer(
        "The GL path draws the CPU's own snapped mesh from the CPU's half-float levels (no glGenerateMipmap),\n"
        "so coverage must match exactly. RGBA8: |d| <= 1 LSB on 99.5% of the channels, <= 3 LSB on every one;\n"
        "float: relative error <= 2^-5 on 99.5%, <= 2^-3 on every one. A channel beyond the every-channel bound\n"
        "passes when the GL value lies in the CPU's values over one sub-texel step and 8/256 of LOD (R26's\n"
        "interval check; --no-interval turns it off). --lod device uses the device's own LOD instead of the\n"
        "shader's R11 formula (llvmpipe approximates log2 and fails R26 on minified views).\n"
        "Inputs: plain images whose level 0 is at most 16384 texels a side (D5), not tile pyramids.\n"
        "On failure both frames (PNG and float EXR) and the diffs are written to --evidence (default: a new\n"
        "directory under $TMPDIR or /tmp).\n"
        "Exit codes: 0 every view passes, 1 a view fails or the GL path cannot run here (no EGL, no driver),\n"
        "2 bad flag or value.");
    c->add_option("input", args->input, "Input image (default: the bundled sample)");
    c->add_option("--size", args->size, "Frame size WxH")->capture_default_str();
    AddCameraOptions(c, &args->camera);
    c->add_flag("--sweep", args->sweep, "Validate the standard set of views: every lens, wide and zoomed, seam, poles, rim");
    AddInputMappingOptions(c, &args->mapping);
    AddRasterOptions(c, &args->raster);
    c->add_option("--threads", args->threads, "CPU threads (0 = all)")->check(CLI::Range(0, 1024));
    c->add_option("--exposure", args->exposure, "Fixed exposure in stops for the RGBA8 comparison")->capture_default_str();
    c->add_option("--lod", args->lod, "Who computes the LOD: shader (R11's formula) or device")
        ->check(CLI::IsMember({"shader", "device"}))
        ->capture_default_str();
    c->add_flag("--no-interval", args->noInterval, "No interval check: the every-channel bounds apply as they stand");
    c->add_option("--evidence", args->evidence, "Directory for the evidence of a failure");
    c->add_flag("--json", args->json, "Print one JSON object");
    c->callback([args] { RunValidate(*args); });
}

}  // namespace softcam::cli
