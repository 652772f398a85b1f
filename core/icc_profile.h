// What an embedded ICC profile says about an RGB image's colour space (D21), read with lcms2:
// the primaries and white of a matrix/TRC RGB profile, and whether its tone curve is the sRGB
// curve. (Converting pixels through arbitrary profiles belongs to the colour pipeline, issue 5.)
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "core/color.h"

namespace softcam {

struct IccColorSpace {
    /// The device primaries and white, recovered from the D50-adapted colorant tags (undoing
    /// the profile's chromatic adaptation: its `chad` tag, else Bradford from its media white).
    color::Chromaticities primaries;
    /// True when all three tone curves match the sRGB curve within 1/1000 (8-bit data is then
    /// decoded exactly as softcam decodes sRGB).
    bool srgbCurve = false;
    std::string description;  ///< the profile's description tag ("" when absent)
};

/// Parses a profile. nullopt when the bytes are not a valid profile or not an RGB matrix/TRC
/// profile (a LUT-based or grey profile); never throws for bad bytes.
std::optional<IccColorSpace> ParseIccProfile(const std::vector<uint8_t>& bytes);

}  // namespace softcam
