// The camera: where it looks, through which lens, at what field of view (ALGORITHMS §1, §3;
// DECISIONS D8).
//
// A ViewSpec is what a user asks for (the flags of `softcam render`, or one `--view` string that
// the viewer prints); a View is that request resolved for an output size and an input: focal
// length in pixels per radian, lens with its blend weight, and the camera rotation.
#pragma once

#include <optional>
#include <string>

#include "core/geometry.h"
#include "core/input_mapping.h"
#include "core/lens.h"

namespace softcam {

/// Which lens the user asked for. Auto blends from perspective (below 60 degrees of nominal field
/// of view) to the curved lens that matches the input (above 120 degrees), D8.
enum class LensChoice { Auto, Perspective, Cylindrical, Spherical, Fisheye };
std::string ToString(LensChoice c);
std::optional<LensChoice> ParseLensChoice(const std::string& name);

struct ViewSpec {
    LensChoice lens = LensChoice::Auto;
    /// With lens = Auto: the curved lens to blend towards; unset = the one matching the input
    /// (spherical -> spherical, cylindrical -> cylindrical, planar -> none: perspective only).
    std::optional<LensType> curved;
    FisheyeMapping fisheye = FisheyeMapping::Equidistant;
    /// Degrees. Forced curved lens: the horizontal angular extent of the image. Perspective: the
    /// angle between the rays through the left and right edges (< 179). Auto: the nominal
    /// Phi = W / f that drives the blend (D8).
    double fov = 90;
    double yaw = 0;    ///< degrees, + looks right (towards larger u)
    double pitch = 0;  ///< degrees, + looks up
    double roll = 0;   ///< degrees, + turns the camera's x axis towards its y axis

    /// "lens=auto,curved=spherical,fisheye=equidistant,fov=90,yaw=30,pitch=0,roll=0": every field,
    /// with full precision, so that Parse(ToString()) reproduces the view exactly.
    std::string ToString() const;
    /// Parses a comma-separated list of key=value pairs (any subset, any order; later keys win)
    /// on top of `base`. Keys: lens, curved, fisheye, fov, yaw, pitch, roll. Throws UsageError.
    static ViewSpec Parse(const std::string& text, const ViewSpec& base);
    static ViewSpec Parse(const std::string& text);
};

/// A resolved camera for a width x height output.
struct View {
    int width = 0;
    int height = 0;
    double focal = 1;  ///< f, pixels per radian at the view centre
    Lens lens;
    Mat3 cameraToWorld{1.0};  ///< R_y(yaw) R_x(pitch) R_z(roll)

    /// Normalised lens coordinates of a continuous pixel position (x, y), y down; the centre of
    /// pixel (i, j) is (i + 0.5, j + 0.5): a = (x - W/2)/f, b = (H/2 - y)/f.
    Vec2 PixelToLens(double x, double y) const;
    Vec2 LensToPixel(const Vec2& ab) const;
    /// World direction seen at pixel position (x, y); false where the lens shows no ray.
    bool PixelToDirection(double x, double y, Vec3* world) const;
    /// Pixel position of a world direction; false outside the lens's domain.
    bool DirectionToPixel(const Vec3& world, Vec2* pixel) const;

    /// W / f, radians: the blend's Phi.
    double NominalFov() const;
    /// The true horizontal field of view: the angle between the rays through the middles of the
    /// left and right edges (may exceed pi for curved lenses), radians.
    double HorizontalFov() const;
    std::string ToString() const;
};

/// Resolves a spec for an output size and an input projection (D8). Throws UsageError for a
/// size below 1x1, a perspective fov of 179 degrees or more, a fov beyond what the lens can show
/// (360 for cylindrical, spherical, equidistant and equisolid fisheyes; 180 for orthographic),
/// or non-finite angles.
View ResolveView(const ViewSpec& spec, int width, int height, Projection inputProjection);

/// View limits (ALGORITHMS §3.5): clamps the field of view to the input's horizontal extent (and
/// 360 degrees), the pitch so that the view stays inside the input's vertical extent (or centres
/// it when the view is taller than the extent), and the yaw likewise for partial panoramas; wraps
/// yaw into (-180, 180] for 360-degree inputs. Returns the adjusted spec.
ViewSpec ApplyViewLimits(const ViewSpec& spec, int width, int height, const InputMapping& input);

}  // namespace softcam
