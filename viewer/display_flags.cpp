#include "viewer/display_flags.h"

#include <algorithm>
#include <cctype>
#include <filesystem>

#include "core/error.h"
#include "core/image_io.h"

namespace softcam::cli {

void AddDisplayOptions(CLI::App* command, DisplayFlags* flags) {
    const std::string group = "Display";
    command->add_option("--display", flags->display,
                        "Display: srgb, p3 (display-p3), rec2020 with the built-in OCIO config; with $OCIO set, "
                        "one of that config's displays (optionally DISPLAY/VIEW)")
        ->capture_default_str()
        ->group(group);
    command->add_option("--display-icc", flags->displayIcc,
                        "A monitor ICC profile (RGB): encode for it with lcms2, relative colorimetric "
                        "(replaces --display; PNG output embeds the profile)")
        ->group(group);
    command->add_option("--bits", flags->bits, "PNG bits per channel: 8 (dithered), 10 (16-bit PNG with sBIT) or 16")
        ->check(CLI::IsMember({8, 10, 16}))
        ->capture_default_str()
        ->group(group);
    command->add_flag("--no-dither", flags->noDither, "No dither on 8-bit output")->group(group);
}

tonemap::DisplaySpec ToDisplaySpec(const DisplayFlags& flags, const std::string& inputColorSpace) {
    tonemap::DisplaySpec spec;
    spec.display = flags.display;
    spec.iccPath = flags.displayIcc;
    spec.bits = flags.bits;
    spec.dither = !flags.noDither;
    // A name the built-in tables know describes the texels' primaries (ColorPipeline::Create's
    // argument); only another name can be a user config's colour space.
    if (!inputColorSpace.empty() && !tonemap::PrimariesForColorSpaceName(inputColorSpace))
        spec.inputColorSpace = inputColorSpace;
    return spec;
}

DisplayOutputKind DisplayOutputFor(const std::string& path) {
    std::string ext = std::filesystem::path(path).extension().string();
    std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return char(std::tolower(c)); });
    if (ext == ".png") return DisplayOutputKind::Png;
    if (ext == ".tif" || ext == ".tiff") return DisplayOutputKind::FloatTiff;
    return DisplayOutputKind::None;
}

void WriteDisplayOutput(const std::string& path, const tonemap::ColorPipeline& pipeline, const ImageRGBA& toned) {
    switch (DisplayOutputFor(path)) {
        case DisplayOutputKind::Png:
            WritePng(path, pipeline.Encode(toned));
            return;
        case DisplayOutputKind::FloatTiff:
            WriteDisplayFloatTiff(path, pipeline.EncodeFloat(toned), pipeline.ColorSpaceTag(), pipeline.IccProfile());
            return;
        case DisplayOutputKind::None:
            break;
    }
    throw UsageError("-o " + path + ": display-referred output must end in .png, .tif or .tiff");
}

}  // namespace softcam::cli
