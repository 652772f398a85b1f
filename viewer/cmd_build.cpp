// `softcam build INPUT -o OUT.exr`: a tiled, mip-mapped OpenEXR pyramid from an image of any size,
// built out of core (issue 3, D17; core/pyramid_builder.h). The input's mapping is resolved like
// `softcam render` resolves it (explicit flags, then metadata, then inference, D20) and recorded
// in the output's header, so that the pyramid needs no flags afterwards.
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>

#include "core/error.h"
#include "core/image_io.h"
#include "core/pyramid_builder.h"
#include "viewer/cli_common.h"
#include "viewer/pipeline.h"

namespace softcam::cli {

namespace {

struct BuildArgs {
    std::string input;
    std::string output;
    std::string format = "exr";
    InputMappingOptions mapping;
    int tileSize = 256;
    std::string compression = "zip";
    int threads = 0;
    bool half = false;
    bool floatChannels = false;
    bool quiet = false;
};

/// A one-line progress bar on stderr, redrawn in place; only when stderr is a terminal.
class ProgressBar {
public:
    explicit ProgressBar(bool enabled) : enabled_(enabled) {}
    ~ProgressBar() { Finish(); }
    ProgressBar(const ProgressBar&) = delete;
    ProgressBar& operator=(const ProgressBar&) = delete;

    void Update(const BuildProgress& p) {
        if (!enabled_ || p.rowsTotal <= 0) return;
        const int percent = static_cast<int>(100 * p.rowsRead / p.rowsTotal);
        if (percent == lastPercent_) return;
        lastPercent_ = percent;
        constexpr int kWidth = 40;
        const int filled = percent * kWidth / 100;
        std::fprintf(stderr, "\rsoftcam: building [%s%s] %3d%%  %lld/%lld tiles", std::string(size_t(filled), '#').c_str(),
                     std::string(size_t(kWidth - filled), ' ').c_str(), percent, static_cast<long long>(p.tilesWritten),
                     static_cast<long long>(p.tilesTotal));
        std::fflush(stderr);
        drawn_ = true;
    }
    void Finish() {
        if (drawn_) std::fprintf(stderr, "\n");
        drawn_ = false;
    }

private:
    bool enabled_;
    bool drawn_ = false;
    int lastPercent_ = -1;
};

void RunBuild(const BuildArgs& a) {
    // Everything the user typed is checked before any file is touched.
    if (a.half && a.floatChannels) throw UsageError("--half and --float exclude each other");
    if (a.format == "dzi") {
        // The Deep Zoom writer (core/dzi.h, D18) plugs in here with one call.
        throw UsageError("--format dzi is not yet implemented; use --format exr");
    }
    if (a.format != "exr") throw UsageError("--format must be exr or dzi, not '" + a.format + "'");
    std::string extension = std::filesystem::path(a.output).extension().string();
    for (char& c : extension) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    if (extension != ".exr") throw UsageError("-o " + a.output + ": an OpenEXR pyramid's name must end in .exr");
    if (!ParseExrCompression(a.compression)) throw UsageError("unknown --compression '" + a.compression + "'");
    RefuseToOverwriteInputs(a.output, {a.input});

    const ImageInfo info = ProbeImage(a.input);
    std::vector<std::string> notes;
    BuildOptions options;
    options.mapping = ResolveInputMapping(info, a.mapping, &notes);
    options.chromaticities = ResolveInputPrimaries(info, a.mapping, &notes);
    for (const std::string& note : notes) Notice(note);
    options.pose = a.mapping.pose;
    options.tileSize = a.tileSize;
    options.compression = a.compression;
    options.threads = a.threads;
    options.halfFloat = !a.floatChannels;
    options.removeTemporaryOnSignal = true;

    ProgressBar bar(!a.quiet && ::isatty(STDERR_FILENO) == 1);
    const BuildResult r =
        BuildExrPyramid(a.input, a.output, options, [&bar](const BuildProgress& p) { bar.Update(p); });
    bar.Finish();
    if (r.sanitizedCount > 0) {
        Notice(std::to_string(r.sanitizedCount) +
               " non-finite or out-of-range values were replaced (NaN -> 0, beyond +-65504 -> +-65504)");
    }
    if (!a.quiet) {
        std::printf("softcam: %s -> %s: %dx%d, %d levels, %lld tiles of %dx%d, %s %s, %s; %.2f s, buffers %.1f MiB\n",
                    a.input.c_str(), a.output.c_str(), r.width, r.height, r.levels, static_cast<long long>(r.tiles),
                    a.tileSize, a.tileSize, options.halfFloat ? "half" : "float", r.channels == 4 ? "RGBA" : "RGB",
                    a.compression.c_str(), r.seconds, static_cast<double>(r.peakBufferBytes) / (1 << 20));
    }
}

}  // namespace

void AddBuildCommand(CLI::App& app) {
    auto args = std::make_shared<BuildArgs>();
    CLI::App* c = app.add_subcommand("build", "Build a tiled, mip-mapped OpenEXR pyramid from an image of any size");
    c->footer(
        "The input is read a few rows at a time and never held whole: memory grows with the input's\n"
        "width times the tile size (about 260 MiB for a 65536-texel-wide input with 256x256 half tiles),\n"
        "not with its height (D17). Levels halve with rounding down to 1x1 (GPU mip semantics, D5),\n"
        "each the area average of the one above, exactly as softcam's in-memory mip chain.\n"
        "The header records the input mapping (softcam:projection and extents in degrees, or envmap\n"
        "latlong for OpenEXR lat-long inputs), the chromaticities and softcam:exposure.\n"
        "The output is written under a temporary name and renamed when complete.\n"
        "Exit codes: 0 success, 1 I/O or data error, 2 bad flag or value.");
    c->add_option("input", args->input, "Input image (EXR, HDR, TIFF, PNG, JPEG, ...)")->required();
    c->add_option("-o,--output", args->output, "Output pyramid (.exr)")->required();
    c->add_option("--format", args->format, "Output format: exr (tiled mip-mapped OpenEXR) or dzi (Deep Zoom)")
        ->check(CLI::IsMember({"exr", "dzi"}))
        ->capture_default_str();
    AddInputMappingOptions(c, &args->mapping);
    c->add_option("--tile-size", args->tileSize, "Tile width and height in texels")
        ->check(CLI::Range(16, 4096))
        ->capture_default_str();
    c->add_option("--compression", args->compression,
                  "OpenEXR compression; none, rle, zips, zip and piz are lossless")
        ->check(CLI::IsMember({"zip", "piz", "dwaa", "dwab", "none", "rle", "zips", "b44", "b44a", "pxr24"}))
        ->capture_default_str();
    c->add_option("--threads", args->threads, "Threads for compression and filtering (0 = all cores)")
        ->check(CLI::Range(0, 1024));
    c->add_flag("--half", args->half, "16-bit half channels (the default)");
    c->add_flag("--float", args->floatChannels, "32-bit float channels (no half rounding)");
    c->add_flag("-q,--quiet", args->quiet, "Print nothing on success");
    c->callback([args] { RunBuild(*args); });
}

}  // namespace softcam::cli
