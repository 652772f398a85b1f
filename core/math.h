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
// documented ranges. NaN in gives NaN out; infinities are handled as noted per function.
#pragma once

namespace softcam::dmath {

inline constexpr double kPi = 3.14159265358979323846264338327950288;
inline constexpr double kTwoPi = 6.28318530717958647692528676655900577;
inline constexpr double kHalfPi = 1.57079632679489661923132169163975144;
inline constexpr double kLn2 = 0.693147180559945309417232121458176568;
inline constexpr double kLog2e = 1.44269504088896340735992468100189214;

/// sin(x). Accurate (<= 2 ulp) for |x| <= 2^20 * pi; beyond that the reduction loses accuracy
/// gracefully (documented in the implementation). sin(+-inf) = NaN.
double Sin(double x);
/// cos(x). Same range as Sin.
double Cos(double x);
/// Both at once, sharing the range reduction.
void SinCos(double x, double* s, double* c);
/// tan(x). Same range as Sin; poles give large finite values.
double Tan(double x);
/// atan(x) in [-pi/2, pi/2]; atan(+-inf) = +-pi/2.
double Atan(double x);
/// atan2(y, x) in [-pi, pi], with the C99 conventions for zeros and infinities.
double Atan2(double y, double x);
/// asin(x) for x in [-1, 1]; NaN outside.
double Asin(double x);
/// acos(x) for x in [-1, 1]; NaN outside.
double Acos(double x);
/// 2^x; overflows to +inf above 1024, underflows to 0 (through the subnormals) below -1074.
double Exp2(double x);
/// e^x, as Exp2 with an extra-precise scaling by log2(e).
double Exp(double x);
/// log2(x) for x > 0; log2(0) = -inf, log2(x < 0) = NaN, log2(+inf) = +inf. Subnormals handled.
double Log2(double x);
/// ln(x), same domain as Log2.
double Log(double x);

}  // namespace softcam::dmath
