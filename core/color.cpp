#include "core/color.h"

#include <cmath>

#include "core/math.h"

namespace softcam::color {

bool Chromaticities::Near(const Chromaticities& o, double tol) const {
    const double a[8] = {redX, redY, greenX, greenY, blueX, blueY, whiteX, whiteY};
    const double b[8] = {o.redX, o.redY, o.greenX, o.greenY, o.blueX, o.blueY, o.whiteX, o.whiteY};
    for (int i = 0; i < 8; ++i) {
        if (!(std::fabs(a[i] - b[i]) <= tol)) return false;
    }
    return true;
}

namespace {
double WhiteX(const Vec3& xyz) { return xyz[0] / (xyz[0] + xyz[1] + xyz[2]); }
double WhiteY(const Vec3& xyz) { return xyz[1] / (xyz[0] + xyz[1] + xyz[2]); }

// The white's XYZ with Y = 1: the exact ALGORITHMS §7.3 constants for D65 and D50 (so that the
// documented matrices are reproduced), else derived from xy.
Vec3 WhiteXyz(const Chromaticities& c) {
    const Chromaticities probe{0, 0, 0, 0, 0, 0, c.whiteX, c.whiteY};
    for (const Vec3& w : {kWhiteD65Xyz, kWhiteD50Xyz}) {
        if (std::fabs(WhiteX(w) - probe.whiteX) < 1e-4 && std::fabs(WhiteY(w) - probe.whiteY) < 1e-4) {
            return w;
        }
    }
    return {c.whiteX / c.whiteY, 1.0, (1.0 - c.whiteX - c.whiteY) / c.whiteY};
}
}  // namespace

Chromaticities Rec709() {
    return {0.64, 0.33, 0.30, 0.60, 0.15, 0.06, WhiteX(kWhiteD65Xyz), WhiteY(kWhiteD65Xyz)};
}
Chromaticities ProPhoto() {
    return {0.734699, 0.265301, 0.159597, 0.840403, 0.036598, 0.000105, WhiteX(kWhiteD50Xyz),
            WhiteY(kWhiteD50Xyz)};
}
Chromaticities DisplayP3() {
    return {0.680, 0.320, 0.265, 0.690, 0.150, 0.060, WhiteX(kWhiteD65Xyz), WhiteY(kWhiteD65Xyz)};
}
Chromaticities Rec2020() {
    return {0.708, 0.292, 0.170, 0.797, 0.131, 0.046, WhiteX(kWhiteD65Xyz), WhiteY(kWhiteD65Xyz)};
}
Chromaticities AcesAP1() { return {0.713, 0.293, 0.165, 0.830, 0.128, 0.044, 0.32168, 0.33767}; }

std::optional<Chromaticities> ChromaticitiesByName(const std::string& name) {
    if (name == "srgb" || name == "rec709" || name == "linear-srgb" || name == "lin_srgb") return Rec709();
    if (name == "prophoto" || name == "romm") return ProPhoto();
    if (name == "p3" || name == "display-p3") return DisplayP3();
    if (name == "rec2020") return Rec2020();
    if (name == "acescg" || name == "ap1") return AcesAP1();
    return std::nullopt;
}

std::string NameOf(const Chromaticities& c) {
    // Tolerance 1e-3: files round primaries to 3-4 digits (ProPhoto 0.7347 vs 0.734699).
    if (c.Near(Rec709(), 1e-3)) return "srgb";
    if (c.Near(ProPhoto(), 1e-3)) return "prophoto";
    if (c.Near(DisplayP3(), 1e-3)) return "p3";
    if (c.Near(Rec2020(), 1e-3)) return "rec2020";
    if (c.Near(AcesAP1(), 1e-3)) return "acescg";
    return "custom";
}

Mat3 Multiply(const Mat3& a, const Mat3& b) {
    Mat3 r{};
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) r[i][j] = a[i][0] * b[0][j] + a[i][1] * b[1][j] + a[i][2] * b[2][j];
    return r;
}

