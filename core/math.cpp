// TEMPORARY placeholder that forwards to libm until the deterministic implementation lands.
#include "core/math.h"

#include <cmath>

namespace softcam::dmath {
double Sin(double x) { return std::sin(x); }
double Cos(double x) { return std::cos(x); }
void SinCos(double x, double* s, double* c) { *s = std::sin(x); *c = std::cos(x); }
double Tan(double x) { return std::tan(x); }
double Atan(double x) { return std::atan(x); }
double Atan2(double y, double x) { return std::atan2(y, x); }
double Asin(double x) { return std::asin(x); }
double Acos(double x) { return std::acos(x); }
double Exp2(double x) { return std::exp2(x); }
double Exp(double x) { return std::exp(x); }
double Log2(double x) { return std::log2(x); }
double Log(double x) { return std::log(x); }
}  // namespace softcam::dmath
