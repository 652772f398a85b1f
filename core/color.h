// Colour constants and matrices (ALGORITHMS §1, §7.3; STYLE C9): primaries of every colour
// space softcam knows, RGB->XYZ matrices computed from them in double, Bradford adaptation, and
// the luminance weights. Nothing here is typed inline elsewhere.
#pragma once

#include <array>
#include <optional>
#include <string>

namespace softcam::color {

using Mat3 = std::array<std::array<double, 3>, 3>;  // row-major
using Vec3 = std::array<double, 3>;

/// CIE xy chromaticities of the three primaries and the white point, as in OpenEXR's
/// `chromaticities` attribute.
struct Chromaticities {
    double redX, redY, greenX, greenY, blueX, blueY, whiteX, whiteY;
    bool operator==(const Chromaticities&) const = default;
    /// True when every coordinate is within tol of other's.
    bool Near(const Chromaticities& other, double tol = 1e-4) const;
};

// White points: D65 and D50 are defined by their XYZ (ALGORITHMS §7.3), which fixes xy.
inline constexpr Vec3 kWhiteD65Xyz = {0.95047, 1.0, 1.08883};
inline constexpr Vec3 kWhiteD50Xyz = {0.96422, 1.0, 0.82521};

/// Linear Rec.709 / sRGB primaries, D65 white.
Chromaticities Rec709();
/// ProPhoto / ROMM primaries (ISO 22028-2), D50 white: softcam's working space.
Chromaticities ProPhoto();
/// Display P3 primaries, D65 white.
Chromaticities DisplayP3();
/// ITU-R BT.2020 primaries, D65 white.
Chromaticities Rec2020();
/// ACES AP1 (ACEScg) primaries, ACES white (~D60).
Chromaticities AcesAP1();

/// A named colour space: "srgb" (alias "rec709", "linear-srgb"), "prophoto", "p3", "rec2020",
/// "acescg". Returns nullopt for an unknown name.
std::optional<Chromaticities> ChromaticitiesByName(const std::string& name);
/// The canonical name of known chromaticities (within 1e-4), or "custom".
std::string NameOf(const Chromaticities& c);

/// RGB -> XYZ for these primaries, columns scaled so that RGB (1,1,1) maps to the white's XYZ
/// (Y = 1). For D65/D50 the white XYZ is the constant above, else derived from xy.
Mat3 RgbToXyz(const Chromaticities& c);
/// Bradford chromatic adaptation from one white (XYZ, Y = 1) to another.
Mat3 Bradford(const Vec3& fromWhiteXyz, const Vec3& toWhiteXyz);
/// The linear RGB -> linear RGB matrix from one space to another, Bradford-adapted.
/// Identity (exactly) when the two are equal.
Mat3 ConversionMatrix(const Chromaticities& from, const Chromaticities& to);
/// The Y row of RgbToXyz: luminance weights of the space (ALGORITHMS §1).
Vec3 LuminanceWeights(const Chromaticities& c);

Mat3 Multiply(const Mat3& a, const Mat3& b);
Mat3 Inverse(const Mat3& m);
Vec3 Apply(const Mat3& m, const Vec3& v);
bool IsIdentity(const Mat3& m);

/// The sRGB encoding curve (IEC 61966-2-1) and its inverse, in double (reference versions).
double SrgbEncode(double linear);
double SrgbDecode(double encoded);

}  // namespace softcam::color