Mat3 Inverse(const Mat3& m) {
    const double c00 = m[1][1] * m[2][2] - m[1][2] * m[2][1];
    const double c01 = m[1][2] * m[2][0] - m[1][0] * m[2][2];
    const double c02 = m[1][0] * m[2][1] - m[1][1] * m[2][0];
    const double det = m[0][0] * c00 + m[0][1] * c01 + m[0][2] * c02;
    const double k = 1.0 / det;
    Mat3 r;
    r[0] = {c00 * k, (m[0][2] * m[2][1] - m[0][1] * m[2][2]) * k, (m[0][1] * m[1][2] - m[0][2] * m[1][1]) * k};
    r[1] = {c01 * k, (m[0][0] * m[2][2] - m[0][2] * m[2][0]) * k, (m[0][2] * m[1][0] - m[0][0] * m[1][2]) * k};
    r[2] = {c02 * k, (m[0][1] * m[2][0] - m[0][0] * m[2][1]) * k, (m[0][0] * m[1][1] - m[0][1] * m[1][0]) * k};
    return r;
}

Vec3 Apply(const Mat3& m, const Vec3& v) {
    return {m[0][0] * v[0] + m[0][1] * v[1] + m[0][2] * v[2],
            m[1][0] * v[0] + m[1][1] * v[1] + m[1][2] * v[2],
            m[2][0] * v[0] + m[2][1] * v[1] + m[2][2] * v[2]};
}

bool IsIdentity(const Mat3& m) {
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j)
            if (m[i][j] != (i == j ? 1.0 : 0.0)) return false;
    return true;
}

Mat3 RgbToXyz(const Chromaticities& c) {
    auto xyz = [](double x, double y) -> Vec3 { return {x / y, 1.0, (1.0 - x - y) / y}; };
    const Vec3 r = xyz(c.redX, c.redY), g = xyz(c.greenX, c.greenY), b = xyz(c.blueX, c.blueY);
    const Mat3 p = {{{r[0], g[0], b[0]}, {r[1], g[1], b[1]}, {r[2], g[2], b[2]}}};
    const Vec3 s = Apply(Inverse(p), WhiteXyz(c));
    Mat3 m;
    for (int i = 0; i < 3; ++i) m[i] = {p[i][0] * s[0], p[i][1] * s[1], p[i][2] * s[2]};
    return m;
}

Mat3 Bradford(const Vec3& from, const Vec3& to) {
    const Mat3 mb = {{{0.8951, 0.2664, -0.1614}, {-0.7502, 1.7135, 0.0367}, {0.0389, -0.0685, 1.0296}}};
    const Vec3 lf = Apply(mb, from), lt = Apply(mb, to);
    const Mat3 d = {{{lt[0] / lf[0], 0, 0}, {0, lt[1] / lf[1], 0}, {0, 0, lt[2] / lf[2]}}};
    return Multiply(Inverse(mb), Multiply(d, mb));
}

Mat3 ConversionMatrix(const Chromaticities& from, const Chromaticities& to) {
    if (from == to) return {{{1, 0, 0}, {0, 1, 0}, {0, 0, 1}}};
    const Mat3 toXyz = RgbToXyz(from);
    const Mat3 fromXyz = Inverse(RgbToXyz(to));
    const Vec3 wf = WhiteXyz(from), wt = WhiteXyz(to);
    if (std::fabs(wf[0] - wt[0]) < 1e-9 && std::fabs(wf[2] - wt[2]) < 1e-9) {
        return Multiply(fromXyz, toXyz);
    }
    return Multiply(fromXyz, Multiply(Bradford(wf, wt), toXyz));
}

Vec3 LuminanceWeights(const Chromaticities& c) { return RgbToXyz(c)[1]; }

double SrgbEncode(double l) {
    if (!(l > 0.0031308)) return 12.92 * (l > 0 ? l : 0.0);
    return 1.055 * dmath::Exp2(dmath::Log2(l) / 2.4) - 0.055;
}

double SrgbDecode(double v) {
    if (!(v > 0.04045)) return (v > 0 ? v : 0.0) / 12.92;
    return dmath::Exp2(2.4 * dmath::Log2((v + 0.055) / 1.055));
}

}  // namespace softcam::color
