// Input parameterisations (ALGORITHMS §2): how the texels of an input image map to directions.
//
// Texel coordinates are continuous: texel (i, j) covers [i, i+1) x [j, j+1) and has its centre at
// (i + 0.5, j + 0.5); v grows downwards. Directions are world directions (x right, y up,
// z forward), unit length.
#pragma once

#include <optional>
#include <string>

#include "core/geometry.h"

namespace softcam {

enum class Projection { Planar, Cylindrical, Spherical };
std::string ToString(Projection p);
/// "planar" (alias "perspective", "rectilinear"), "cylindrical", "spherical" (alias
/// "equirectangular", "latlong").
std::optional<Projection> ParseProjection(const std::string& name);

/// Result of DirectionToTexel.
struct TexelHit {
    /// The direction has texel coordinates at all (false: behind a planar image, or a pole of a
    /// cylinder). u and v are meaningless then.
    bool valid = false;
    /// The texel coordinates lie inside the image's extent (0 <= u < W, 0 <= v < H; for 360
    /// inputs u is already wrapped into [0, W)).
    bool inside = false;
    double u = 0;
    double v = 0;
};

/// How a Wi x Hi input image maps to directions. Build one with the factories below; fields are
/// public so that tests and tools can inspect them.
struct InputMapping {
    Projection projection = Projection::Spherical;
    int width = 0;   ///< level-0 size in texels
    int height = 0;

    // Planar: the image lies on the plane z = 1 with focal length `focal` (texels per unit) and
    // principal point (cx, cy) in texel coordinates.
    double focal = 0;
    double cx = 0;
    double cy = 0;

    // Cylindrical and spherical: longitude (radians) at u = 0 and at u = Wi. thetaRight may be
    // smaller than thetaLeft (OpenEXR lat-long maps run from +pi to -pi, D12).
    double thetaLeft = 0;
    double thetaRight = 0;
    // Spherical: latitude (radians) at v = 0 and v = Hi. Cylindrical: height h = tan(elevation) on
    // the unit cylinder at v = 0 and v = Hi.
    double top = 0;
    double bottom = 0;

    /// Input -> world rotation (the optional heading/pitch/roll correction, --pose).
    Mat3 pose{1.0};

    /// A spherical (equirectangular) input over [thetaMin, thetaMax] x [phiBottom, phiTop]
    /// (radians); the defaults give the full sphere.
    static InputMapping Spherical(int width, int height, double thetaMin = -3.14159265358979323846,
                                  double thetaMax = 3.14159265358979323846,
                                  double phiTop = 1.57079632679489661923,
                                  double phiBottom = -1.57079632679489661923);
    /// A cylindrical input over [thetaMin, thetaMax] in longitude and elevations
    /// [elevationBottom, elevationTop] (radians, |elevation| < pi/2).
    static InputMapping Cylindrical(int width, int height, double thetaMin, double thetaMax,
                                    double elevationTop, double elevationBottom);
    /// A full 360-degree cylinder with square texels (radius Wi / 2pi texels), vertically centred.
    static InputMapping FullCylinder(int width, int height);
    /// A planar (perspective) image of horizontal field of view hfov (radians, < pi) with its
    /// principal point at (cx, cy) texels; pass NaN for the image centre.
    static InputMapping Planar(int width, int height, double hfov, double cx, double cy);
    /// OpenEXR's lat-long environment map convention (D12, ImfEnvmap.h): the first column's
    /// centre is longitude +pi, the last column's -pi; the first row's centre is latitude +pi/2,
    /// the last row's -pi/2.
    static InputMapping OpenExrLatLong(int width, int height);

    /// True for inputs that cover 360 degrees of longitude: sample with wrap in u.
    bool WrapU() const;
    /// Horizontal and vertical angular extent in radians (planar: the field of view through the
    /// principal point; cylindrical: vertical extent in elevation).
    double HorizontalExtent() const;
    double VerticalExtent() const;
    /// Latitude (elevation) of the top and bottom edges, radians.
    double TopLatitude() const;
    double BottomLatitude() const;
    /// Longitude of the extent's centre (radians, in the world frame before the pose).
    double CentreLongitude() const;

    /// Unit world direction of texel coordinates (u, v) (ALGORITHMS §2.2). Defined for any (u, v),
    /// also outside the extent (the mapping's natural continuation).
    Vec3 TexelToDirection(double u, double v) const;
    /// TexelToDirection in two halves, for callers that evaluate the points of a grid: what
    /// depends on u alone (a column's terms: planar (u - cx) / focal; otherwise the longitude's
    /// sine and cosine), what depends on v alone (a row's), and their combination.
    /// TexelToDirection(u, v) is DirectionFromTerms(ColumnTerms(u), RowTerms(v)), so the two
    /// give the same bits.
    struct AxisTerms {
        double a = 0, b = 0;
    };
    AxisTerms ColumnTerms(double u) const;
    AxisTerms RowTerms(double v) const;
    Vec3 DirectionFromTerms(const AxisTerms& column, const AxisTerms& row) const;
    /// Texel coordinates of a world direction (ALGORITHMS §2.3), with the +-180 degree wrap.
    /// Outside the extent, `inside` is false but (u, v) still holds the continuation, which the
    /// exact renderer's footprint estimate uses for helper pixels.
    TexelHit DirectionToTexel(const Vec3& world) const;

    /// Throws UsageError if the mapping is inconsistent (zero size, empty extent, |elevation| >=
    /// 90 degrees for a cylinder, planar hfov outside (0, 180), ...).
    void Validate() const;
    std::string ToString() const;
};

}  // namespace softcam
