// softcam's own deterministic math (DECISIONS D2).
//
// glibc picks different sin/tan/exp variants per CPU and GCC folds libm calls at compile time
// with MPFR, so anything that feeds pixels or exposure (the vertex stage, the lens inverses, LUT
// generation, exposure statistics) uses these functions instead of <cmath>'s transcendentals.
// They are fixed polynomials with fixed range reduction, written as separate multiplies and adds
// (the whole project builds with -ffp-contract=off), so they return the same bits on every x86-64
// CPU, compiler and optimisation level. IEEE-exact operations (sqrt, floor, fabs, ...) may still
// come from <cmath>.
//
// Accuracy contract (tested against libm in tests/core/math_test.cpp): at most 2 ulp over the
// documented ranges (measured: at most 1 ulp from glibc 2.36 everywhere tested). NaN in gives NaN
// out; zeros keep their sign where C99 says so; infinities are handled as noted per function.
// All functions are pure and thread-safe. Results assume the default FP environment (round to
// nearest); FTZ/DAZ only change subnormal arguments and results.
#pragma once

namespace softcam::dmath {

inline constexpr double kPi = 3.14159265358979323846264338327950288;
inline constexpr double kTwoPi = 6.28318530717958647692528676655900577;
inline constexpr double kHalfPi = 1.57079632679489661923132169163975144;
inline constexpr double kLn2 = 0.693147180559945309417232121458176568;
inline constexpr double kLog2e = 1.44269504088896340735992468100189214;

/// sin(x), <= 2 ulp for every finite x: |x| < 2^20 * pi is reduced by a three-part Cody-Waite
/// split of pi/2, larger |x| by an exact Payne-Hanek reduction. sin(+-0) = +-0, sin(+-inf) = NaN.
double Sin(double x);
/// cos(x). Same range as Sin; cos(+-inf) = NaN.
double Cos(double x);
/// Both at once, sharing the range reduction; the same bits as Sin(x) and Cos(x).
void SinCos(double x, double* s, double* c);
/// tan(x). Same range as Sin; next to the poles the result is large but finite (no double is a
/// pole). tan(+-0) = +-0, tan(+-inf) = NaN.
double Tan(double x);
/// atan(x) in [-pi/2, pi/2]; atan(+-inf) = +-pi/2.
double Atan(double x);
/// atan2(y, x) in [-pi, pi], with the C99 (Annex F) conventions for signed zeros and infinities:
/// atan2(+-0, +0) = +-0, atan2(+-0, -0) = +-pi, atan2(+-inf, -inf) = +-3pi/4, and so on.
double Atan2(double y, double x);
/// asin(x) for x in [-1, 1] (asin(+-1) = +-pi/2, asin(+-0) = +-0); NaN outside.
double Asin(double x);
/// acos(x) for x in [-1, 1] (acos(1) = +0, acos(-1) = pi); NaN outside.
double Acos(double x);
/// 2^x; exact for integer x. +inf for x >= 1024; below -1022 the result goes gradually through
/// the subnormals to +0 (2^-1075 rounds to 0). 2^(-inf) = +0.
double Exp2(double x);
/// e^x = 2^(x log2(e)), with x log2(e) carried in extra precision: +inf above ~709.78,
/// subnormal below ~-708.4, +0 below ~-745.13. e^(-inf) = +0.
double Exp(double x);
/// log2(x) for x > 0, subnormals included; exact for powers of two. log2(+-0) = -inf,
/// log2(x < 0) = NaN, log2(+inf) = +inf.
double Log2(double x);
/// ln(x), same domain as Log2.
double Log(double x);

}  // namespace softcam::dmath
