// The frame pipeline (DECISIONS D24): open an input, decide how its texels map to directions,
// render a view, and deliver it scene-referred (EXR) or display-encoded (PNG). Shared by the CLI,
// the viewer (issue 6) and bench/.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "core/color.h"
#include "core/image_io.h"
#include "core/input_mapping.h"
#include "core/mip.h"
#include "core/view.h"
#include "raster/exact_renderer.h"

namespace softcam {

/// The input-mapping options every subcommand shares (D20). Unset fields come from the file's
/// metadata, else from inference. All angles in degrees.
struct InputMappingOptions {
    std::optional<std::string> projection;  ///< planar | cylindrical | spherical
    std::optional<double> thetaMin, thetaMax;  ///< longitude extent
    std::optional<double> phiMin, phiMax;      ///< latitude (spherical) or elevation (cylindrical) extent
    std::optional<double> hfov, vfov;          ///< planar: field of view; curved: extent centred on 0
    std::optional<double> cx, cy;              ///< planar principal point, texels
    std::optional<std::string> pose;           ///< "yaw,pitch,roll"
    std::optional<std::string> colorspace;     ///< input colour space name (core/color.h)
};

/// Decides the mapping of an image from explicit options, then the file's metadata ("softcam:*"
/// attributes, OpenEXR `envmap`, D12), then inference (2:1 -> full sphere). Appends a line to
/// `notes` for everything it inferred. Throws UsageError for inconsistent combinations.
InputMapping ResolveInputMapping(const ImageInfo& info, const InputMappingOptions& options,
                                 std::vector<std::string>* notes);
/// The input's primaries: --colorspace, else EXR chromaticities, else an ICC profile's colorants
/// are not yet interpreted (noted), else Rec.709/sRGB (noted).
color::Chromaticities ResolveInputPrimaries(const ImageInfo& info, const InputMappingOptions& options,
                                            std::vector<std::string>* notes);

/// An input ready to render: its pixels as a mip chain, its mapping and colour space.
struct Scene {
    ImageInfo info;
    InputMapping mapping;
    color::Chromaticities primaries;
    MipChain mips;
    std::vector<std::string> notes;
};
/// Reads a whole image into a Scene (plain images; pyramids arrive with issue 3).
Scene LoadScene(const std::string& path, const InputMappingOptions& options);

}  // namespace softcam
