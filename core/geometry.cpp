#include "core/geometry.h"

#include <cmath>

#include "core/math.h"

namespace softcam {

Mat3 MatFromRows(const Vec3& r0, const Vec3& r1, const Vec3& r2) {
    return Mat3(Vec3(r0.x, r1.x, r2.x), Vec3(r0.y, r1.y, r2.y), Vec3(r0.z, r1.z, r2.z));
}

Mat3 RotationY(double a) {
    double s, c;
    dmath::SinCos(a, &s, &c);
    return MatFromRows({c, 0, s}, {0, 1, 0}, {-s, 0, c});
}

Mat3 RotationX(double b) {
    double s, c;
    dmath::SinCos(b, &s, &c);
    return MatFromRows({1, 0, 0}, {0, c, s}, {0, -s, c});
}

Mat3 RotationZ(double r) {
    double s, c;
    dmath::SinCos(r, &s, &c);
    return MatFromRows({c, -s, 0}, {s, c, 0}, {0, 0, 1});
}

Mat3 YawPitchRoll(double yaw, double pitch, double roll) {
    return RotationY(yaw) * RotationX(pitch) * RotationZ(roll);
}

double AngleBetween(const Vec3& a, const Vec3& b) {
    const Vec3 c = glm::cross(a, b);
    return dmath::Atan2(std::sqrt(glm::dot(c, c)), glm::dot(a, b));
}

Vec3 Normalize(const Vec3& a) {
    const double n = std::sqrt(glm::dot(a, a));
    return n > 0 ? a / n : a;
}

Vec3 DirectionFromLonLat(double theta, double phi) {
    double st, ct, sp, cp;
    dmath::SinCos(theta, &st, &ct);
    dmath::SinCos(phi, &sp, &cp);
    return {cp * st, sp, cp * ct};
}

}  // namespace softcam
