// `softcam build INPUT -o OUT.exr`: a tiled, mip-mapped OpenEXR pyramid from an image of any size,
// built out of core (issue 3, D17; core/pyramid_builder.h); `-o OUT.dzi` (or --format dzi): a
// Deep Zoom pyramid of 8-bit sRGB tiles (D18; core/dzi.h). The input's mapping is resolved like
// `softcam render` resolves it (explicit flags, then metadata, then inference, D20) and recorded
// in the output's header (EXR) or sidecar (DZI), so that the pyramid needs no flags afterwards.

#include <CLI/CLI.hpp>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>

#include "core/dzi.h"
#include "core/patterns.h"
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
    std::string format;  ///< exr or dzi; empty: dzi for a .dzi output, else exr
    InputMappingOptions mapping;
    std::optional<int> tileSize;  ///< default 256 (exr) or 254 (dzi)
    std::string compression = "zip";
    int threads = 0;
    bool half = false;
    bool floatChannels = false;
    bool quiet = false;
    // DZI only
    std::optional<double> exposure;
    std::optional<double> white;
    int overlap = 1;
    std::string dziFormat = "jpeg";
    int quality = 75;
};

std::string LowerExtension(const std::string& path) {
    std::string extension = std::filesystem::path(path).extension().string();
    for (char& c : extension) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    return extension;
}

void RunDziBuild(const BuildArgs& a) {
    if (LowerExtension(a.output) != ".dzi") throw UsageError("-o " + a.output + ": a DZI pyramid's name must end in .dzi");
    if (a.exposure && a.white) throw UsageError("--exposure and --white exclude each other");
    if (a.half || a.floatChannels) throw UsageError("--half and --float apply to --format exr only");
    RefuseToOverwriteInputs(a.output, {a.input});

    const ImageInfo info = ProbeDziInput(a.input);
    std::vector<std::string> notes;
    DziBuildOptions options;
    options.mapping = ResolveInputMapping(info, a.mapping, &notes);
    options.chromaticities = ResolveInputPrimaries(info, a.mapping, &notes);
    for (const std::string& note : notes) Notice(note);
    options.pose = a.mapping.pose;
    options.tileSize = a.tileSize.value_or(254);
    options.overlap = a.overlap;
    options.format = a.dziFormat;
    options.jpegQuality = a.quality;
    options.exposure = a.exposure.value_or(0.0);
    options.white = a.white;
    options.threads = a.threads;
    options.removeTemporaryOnSignal = true;
    BuildProgressBar bar(!a.quiet);
    options.progress = [&bar](const DziBuildProgress& p) { bar.Update(p); };
    const DziBuildResult r = BuildDzi(a.input, a.output, options);
    bar.Finish();
    if (r.sanitizedCount > 0) {
        Notice(std::to_string(r.sanitizedCount) +
               " non-finite or out-of-range values were replaced (NaN -> 0, beyond +-65504 -> +-65504)");
    }
    if (!a.quiet) {
        std::printf("softcam: %s -> %s: %dx%d, %d levels, %lld %s tiles of %d+%d overlap, %.1f MiB; %.2f s, buffers %.1f MiB\n",
                    a.input.c_str(), r.dziPath.c_str(), r.width, r.height, r.levels, static_cast<long long>(r.tiles),
                    options.format == "png" ? "PNG" : options.format == "exr" ? "half-float EXR" : "JPEG", options.tileSize, options.overlap,
                    static_cast<double>(r.tileBytes) / (1 << 20), r.seconds,
                    static_cast<double>(r.peakBufferBytes) / (1 << 20));
    }
}

void RunBuild(const BuildArgs& a) {
    // Everything the user typed is checked before any file is touched.
    if (a.half && a.floatChannels) throw UsageError("--half and --float exclude each other");
    const std::string format = !a.format.empty() ? a.format : LowerExtension(a.output) == ".dzi" ? "dzi" : "exr";
    if (format == "dzi") return RunDziBuild(a);
    if (format != "exr") throw UsageError("--format must be exr or dzi, not '" + format + "'");
    if (patterns::ParseProceduralInput(a.input)) {
        throw UsageError(a.input + ": a procedural input builds a DZI pyramid only (-o NAME.dzi)");
    }
    if (a.exposure || a.white) throw UsageError("--exposure and --white apply to --format dzi only (an EXR keeps radiance)");
    if (LowerExtension(a.output) != ".exr") throw UsageError("-o " + a.output + ": an OpenEXR pyramid's name must end in .exr");
    if (!ParseExrCompression(a.compression)) throw UsageError("unknown --compression '" + a.compression + "'");
    if (a.tileSize && (*a.tileSize < 16 || *a.tileSize > 4096)) throw UsageError("--tile-size must be within [16, 4096] for exr");
    RefuseToOverwriteInputs(a.output, {a.input});

    const ImageInfo info = ProbeImage(a.input);
    std::vector<std::string> notes;
    BuildOptions options;
    options.mapping = ResolveInputMapping(info, a.mapping, &notes);
    options.chromaticities = ResolveInputPrimaries(info, a.mapping, &notes);
    for (const std::string& note : notes) Notice(note);
    options.pose = a.mapping.pose;
    options.tileSize = a.tileSize.value_or(256);
    options.compression = a.compression;
    options.threads = a.threads;
    options.halfFloat = !a.floatChannels;
    options.removeTemporaryOnSignal = true;

    BuildProgressBar bar(!a.quiet);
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
                    options.tileSize, options.tileSize, options.halfFloat ? "half" : "float", r.channels == 4 ? "RGBA" : "RGB",
                    a.compression.c_str(), r.seconds, static_cast<double>(r.peakBufferBytes) / (1 << 20));
    }
}

}  // namespace

