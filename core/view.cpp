#include "core/view.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <sstream>

#include "core/error.h"
#include "core/math.h"

namespace softcam {

std::string ToString(LensChoice c) {
    switch (c) {
        case LensChoice::Auto: return "auto";
        case LensChoice::Perspective: return "perspective";
        case LensChoice::Cylindrical: return "cylindrical";
        case LensChoice::Spherical: return "spherical";
        case LensChoice::Fisheye: return "fisheye";
    }
    return "?";
}

std::optional<LensChoice> ParseLensChoice(const std::string& name) {
    if (name == "auto") return LensChoice::Auto;
    if (name == "perspective" || name == "rectilinear") return LensChoice::Perspective;
    if (name == "cylindrical") return LensChoice::Cylindrical;
    if (name == "spherical" || name == "equirectangular") return LensChoice::Spherical;
    if (name == "fisheye") return LensChoice::Fisheye;
    return std::nullopt;
}

namespace {

// Shortest text that reads back as the same double.
std::string Exact(double v) {
    char buffer[64];
    const auto result = std::to_chars(buffer, buffer + sizeof buffer, v);
    return std::string(buffer, result.ptr);
}

double ParseNumber(const std::string& key, const std::string& value) {
    double v = 0;
    const char* end = value.data() + value.size();
    const auto result = std::from_chars(value.data(), end, v);
    if (value.empty() || result.ec != std::errc() || result.ptr != end || !std::isfinite(v)) {
        throw UsageError("view: '" + key + "=" + value + "' is not a finite number");
    }
    return v;
}

}  // namespace

std::string ViewSpec::ToString() const {
    std::ostringstream s;
    s << "lens=" << softcam::ToString(lens);
    if (curved) s << ",curved=" << softcam::ToString(*curved);
    s << ",fisheye=" << softcam::ToString(fisheye) << ",fov=" << Exact(fov) << ",yaw=" << Exact(yaw)
      << ",pitch=" << Exact(pitch) << ",roll=" << Exact(roll);
    return s.str();
}

ViewSpec ViewSpec::Parse(const std::string& text, const ViewSpec& base) {
    ViewSpec spec = base;
    std::stringstream stream(text);
    std::string item;
    while (std::getline(stream, item, ',')) {
        if (item.empty()) continue;
        const size_t eq = item.find('=');
        if (eq == std::string::npos) {
            throw UsageError("view: '" + item + "' is not key=value (keys: lens, curved, fisheye, "
                             "fov, yaw, pitch, roll)");
        }
        const std::string key = item.substr(0, eq), value = item.substr(eq + 1);
        if (key == "lens") {
            const auto lens = ParseLensChoice(value);
            if (!lens) throw UsageError("view: unknown lens '" + value + "'");
            spec.lens = *lens;
        } else if (key == "curved") {
            const auto curved = ParseLensType(value);
            if (!curved || *curved == LensType::Perspective)
                throw UsageError("view: curved must be cylindrical, spherical or fisheye, not '" + value + "'");
            spec.curved = *curved;
        } else if (key == "fisheye") {
            const auto mapping = ParseFisheyeMapping(value);
            if (!mapping) throw UsageError("view: unknown fisheye mapping '" + value + "'");
            spec.fisheye = *mapping;
        } else if (key == "fov") {
            spec.fov = ParseNumber(key, value);
        } else if (key == "yaw") {
            spec.yaw = ParseNumber(key, value);
        } else if (key == "pitch") {
            spec.pitch = ParseNumber(key, value);
        } else if (key == "roll") {
            spec.roll = ParseNumber(key, value);
        } else {
            throw UsageError("view: unknown key '" + key + "' (keys: lens, curved, fisheye, fov, yaw, pitch, roll)");
        }
    }
    return spec;
}

ViewSpec ViewSpec::Parse(const std::string& text) { return Parse(text, ViewSpec{}); }

Vec2 View::PixelToLens(double x, double y) const {
    return Vec2((x - 0.5 * width) / focal, (0.5 * height - y) / focal);
}

Vec2 View::LensToPixel(const Vec2& ab) const {
    return Vec2(0.5 * width + focal * ab.x, 0.5 * height - focal * ab.y);
}

bool View::PixelToDirection(double x, double y, Vec3* world) const {
    Vec3 camera;
    if (!lens.Inverse(PixelToLens(x, y), &camera)) return false;
    *world = cameraToWorld * camera;
    return true;
}

bool View::DirectionToPixel(const Vec3& world, Vec2* pixel) const {
    Vec2 ab;
    if (!lens.Forward(glm::transpose(cameraToWorld) * world, &ab)) return false;
    *pixel = LensToPixel(ab);
    return true;
}

double View::NominalFov() const { return width / focal; }

double View::HorizontalFov() const {
    Vec3 edge;
    if (!lens.Inverse(Vec2(0.5 * width / focal, 0.0), &edge)) {
        // Beyond the lens's rim: the image shows everything the lens can.
        if (lens.curved == LensType::Fisheye && lens.EffectiveAlpha() == 1.0)
            return 2.0 * FisheyeMaxTheta(lens.fisheye);
        return dmath::kTwoPi;
    }
    return 2.0 * dmath::Atan2(std::fabs(edge.x), edge.z);
}

std::string View::ToString() const {
    std::ostringstream s;
    s << width << "x" << height << ", " << lens.ToString() << ", f " << focal
      << " px/rad, nominal fov " << NominalFov() / kDegrees << " deg, horizontal fov "
      << HorizontalFov() / kDegrees << " deg";
    return s.str();
}

View ResolveView(const ViewSpec& spec, int width, int height, Projection inputProjection) {
    if (width < 1 || height < 1 || width > 65536 || height > 65536) {
        throw UsageError("output size " + std::to_string(width) + "x" + std::to_string(height) +
                         " must be between 1x1 and 65536x65536");
    }
    if (!std::isfinite(spec.fov) || !std::isfinite(spec.yaw) || !std::isfinite(spec.pitch) ||
        !std::isfinite(spec.roll)) {
        throw UsageError("view angles must be finite");
    }
    if (!(spec.fov > 0)) throw UsageError("fov must be positive, got " + Exact(spec.fov));
    View view;
    view.width = width;
    view.height = height;
    view.cameraToWorld = YawPitchRoll(spec.yaw * kDegrees, spec.pitch * kDegrees, spec.roll * kDegrees);
    const double fov = spec.fov * kDegrees;
    const double halfWidth = 0.5 * width;
    auto refuse = [&](const std::string& lens, const std::string& limit) {
        throw UsageError("fov " + Exact(spec.fov) + " is beyond what the " + lens +
                         " lens can show (" + limit + ")");
    };
    switch (spec.lens) {
        case LensChoice::Perspective:
            if (spec.fov >= 179.0) refuse("perspective", "below 179 degrees");
            view.lens = Lens::Perspective();
            view.focal = halfWidth / dmath::Tan(0.5 * fov);
            break;
        case LensChoice::Cylindrical:
        case LensChoice::Spherical:
            if (spec.fov > 360.0) refuse(ToString(spec.lens), "at most 360 degrees");
            view.lens = Lens::Pure(spec.lens == LensChoice::Cylindrical ? LensType::Cylindrical
                                                                         : LensType::Spherical);
            view.focal = width / fov;
            break;
        case LensChoice::Fisheye: {
            const double maxFov = 2.0 * FisheyeMaxTheta(spec.fisheye) / kDegrees;
            const bool tooWide = spec.fisheye == FisheyeMapping::Stereographic ? spec.fov >= maxFov
                                                                               : spec.fov > maxFov;
            if (tooWide) {
                refuse(ToString(spec.fisheye) + " fisheye",
                       spec.fisheye == FisheyeMapping::Stereographic ? "below 360 degrees"
                                                                     : "at most " + Exact(maxFov) + " degrees");
            }
            view.lens = Lens::Pure(LensType::Fisheye, spec.fisheye);
            view.focal = halfWidth / FisheyeRadius(spec.fisheye, 0.5 * fov);
            break;
        }
        case LensChoice::Auto: {
            if (spec.fov > 360.0) refuse("auto", "a nominal field of view of at most 360 degrees");
            LensType curved = LensType::Perspective;
            if (spec.curved) {
                curved = *spec.curved;
            } else if (inputProjection == Projection::Spherical) {
                curved = LensType::Spherical;
            } else if (inputProjection == Projection::Cylindrical) {
                curved = LensType::Cylindrical;
            }
            view.lens = Lens{curved, spec.fisheye, curved == LensType::Perspective ? 0.0 : BlendWeight(fov)};
            view.focal = width / fov;
            break;
        }
    }
    return view;
}

ViewSpec ApplyViewLimits(const ViewSpec& spec, int width, int height, const InputMapping& input) {
    ViewSpec limited = spec;
    const double extentH = input.HorizontalExtent() / kDegrees;
    const double maxFov = std::min(spec.lens == LensChoice::Perspective ? 178.0 : 360.0,
                                   input.WrapU() ? 360.0 : extentH);
    limited.fov = std::clamp(spec.fov, 1e-6, maxFov);

    const View view = ResolveView(limited, width, height, input.projection);
    // Vertical field of view of this view (the ray through the middle of the top edge).
    Vec3 topRay;
    double vfov = 360.0;
    if (view.lens.Inverse(Vec2(0.0, 0.5 * height / view.focal), &topRay)) {
        vfov = 2.0 * dmath::Atan2(std::fabs(topRay.y), topRay.z) / kDegrees;
    }
    const double top = input.TopLatitude() / kDegrees, bottom = input.BottomLatitude() / kDegrees;
    if (vfov >= top - bottom) {
        limited.pitch = 0.5 * (top + bottom);
    } else {
        limited.pitch = std::clamp(spec.pitch, bottom + 0.5 * vfov, top - 0.5 * vfov);
    }

    if (input.WrapU()) {
        double yaw = std::fmod(spec.yaw, 360.0);
        if (yaw > 180.0) yaw -= 360.0;
        if (yaw <= -180.0) yaw += 360.0;
        limited.yaw = yaw;
    } else {
        const double hfov = view.HorizontalFov() / kDegrees;
        const double centre = input.CentreLongitude() / kDegrees;
        if (hfov >= extentH) {
            limited.yaw = centre;
        } else {
            limited.yaw = std::clamp(spec.yaw, centre - 0.5 * (extentH - hfov), centre + 0.5 * (extentH - hfov));
        }
    }
    return limited;
}

}  // namespace softcam
