// The display flags every image-producing subcommand shares (docs/colour.md): --display,
// --display-icc, --bits, --no-dither, and the display-referred output kinds they feed.
#pragma once

#include <CLI/CLI.hpp>
#include <string>

#include "core/image.h"
#include "tonemap/color_pipeline.h"

namespace softcam::cli {

struct DisplayFlags {
    std::string display = "srgb";  ///< --display
    std::string displayIcc;        ///< --display-icc FILE ("" = none)
    int bits = 8;                  ///< --bits 8 | 10 | 16 (PNG output)
    bool noDither = false;         ///< --no-dither (8-bit only; 10/16/float are never dithered)
};

/// Registers --display, --display-icc, --bits and --no-dither (in the "Display" group).
void AddDisplayOptions(CLI::App* command, DisplayFlags* flags);

/// The DisplaySpec for ColorPipeline::Create. inputColorSpace: --input-colorspace when it names
/// a colour space of a user's $OCIO config (passed through; ignored with the built-in config).
tonemap::DisplaySpec ToDisplaySpec(const DisplayFlags& flags, const std::string& inputColorSpace = "");

/// What a display-referred output path gets, from its extension: .png -> PNG at --bits (8
/// dithered, 10 as 16-bit with sBIT, 16); .tif/.tiff -> 32-bit float TIFF, display-encoded,
/// undithered (--bits does not apply). Other extensions: not display-referred output.
enum class DisplayOutputKind { None, Png, FloatTiff };
DisplayOutputKind DisplayOutputFor(const std::string& path);

/// Encodes `toned` (premultiplied, display-referred linear, the tone stage's output) with the
/// pipeline and writes it as DisplayOutputFor(path) says, tagged with the display's colour space
/// or the monitor profile. Throws UsageError for a path that is neither PNG nor TIFF.
void WriteDisplayOutput(const std::string& path, const tonemap::ColorPipeline& pipeline, const ImageRGBA& toned);

}  // namespace softcam::cli