void AddBuildCommand(CLI::App& app) {
    auto args = std::make_shared<BuildArgs>();
    CLI::App* c = app.add_subcommand(
        "build", "Build a tiled, mip-mapped OpenEXR or a Deep Zoom (DZI) pyramid from an image of any size");
    c->footer(
        "The input is read a few rows at a time and never held whole: memory grows with the input's\n"
        "width times the tile size (about 260 MiB for a 65536-texel-wide input with 256x256 half tiles),\n"
        "not with its height (D17). Each level is the area average, in linear light, of the one above.\n"
        "exr: levels halve with rounding down to 1x1 (GPU mip semantics, D5), exactly as softcam's\n"
        "in-memory mip chain. The header records the input mapping (softcam:projection and extents in\n"
        "degrees, or envmap latlong for OpenEXR lat-long inputs), the chromaticities and softcam:exposure.\n"
        "dzi (-o NAME.dzi): NAME.dzi, NAME_files/ of 8-bit sRGB JPEG or PNG tiles with overlap, the\n"
        "Deep Zoom layout (levels halve rounding up, D5), and NAME.softcam.json with the mapping and\n"
        "colour space (D18). HDR input is baked: radiance x 2^EV (or / WHITE), clipped, sRGB-encoded.\n"
        "--dzi-format exr keeps it instead: half-float linear tiles (the HDR layout a static web server can\n"
        "serve; softcam reads it, 8-bit web viewers do not).\n"
        "The output is written under a temporary name and renamed when complete.\n"
        "Exit codes: 0 success, 1 I/O or data error, 2 bad flag or value.");
    c->add_option("input", args->input, "Input image (EXR, HDR, TIFF, PNG, JPEG, ...)")->required();
    c->add_option("-o,--output", args->output, "Output pyramid (.exr or .dzi)")->required();
    c->add_option("--format", args->format,
                  "Output format: exr (tiled mip-mapped OpenEXR) or dzi (Deep Zoom); default from the output name")
        ->check(CLI::IsMember({"exr", "dzi"}));
    AddInputMappingOptions(c, &args->mapping);
    c->add_option("--tile-size", args->tileSize,
                  "Tile width and height in texels (exr: 16-4096, default 256; dzi: without overlap, default 254)")
        ->check(CLI::Range(1, 8192));
    c->add_option("--compression", args->compression,
                  "OpenEXR compression; none, rle, zips, zip and piz are lossless")
        ->check(CLI::IsMember({"zip", "piz", "dwaa", "dwab", "none", "rle", "zips", "b44", "b44a", "pxr24"}))
        ->capture_default_str();
    c->add_option("--threads", args->threads, "Threads for compression and filtering (0 = all cores)")
        ->check(CLI::Range(0, 1024));
    c->add_flag("--half", args->half, "16-bit half channels (the default)");
    c->add_flag("--float", args->floatChannels, "32-bit float channels (no half rounding)");
    c->add_option("--exposure", args->exposure, "dzi: bake radiance x 2^EV (default 0)")->check(CLI::Range(-64.0, 64.0));
    c->add_option("--white", args->white, "dzi: bake so that this radiance becomes white")
        ->check(CLI::PositiveNumber);
    c->add_option("--overlap", args->overlap, "dzi: texels each tile repeats from its neighbours")
        ->check(CLI::Range(0, 1024))
        ->capture_default_str();
    c->add_option("--dzi-format", args->dziFormat,
                  "dzi: tile format, jpeg, png (lossless, keeps alpha) or exr (half-float linear radiance, the HDR "
                  "layout for static web servers; not shown by 8-bit web viewers)")
        ->check(CLI::IsMember({"jpeg", "jpg", "png", "exr"}))
        ->capture_default_str();
    c->add_option("--quality", args->quality, "dzi: JPEG quality (4:4:4 chroma from 90 up)")
        ->check(CLI::Range(1, 100))
        ->capture_default_str();
    c->add_flag("-q,--quiet", args->quiet, "Print nothing on success");
    c->callback([args] { RunBuild(*args); });
}

}  // namespace softcam::cli
