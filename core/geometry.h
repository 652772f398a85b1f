// Small geometric helpers shared by the input mappings, the lenses and the camera.
// Conventions (ALGORITHMS §1): world x right, y up, z forward at yaw = pitch = 0.
#pragma once

#include <glm/mat3x3.hpp>
#include <glm/vec2.hpp>
#include <glm/vec3.hpp>

namespace softcam {

using Vec2 = glm::dvec2;
using Vec3 = glm::dvec3;
using Mat3 = glm::dmat3;  // column-major, as GLM stores it; build with MatFromRows()

inline constexpr double kDegrees = 0.017453292519943295769236907684886127;  // pi / 180

/// The 3x3 matrix with these rows (GLM's constructor takes columns).
Mat3 MatFromRows(const Vec3& r0, const Vec3& r1, const Vec3& r2);
/// R_y(a) = [[cos a,0,sin a],[0,1,0],[-sin a,0,cos a]]: turns +z towards +x (yaw to the right).
Mat3 RotationY(double a);
/// R_x(b) = [[1,0,0],[0,cos b,sin b],[0,-sin b,cos b]]: turns +z towards +y (pitch up).
Mat3 RotationX(double b);
/// R_z(c) = [[cos c,-sin c,0],[sin c,cos c,0],[0,0,1]]: turns +x towards +y (roll).
Mat3 RotationZ(double c);
/// Camera -> world (or input -> world for an input's pose): R_y(yaw) R_x(pitch) R_z(roll).
Mat3 YawPitchRoll(double yaw, double pitch, double roll);

/// The angle between two (not necessarily unit) directions, atan2(|a x b|, a . b): accurate down
/// to ~1e-16 rad, unlike acos (D9). Uses the project's math (core/math.h).
double AngleBetween(const Vec3& a, const Vec3& b);
/// a / |a|; (0,0,0) stays (0,0,0).
Vec3 Normalize(const Vec3& a);

/// Direction of longitude theta and latitude phi: (cos phi sin theta, sin phi, cos phi cos theta).
Vec3 DirectionFromLonLat(double theta, double phi);

}  // namespace softcam
