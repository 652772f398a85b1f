#include "core/lens.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "core/math.h"

namespace softcam {

std::string ToString(LensType t) {
    switch (t) {
        case LensType::Perspective: return "perspective";
        case LensType::Cylindrical: return "cylindrical";
        case LensType::Spherical: return "spherical";
        case LensType::Fisheye: return "fisheye";
    }
    return "?";
}

std::optional<LensType> ParseLensType(const std::string& name) {
    if (name == "perspective" || name == "rectilinear") return LensType::Perspective;
    if (name == "cylindrical") return LensType::Cylindrical;
    if (name == "spherical" || name == "equirectangular") return LensType::Spherical;
    if (name == "fisheye") return LensType::Fisheye;
    return std::nullopt;
}

std::string ToString(FisheyeMapping m) {
    switch (m) {
        case FisheyeMapping::Equidistant: return "equidistant";
        case FisheyeMapping::Stereographic: return "stereographic";
        case FisheyeMapping::Equisolid: return "equisolid";
        case FisheyeMapping::Orthographic: return "orthographic";
    }
    return "?";
}

std::optional<FisheyeMapping> ParseFisheyeMapping(const std::string& name) {
    if (name == "equidistant" || name == "angular") return FisheyeMapping::Equidistant;
    if (name == "stereographic") return FisheyeMapping::Stereographic;
    if (name == "equisolid" || name == "equal-area") return FisheyeMapping::Equisolid;
    if (name == "orthographic") return FisheyeMapping::Orthographic;
    return std::nullopt;
}

double FisheyeRadius(FisheyeMapping m, double theta) {
    switch (m) {
        case FisheyeMapping::Equidistant: return theta;
        case FisheyeMapping::Stereographic: return 2.0 * dmath::Tan(0.5 * theta);
        case FisheyeMapping::Equisolid: return 2.0 * dmath::Sin(0.5 * theta);
        case FisheyeMapping::Orthographic: return dmath::Sin(theta);
    }
    return theta;
}

double FisheyeRadiusDerivative(FisheyeMapping m, double theta) {
    switch (m) {
        case FisheyeMapping::Equidistant: return 1.0;
        case FisheyeMapping::Stereographic: {
            const double c = dmath::Cos(0.5 * theta);
            return 1.0 / (c * c);
        }
        case FisheyeMapping::Equisolid: return dmath::Cos(0.5 * theta);
        case FisheyeMapping::Orthographic: return dmath::Cos(theta);
    }
    return 1.0;
}

double FisheyeMaxTheta(FisheyeMapping m) {
    return m == FisheyeMapping::Orthographic ? dmath::kHalfPi : dmath::kPi;
}

std::optional<double> FisheyeTheta(FisheyeMapping m, double r) {
    if (!(r >= 0)) return std::nullopt;
    switch (m) {
        case FisheyeMapping::Equidistant:
            if (r > dmath::kPi) return std::nullopt;
            return r;
        case FisheyeMapping::Stereographic: return 2.0 * dmath::Atan(0.5 * r);
        case FisheyeMapping::Equisolid:
            if (r > 2.0) return std::nullopt;
            return 2.0 * dmath::Asin(0.5 * r);
        case FisheyeMapping::Orthographic:
            if (r > 1.0) return std::nullopt;
            return dmath::Asin(r);
    }
    return std::nullopt;
}

double BlendWeight(double nominalFov) {
    const double sixty = dmath::kPi / 3.0;
    const double t = std::clamp((nominalFov - sixty) / sixty, 0.0, 1.0);
    return t * t * (3.0 - 2.0 * t);
}

namespace {

// Solves g(x) = target for a strictly increasing g on the open interval (lo, hi) whose range is
// unbounded above (or at least contains target): Newton steps from x, replaced by bisection
// whenever a step would leave the bracket. Every evaluation narrows the bracket, so it always
// converges; the result is the double where the iteration stops moving.
template <typename F>
double SolveIncreasing(const F& valueAndSlope, double target, double lo, double hi, double x) {
    for (int iteration = 0; iteration < 200; ++iteration) {
        double value, slope;
        valueAndSlope(x, &value, &slope);
        const double error = value - target;
        if (error == 0) return x;
        if (error > 0) {
            hi = x;
        } else {
            lo = x;
        }
        double next = x - error / slope;
        if (!(next > lo && next < hi)) next = 0.5 * (lo + hi);
        if (next == x || std::fabs(next - x) <= 0x1p-53 * std::fabs(x)) return next;
        x = next;
    }
    return x;
}

// Solves k tan(x) + alpha x = t on (-pi/2, pi/2), k > 0 (the P<->C and P<->S blends, §3.4). Odd
// in t, solved for |t| so that the result is exactly odd.
double SolveTanBlend(double k, double alpha, double t) {
    const double magnitude = std::fabs(t);
    if (magnitude == 0) return t;
    auto g = [k, alpha](double x, double* value, double* slope) {
        const double tx = dmath::Tan(x);
        *value = k * tx + alpha * x;
        *slope = k * (1.0 + tx * tx) + alpha;
    };
    // atan(t / (k + alpha)) has g <= t (tan x >= x on [0, pi/2)): a start left of the root, where
    // Newton on this convex function converges monotonically.
    const double start = dmath::Atan(magnitude / (k + alpha));
    const double x = SolveIncreasing(g, magnitude, 0.0, dmath::kHalfPi, start);
    return t < 0 ? -x : x;
}

// Solves (1 - alpha) tan(theta) + alpha r_F(theta) = r on [0, pi/2) (the P<->F blend).
double SolveFisheyeBlend(FisheyeMapping m, double alpha, double r) {
    if (r == 0) return 0;
    auto g = [m, alpha](double x, double* value, double* slope) {
        const double tx = dmath::Tan(x);
        *value = (1.0 - alpha) * tx + alpha * FisheyeRadius(m, x);
        *slope = (1.0 - alpha) * (1.0 + tx * tx) + alpha * FisheyeRadiusDerivative(m, x);
    };
    return SolveIncreasing(g, r, 0.0, dmath::kHalfPi, dmath::Atan(r));
}

}  // namespace

bool Lens::Forward(const Vec3& d, Vec2* ab) const {
    const double alphaEff = EffectiveAlpha();
    if (!(std::isfinite(d.x) && std::isfinite(d.y) && std::isfinite(d.z))) return false;
    // Below alpha = 1 only the front hemisphere is visible (§3.4); behind it tan() would give a
    // wrong-sign but finite position (the behind-camera trap of §9).
    if (alphaEff < 1.0 && !(d.z > 0)) return false;
    if (alphaEff == 0.0) {
        *ab = Vec2(d.x / d.z, d.y / d.z);
        return true;
    }
    const double beta = 1.0 - alphaEff;
    switch (curved) {
        case LensType::Perspective: break;
        case LensType::Cylindrical:
        case LensType::Spherical: {
            const double rho = std::sqrt(d.x * d.x + d.z * d.z);
            const double lambda = dmath::Atan2(d.x, d.z);
            if (curved == LensType::Cylindrical && !(rho > 0)) return false;
            // tan(lambda) = X/Z and tan(phi)/cos(lambda) = Y/Z: no trigonometry for the
            // perspective part.
            const double curvedB =
                curved == LensType::Cylindrical ? d.y / rho : dmath::Atan2(d.y, rho);
            if (beta == 0.0) {
                *ab = Vec2(lambda, curvedB);
            } else {
                *ab = Vec2(beta * (d.x / d.z) + alphaEff * lambda,
                           beta * (d.y / d.z) + alphaEff * curvedB);
            }
            return true;
        }
        case LensType::Fisheye: {
            const double sigma = std::sqrt(d.x * d.x + d.y * d.y);
            const double theta = dmath::Atan2(sigma, d.z);
            if (beta == 0.0 && (theta > FisheyeMaxTheta(fisheye) ||
                                (fisheye == FisheyeMapping::Stereographic && theta >= dmath::kPi)))
                return false;
            if (sigma == 0) {
                if (d.z < 0) return false;  // the antipode maps to the whole rim circle
                *ab = Vec2(0, 0);
                return true;
            }
            const double r = beta == 0.0 ? FisheyeRadius(fisheye, theta)
                                         : beta * (sigma / d.z) + alphaEff * FisheyeRadius(fisheye, theta);
            *ab = Vec2(r * (d.x / sigma), r * (d.y / sigma));
            return true;
        }
    }
    return false;
}

bool Lens::Inverse(const Vec2& ab, Vec3* out) const {
    const double a = ab.x, b = ab.y;
    if (!(std::isfinite(a) && std::isfinite(b))) return false;
    const double alphaEff = EffectiveAlpha();
    if (alphaEff == 0.0) {
        *out = Normalize(Vec3(a, b, 1.0));
        return true;
    }
    const double beta = 1.0 - alphaEff;
    switch (curved) {
        case LensType::Perspective: break;
        case LensType::Cylindrical:
        case LensType::Spherical: {
            double lambda;
            if (beta == 0.0) {
                if (std::fabs(a) > dmath::kPi) return false;
                lambda = a;
            } else {
                lambda = SolveTanBlend(beta, alphaEff, a);  // one value per column
            }
            double sl, cl;
            dmath::SinCos(lambda, &sl, &cl);
            if (curved == LensType::Cylindrical) {
                // b = tan(phi) k(lambda), k = (1 - alpha)/cos(lambda) + alpha.
                const double k = beta == 0.0 ? 1.0 : beta / cl + alphaEff;
                *out = Normalize(Vec3(sl, b / k, cl));
                return true;
            }
            double phi;
            if (beta == 0.0) {
                if (std::fabs(b) > dmath::kHalfPi) return false;
                phi = b;
            } else {
                phi = SolveTanBlend(beta / cl, alphaEff, b);
            }
            *out = DirectionFromLonLat(lambda, phi);
            return true;
        }
        case LensType::Fisheye: {
            const double r = std::sqrt(a * a + b * b);
            if (r == 0) {
                *out = Vec3(0, 0, 1);
                return true;
            }
            double theta;
            if (beta == 0.0) {
                const std::optional<double> t = FisheyeTheta(fisheye, r);
                if (!t) return false;
                theta = *t;
            } else {
                theta = SolveFisheyeBlend(fisheye, alphaEff, r);
            }
            double st, ct;
            dmath::SinCos(theta, &st, &ct);
            *out = Vec3(st * (a / r), st * (b / r), ct);
            return true;
        }
    }
    return false;
}

std::string Lens::ToString() const {
    std::ostringstream s;
    if (EffectiveAlpha() == 0.0) return "perspective";
    s << softcam::ToString(curved);
    if (curved == LensType::Fisheye) s << "(" << softcam::ToString(fisheye) << ")";
    if (alpha < 1.0) s << " blended with perspective, alpha " << alpha;
    return s.str();
}

}  // namespace softcam
