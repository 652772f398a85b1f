// What an embedded ICC profile says about an RGB image's colour space (D21), read with lcms2:
// the primaries and white of a matrix/TRC RGB profile, and its three tone curves (rTRC, gTRC,
// bTRC), which core/image_io.cpp decodes integer code values through (ALGORITHMS §7.1: decode
// to linear first). LUT-based and grey profiles are not parsed: their images keep the sRGB curve.
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "core/color.h"

namespace softcam {

/// One tone curve of a matrix/TRC profile: device value in [0, 1] -> linear.
///
/// Evaluated by softcam itself in double with dmath's Exp2/Log2 (D2), not by lcms2: lcms2's
/// cmsEvalToneCurveFloat takes a float argument and returns a float, and for sampled curves
/// goes through a 16-bit evaluation, which loses precision before the value is rounded to
/// float once at the end. lcms2 only reads the tags.
struct IccToneCurve {
    /// The ICC parametric function, numbered as lcms2 numbers them (ICC function type + 1):
    ///  1: Y = X^g
    ///  2: Y = (aX + b)^g for X >= -b/a, else 0
    ///  3: Y = (aX + b)^g + c for X >= -b/a, else c
    ///  4: Y = (aX + b)^g for X >= d, else cX             (the sRGB curve's form)
    ///  5: Y = (aX + b)^g + e for X >= d, else cX + f
    ///  0: sampled: `samples` (a `curv` table) evenly spaced over [0, 1], interpolated linearly.
    /// A `curv` with one entry is a type-1 gamma (u8Fixed8), one with none the identity.
    int type = 1;
    std::array<double, 7> params{1, 0, 0, 0, 0, 0, 0};  ///< g, a, b, c, d, e, f
    std::vector<uint16_t> samples;                      ///< type 0 only, at least 2 entries

    /// Y for X = x clamped to [0, 1] (NaN -> 0). Deterministic: the same bits on every CPU.
    double Eval(double x) const;

    static IccToneCurve Gamma(double g);
    /// IEC 61966-2-1 as ICC parametric type 4 (the parameters softcam writes).
    static IccToneCurve Srgb();
    static IccToneCurve Sampled(std::vector<uint16_t> samples);
    bool operator==(const IccToneCurve&) const = default;
};

struct IccColorSpace {
    /// The device primaries and white, recovered from the D50-adapted colorant tags (undoing
    /// the profile's chromatic adaptation: its `chad` tag, else Bradford from its media white).
    color::Chromaticities primaries;
    /// rTRC, gTRC, bTRC as stored (lcms2 has already applied the s15Fixed16 / u8Fixed8 / 16-bit
    /// quantisation of the file). nullopt when a curve tag is missing or unreadable.
    std::optional<std::array<IccToneCurve, 3>> curves;
    /// True when all three tone curves match the sRGB curve within 1/1000 (at 257 points; 8-bit
    /// data is then decoded exactly as softcam decodes sRGB, not through `curves`).
    bool srgbCurve = false;
    std::string description;  ///< the profile's description tag ("" when absent)
};

/// Parses a profile. nullopt when the bytes are not a valid profile or not an RGB matrix/TRC
/// profile (a LUT-based or grey profile); never throws for bad bytes, never writes to lcms2's
/// global error handler (D22).
std::optional<IccColorSpace> ParseIccProfile(const std::vector<uint8_t>& bytes);

/// A v4.3 (or, with version < 4, v2.1) RGB matrix/TRC profile (lcms2) for these primaries and
/// curves, with a description tag. Equal curves are written once and linked, as lcms2 does.
/// Throws IoError when lcms2 cannot build it.
std::vector<uint8_t> MakeIccProfile(const color::Chromaticities& primaries, const std::array<IccToneCurve, 3>& curves,
                                    const std::string& description, double version = 4.3);

}  // namespace softcam
