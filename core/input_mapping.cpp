#include "core/input_mapping.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "core/error.h"
#include "core/math.h"

namespace softcam {

std::string ToString(Projection p) {
    switch (p) {
        case Projection::Planar: return "planar";
        case Projection::Cylindrical: return "cylindrical";
        case Projection::Spherical: return "spherical";
    }
    return "?";
}

std::optional<Projection> ParseProjection(const std::string& name) {
    if (name == "planar" || name == "perspective" || name == "rectilinear") return Projection::Planar;
    if (name == "cylindrical" || name == "cylinder") return Projection::Cylindrical;
    if (name == "spherical" || name == "equirectangular" || name == "latlong" || name == "sphere")
        return Projection::Spherical;
    return std::nullopt;
}

InputMapping InputMapping::Spherical(int width, int height, double thetaMin, double thetaMax,
                                     double phiTop, double phiBottom) {
    InputMapping m;
    m.projection = Projection::Spherical;
    m.width = width;
    m.height = height;
    m.thetaLeft = thetaMin;
    m.thetaRight = thetaMax;
    m.top = phiTop;
    m.bottom = phiBottom;
    return m;
}

InputMapping InputMapping::Cylindrical(int width, int height, double thetaMin, double thetaMax,
                                       double elevationTop, double elevationBottom) {
    InputMapping m;
    m.projection = Projection::Cylindrical;
    m.width = width;
    m.height = height;
    m.thetaLeft = thetaMin;
    m.thetaRight = thetaMax;
    m.top = dmath::Tan(elevationTop);
    m.bottom = dmath::Tan(elevationBottom);
    return m;
}

InputMapping InputMapping::FullCylinder(int width, int height) {
    // Square texels on a cylinder of radius W / 2pi: h spans H * 2pi / W, centred on the horizon.
    const double halfH = 0.5 * height * dmath::kTwoPi / width;
    InputMapping m = Cylindrical(width, height, -dmath::kPi, dmath::kPi, 0, 0);
    m.top = halfH;
    m.bottom = -halfH;
    return m;
}

InputMapping InputMapping::Planar(int width, int height, double hfov, double cx, double cy) {
    InputMapping m;
    m.projection = Projection::Planar;
    m.width = width;
    m.height = height;
    m.focal = 0.5 * width / dmath::Tan(0.5 * hfov);
    m.cx = std::isnan(cx) ? 0.5 * width : cx;
    m.cy = std::isnan(cy) ? 0.5 * height : cy;
    return m;
}

InputMapping InputMapping::OpenExrLatLong(int width, int height) {
    // ImfEnvmap.h LatLongMap::direction: longitude = -pi (2 x / (W - 1) - 1) for texel index x,
    // latitude = pi/2 (1 - 2 y / (H - 1)). With texel centres at x + 0.5, u = 0 lies half a
    // column beyond +pi: the extent is slightly wider than 2pi and the first and last columns
    // both hold the seam.
    const double du = dmath::kTwoPi / (width > 1 ? width - 1 : 1);
    const double dv = dmath::kPi / (height > 1 ? height - 1 : 1);
    return Spherical(width, height, dmath::kPi + 0.5 * du, dmath::kPi + 0.5 * du - width * du,
                     dmath::kHalfPi + 0.5 * dv, dmath::kHalfPi + 0.5 * dv - height * dv);
}

bool InputMapping::WrapU() const {
    return projection != Projection::Planar &&
           std::fabs(std::fabs(thetaRight - thetaLeft) - dmath::kTwoPi) < 1e-9;
}

double InputMapping::HorizontalExtent() const {
    if (projection == Projection::Planar) {
        return dmath::Atan(cx / focal) + dmath::Atan((width - cx) / focal);
    }
    return std::fabs(thetaRight - thetaLeft);
}

double InputMapping::TopLatitude() const {
    switch (projection) {
        case Projection::Planar: return dmath::Atan(cy / focal);
        case Projection::Cylindrical: return dmath::Atan(std::max(top, bottom));
        case Projection::Spherical: return std::max(top, bottom);
    }
    return 0;
}

double InputMapping::BottomLatitude() const {
    switch (projection) {
        case Projection::Planar: return -dmath::Atan((height - cy) / focal);
        case Projection::Cylindrical: return dmath::Atan(std::min(top, bottom));
        case Projection::Spherical: return std::min(top, bottom);
    }
    return 0;
}

double InputMapping::VerticalExtent() const { return TopLatitude() - BottomLatitude(); }

double InputMapping::CentreLongitude() const {
    if (projection == Projection::Planar) {
        return dmath::Atan((0.5 * width - cx) / focal);
    }
    return 0.5 * (thetaLeft + thetaRight);
}

Vec3 InputMapping::TexelToDirection(double u, double v) const { return DirectionFromTerms(ColumnTerms(u), RowTerms(v)); }

InputMapping::AxisTerms InputMapping::ColumnTerms(double u) const {
    AxisTerms t;
    if (projection == Projection::Planar) {
        t.a = (u - cx) / focal;
        return t;
    }
    const double theta = thetaLeft + (u / width) * (thetaRight - thetaLeft);
    dmath::SinCos(theta, &t.a, &t.b);  // sin, cos of the longitude
    return t;
}

InputMapping::AxisTerms InputMapping::RowTerms(double v) const {
    AxisTerms t;
    switch (projection) {
        case Projection::Planar:
            t.a = (cy - v) / focal;
            break;
        case Projection::Cylindrical:
            t.a = top + (v / height) * (bottom - top);  // the height on the unit cylinder
            break;
        case Projection::Spherical:
            dmath::SinCos(top + (v / height) * (bottom - top), &t.a, &t.b);  // sin, cos of the latitude
            break;
    }
    return t;
}

Vec3 InputMapping::DirectionFromTerms(const AxisTerms& column, const AxisTerms& row) const {
    Vec3 d;
    switch (projection) {
        case Projection::Planar:
            d = Normalize(Vec3(column.a, row.a, 1.0));
            break;
        case Projection::Cylindrical:
            d = Normalize(Vec3(column.a, row.a, column.b));
            break;
        case Projection::Spherical:
            // DirectionFromLonLat's products: (cos phi sin theta, sin phi, cos phi cos theta).
            d = Vec3(row.b * column.a, row.a, row.b * column.b);
            break;
    }
    return pose * d;
}

TexelHit InputMapping::DirectionToTexel(const Vec3& world) const {
    const Vec3 d = glm::transpose(pose) * world;
    TexelHit hit;
    if (!(std::isfinite(d.x) && std::isfinite(d.y) && std::isfinite(d.z))) return hit;
    if (projection == Projection::Planar) {
        if (!(d.z > 0)) return hit;
        hit.valid = true;
        hit.u = cx + focal * (d.x / d.z);
        hit.v = cy - focal * (d.y / d.z);
        hit.inside = hit.u >= 0 && hit.u <= width && hit.v >= 0 && hit.v <= height;
        return hit;
    }
    const double rho = std::sqrt(d.x * d.x + d.z * d.z);
    double theta = dmath::Atan2(d.x, d.z);
    // Bring theta into [centre - pi, centre + pi) (Pannellum's mod(lambda + pi, 2pi) - pi).
    const double lowest = CentreLongitude() - dmath::kPi;
    if (theta < lowest || theta >= lowest + dmath::kTwoPi) {
        theta -= dmath::kTwoPi * std::floor((theta - lowest) / dmath::kTwoPi);
    }
    hit.u = (theta - thetaLeft) / (thetaRight - thetaLeft) * width;
    if (projection == Projection::Cylindrical) {
        if (rho < 1e-12) return hit;  // a pole cannot be represented on a cylinder
        hit.v = (d.y / rho - top) / (bottom - top) * height;
    } else {
        // atan2 rather than asin: asin loses half the digits near the poles (D9 round trips).
        hit.v = (dmath::Atan2(d.y, rho) - top) / (bottom - top) * height;
    }
    hit.valid = true;
    if (WrapU()) {
        if (hit.u >= width) hit.u -= width;
        if (hit.u < 0) hit.u += width;
        if (hit.u >= width) hit.u = 0;  // -tiny + W rounded up to W
    }
    // Extents are closed: rays through the very edge of a partial panorama (and the poles of a
    // full sphere, v = 0 or v = H) are inside; sampling clamps.
    hit.inside = hit.u >= 0 && hit.u <= width && hit.v >= 0 && hit.v <= height;
    return hit;
}

void InputMapping::Validate() const {
    std::ostringstream why;
    if (width <= 0 || height <= 0) why << "image size " << width << "x" << height << " is empty";
    switch (projection) {
        case Projection::Planar:
            if (!(focal > 0) || !std::isfinite(focal)) why << "planar focal length must be positive";
            if (!std::isfinite(cx) || !std::isfinite(cy)) why << "principal point must be finite";
            break;
        case Projection::Cylindrical:
            if (!(std::fabs(top) < 1e6 && std::fabs(bottom) < 1e6))
                why << "cylinder elevations must be within (-90, 90) degrees";
            [[fallthrough]];
        case Projection::Spherical:
            // At most 360 degrees, plus one column for OpenEXR lat-long maps (D12), whose first
            // and last columns both hold the seam.
            if (!(std::fabs(thetaRight - thetaLeft) > 0) ||
                std::fabs(thetaRight - thetaLeft) >
                    dmath::kTwoPi + dmath::kTwoPi / std::max(1, width - 1) + 1e-9)
                why << "longitude extent must be non-empty and at most 360 degrees";
            if (!(top != bottom)) why << "vertical extent must be non-empty";
            if (projection == Projection::Spherical &&
                (std::max(top, bottom) > dmath::kHalfPi + 0.1 || std::min(top, bottom) < -dmath::kHalfPi - 0.1))
                why << "latitudes must be within [-90, 90] degrees";
            break;
    }
    if (!why.str().empty()) throw UsageError("invalid input mapping: " + why.str());
}

std::string InputMapping::ToString() const {
    std::ostringstream s;
    s << softcam::ToString(projection) << " " << width << "x" << height;
    if (projection == Projection::Planar) {
        s << " hfov " << HorizontalExtent() / kDegrees << " deg, principal point (" << cx << ", "
          << cy << ")";
    } else {
        s << " longitude " << thetaLeft / kDegrees << ".." << thetaRight / kDegrees << " deg, "
          << (projection == Projection::Spherical ? "latitude " : "elevation ")
          << TopLatitude() / kDegrees << ".." << BottomLatitude() / kDegrees << " deg";
    }
    return s.str();
}

}  // namespace softcam
