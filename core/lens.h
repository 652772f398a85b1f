// Output lenses and the perspective <-> curved blend (ALGORITHMS §3.1, §3.3, §3.4).
//
// A lens maps a camera-local unit direction (X, Y, Z) (X right, Y up, Z along the optical axis)
// to normalised screen coordinates (a, b), b up; the screen position is centre + f (a, -b) with f
// the focal length in pixels per radian. Every lens has the identity Jacobian at the centre, so
// one f serves every lens and every blend.
//
// A blended lens interpolates the screen coordinates of perspective (weight 1 - alpha) and of a
// curved lens (weight alpha). For alpha < 1 the maps are strictly monotone in each of their
// angles on the front hemisphere, hence injective (fold-free), and every visible ray has Z > 0.
#pragma once

#include <optional>
#include <string>

#include "core/geometry.h"

namespace softcam {

enum class LensType { Perspective, Cylindrical, Spherical, Fisheye };
std::string ToString(LensType t);
std::optional<LensType> ParseLensType(const std::string& name);

/// Fisheye radial functions r_F(theta) (ALGORITHMS §3.1); all satisfy r ~ theta near the axis.
enum class FisheyeMapping {
    Equidistant,    ///< r = theta, theta_max = pi (the default, "angular fisheye")
    Stereographic,  ///< r = 2 tan(theta / 2), theta_max < pi (conformal, "little planet")
    Equisolid,      ///< r = 2 sin(theta / 2), theta_max = pi (equal area)
    Orthographic,   ///< r = sin(theta), theta_max = pi / 2
};
std::string ToString(FisheyeMapping m);
std::optional<FisheyeMapping> ParseFisheyeMapping(const std::string& name);

/// r_F(theta) and its derivative.
double FisheyeRadius(FisheyeMapping m, double theta);
double FisheyeRadiusDerivative(FisheyeMapping m, double theta);
/// The largest off-axis angle the pure fisheye shows (stereographic: pi, never reached).
double FisheyeMaxTheta(FisheyeMapping m);
/// Inverse of r_F on [0, FisheyeMaxTheta]; nullopt when r is beyond the rim.
std::optional<double> FisheyeTheta(FisheyeMapping m, double r);

/// The blend weight for a nominal field of view Phi = W / f (radians): smoothstep of
/// t = clamp((Phi - 60 deg) / 60 deg, 0, 1), so perspective below 60 degrees and fully curved
/// above 120 degrees (ALGORITHMS §3.3).
double BlendWeight(double nominalFov);

/// A (possibly blended) output lens.
struct Lens {
    /// The curved lens blended with perspective. LensType::Perspective means pure perspective
    /// whatever alpha says.
    LensType curved = LensType::Spherical;
    FisheyeMapping fisheye = FisheyeMapping::Equidistant;
    /// 0 = perspective, 1 = the pure curved lens.
    double alpha = 0;

    static Lens Perspective() { return Lens{LensType::Perspective, FisheyeMapping::Equidistant, 0}; }
    static Lens Pure(LensType t, FisheyeMapping m = FisheyeMapping::Equidistant) {
        return Lens{t, m, t == LensType::Perspective ? 0.0 : 1.0};
    }

    /// The effective blend weight (0 for perspective).
    double EffectiveAlpha() const { return curved == LensType::Perspective ? 0.0 : alpha; }

    /// Camera direction (need not be unit) -> (a, b). False when the ray is outside the lens's
    /// domain: Z <= 0 for alpha < 1 (never visible, see above), the seam direction itself and the
    /// poles for the pure cylinder, beyond the rim for the pure fisheye.
    bool Forward(const Vec3& cameraDir, Vec2* ab) const;
    /// (a, b) -> unit camera direction. False when (a, b) shows no ray (beyond |a| = pi for pure
    /// cylindrical and spherical lenses, |b| > pi/2 for spherical, beyond the fisheye rim).
    /// Newton iterations with a bisection safeguard, in double, with the project's math (D2).
    bool Inverse(const Vec2& ab, Vec3* cameraDir) const;

    std::string ToString() const;
};

}  // namespace softcam
