// `softcam pattern NAME -o OUT.(exr|png)`: writes one of the code-generated test patterns of
// core/patterns.h.
#include <CLI/CLI.hpp>
#include <algorithm>
#include <cctype>
#include <cmath>
#include <memory>
#include <string>

#include "core/color.h"
#include "core/error.h"
#include "core/image.h"
#include "core/image_io.h"
#include "core/patterns.h"
#include "viewer/cli_common.h"

namespace softcam::cli {

namespace {

std::string LowerExtension(const std::string& path) {
    const size_t dot = path.find_last_of('.');
    const size_t slash = path.find_last_of('/');
    if (dot == std::string::npos || (slash != std::string::npos && dot < slash)) return "";
    std::string ext = path.substr(dot + 1);
    std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
    return ext;
}

// 8-bit sRGB PNG: encode, then round to nearest (test patterns need no dither). Alpha is 1
// everywhere, so RGB only.
PngImage ToPng(const ImageRGBA& image) {
    PngImage png;
    png.width = image.Width();
    png.height = image.Height();
    png.channels = 3;
    png.bits = 8;
    png.pixels.resize(image.PixelCount() * 3);
    const size_t count = image.PixelCount();
    for (size_t i = 0; i < count; ++i) {
        const float* p = image.Data() + i * ImageRGBA::kChannels;
        for (int c = 0; c < 3; ++c) {
            const double encoded = color::SrgbEncode(std::clamp(static_cast<double>(p[c]), 0.0, 1.0));
            png.pixels[i * 3 + static_cast<size_t>(c)] = static_cast<uint16_t>(std::floor(encoded * 255.0 + 0.5));
        }
    }
    return png;
}

}  // namespace

void AddPatternCommand(CLI::App& app) {
    struct Options {
        std::string name;
        std::string output;
        std::string size;
        int cell = 64;
        double stops = patterns::kRampDefaultStops;
        double minValue = patterns::kRampDefaultMinValue;
        bool half = false;
    };
    auto options = std::make_shared<Options>();
    CLI::App* cmd = app.add_subcommand("pattern", "Write a code-generated test pattern (linear, alpha 1)");
    cmd->add_option("NAME", options->name,
                    "grid: numbered equirectangular latitude/longitude grid; checker: grey "
                    "checkerboard (0.8 / 0.05); ramp: horizontal luminance ramp, "
                    "value = min * 2^(stops * (x + 0.5) / width); panorama: level 0 of the "
                    "procedural:WxH input (HDR sun and shadow, grid lines at every scale)")
        ->required()
        ->check(CLI::IsMember({"grid", "checker", "ramp", "panorama"}));
    cmd->add_option("-o,--output", options->output,
                    "Output file: .exr (scene-referred float, linear) or .png (8-bit sRGB)")
        ->required();
    cmd->add_option("--size", options->size,
                    "WIDTHxHEIGHT (default: grid and panorama 2048x1024, checker 1024x1024, ramp 2048x256)");
    cmd->add_option("--cell", options->cell, "checker: cell size in pixels")->capture_default_str();
    cmd->add_option("--stops", options->stops, "ramp: stops from the left edge to the right edge")
        ->capture_default_str();
    cmd->add_option("--min", options->minValue, "ramp: linear value at the left edge (x = 0)")
        ->capture_default_str();
    cmd->add_flag("--half", options->half, "EXR: write half floats instead of 32-bit floats");
    cmd->footer(
        "The grid and the panorama follow ALGORITHMS §1: longitude -180 at the left edge to +180 at the "
        "right, latitude +90 at the top; their EXR output is tagged softcam:projection=spherical.\n"
        "Patterns are computed exactly (integer arithmetic and softcam's deterministic math), "
        "so the same command writes the same pixels on every machine.\n");
    cmd->callback([options] {
        const bool spherical = options->name == "grid" || options->name == "panorama";
        int width = spherical || options->name == "ramp" ? 2048 : 1024;
        int height = spherical || options->name == "checker" ? 1024 : 256;
        if (!options->size.empty()) ParseSize(options->size, "--size", &width, &height);
        const std::string ext = LowerExtension(options->output);
        if (ext != "exr" && ext != "png") {
            throw UsageError("output '" + options->output + "' must end in .exr or .png");
        }
        ImageRGBA image;
        if (options->name == "grid") {
            image = patterns::LatLongGrid(width, height);
        } else if (options->name == "panorama") {
            image = ImageRGBA(width, height);
            for (int y = 0; y < height; ++y)
                for (int x = 0; x < width; ++x) patterns::PanoramaTexel(width, height, x, y, image.Pixel(x, y));
        } else if (options->name == "checker") {
            image = patterns::Checkerboard(width, height, options->cell);
        } else {
            image = patterns::LuminanceRamp(width, height, options->stops, options->minValue);
        }
        if (ext == "png") {
            WritePng(options->output, ToPng(image));
            return;
        }
        ExrWriteOptions exr;
        exr.halfFloat = options->half;
        exr.attributes["softcam:pattern"] = options->name;
        if (spherical) exr.attributes["softcam:projection"] = "spherical";
        WriteExr(options->output, image, exr);
    });
}

}  // namespace softcam::cli
