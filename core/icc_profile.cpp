#include "core/icc_profile.h"

#include <lcms2.h>

#include <algorithm>
#include <cmath>
#include <memory>

#include "core/error.h"
#include "core/math.h"

namespace softcam {

namespace {

/// Closes the profile and deletes its private context (lcms2 reports errors per context, so a
/// bad profile never writes to the global error handler).
struct ProfileDeleter {
    cmsContext context;
    void operator()(void* profile) const {
        if (profile) cmsCloseProfile(profile);
        cmsDeleteContext(context);
    }
};

/// x^g for x >= 0 in double through dmath (D2). Exact for g = 1 and for x = 0 or 1.
double Pow(double x, double g) {
    if (g == 1.0) return x;
    if (!(x > 0.0)) return g > 0.0 ? 0.0 : g == 0.0 ? 1.0 : HUGE_VAL;
    if (x == 1.0) return 1.0;
    return dmath::Exp2(g * dmath::Log2(x));
}

/// lcms2's tone curve as an IccToneCurve: the parameters of a single-segment ICC parametric
/// curve, else the curve's 16-bit table (a `curv` tag's own samples; for anything else lcms2
/// has, lcms2's 4096-entry estimate).
std::optional<IccToneCurve> CurveOf(const cmsToneCurve* curve) {
    if (curve == nullptr) return std::nullopt;
    const cmsInt32Number type = cmsGetToneCurveParametricType(curve);
    const cmsFloat64Number* params = cmsGetToneCurveParams(curve);
    IccToneCurve out;
    if (type >= 1 && type <= 5 && params != nullptr) {
        static constexpr int kCount[6] = {0, 1, 3, 4, 5, 7};
        out.type = type;
        out.params = {0, 0, 0, 0, 0, 0, 0};
        for (int i = 0; i < kCount[type]; ++i) {
            if (!std::isfinite(params[i])) return std::nullopt;
            out.params[static_cast<size_t>(i)] = params[i];
        }
        return out;
    }
    const cmsUInt32Number n = cmsGetToneCurveEstimatedTableEntries(curve);
    const cmsUInt16Number* table = cmsGetToneCurveEstimatedTable(curve);
    if (table == nullptr || n < 2 || n > (1u << 24)) return std::nullopt;
    return IccToneCurve::Sampled(std::vector<uint16_t>(table, table + n));
}

bool IsSrgbCurve(const IccToneCurve& curve) {
    for (int i = 0; i <= 256; ++i) {
        const double x = i / 256.0;
        if (!(std::fabs(curve.Eval(x) - color::SrgbDecode(x)) <= 1e-3)) return false;
    }
    return true;
}

}  // namespace

double IccToneCurve::Eval(double x) const {
    x = x > 0.0 ? std::min(x, 1.0) : 0.0;  // NaN -> 0
    const std::array<double, 7>& p = params;
    const double g = p[0], a = p[1], b = p[2], c = p[3], d = p[4], e = p[5], f = p[6];
    // The same branches as lcms2's DefaultEvalParametricFn (cmsgamma.c), in dmath.
    auto power = [&](double base) { return base > 0.0 ? Pow(base, g) : 0.0; };
    switch (type) {
        case 0: {
            const size_t n = samples.size();
            if (n == 0) return x;
            if (n == 1) return samples[0] / 65535.0;
            const double pos = x * static_cast<double>(n - 1);
            const size_t i = std::min(static_cast<size_t>(pos), n - 2);
            const double t = pos - static_cast<double>(i);
            const double y0 = samples[i], y1 = samples[i + 1];
            return (y0 + (y1 - y0) * t) / 65535.0;
        }
        case 1: return Pow(x, g);
        case 2:
        case 3: {
            const double floor = type == 3 ? c : 0.0;
            if (std::fabs(a) < 1e-5) return floor;  // lcms2's MATRIX_DET_TOLERANCE
            if (x >= -b / a) return power(a * x + b) + floor;
            return floor;
        }
        case 4: return x >= d ? power(a * x + b) : c * x;
        case 5: return x >= d ? power(a * x + b) + e : c * x + f;
        default: return x;
    }
}

IccToneCurve IccToneCurve::Gamma(double g) {
    IccToneCurve c;
    c.type = 1;
    c.params = {g, 0, 0, 0, 0, 0, 0};
    return c;
}

IccToneCurve IccToneCurve::Srgb() {
    IccToneCurve c;
    c.type = 4;
    c.params = {2.4, 1.0 / 1.055, 0.055 / 1.055, 1.0 / 12.92, 0.04045, 0, 0};
    return c;
}

IccToneCurve IccToneCurve::Sampled(std::vector<uint16_t> samples) {
    IccToneCurve c;
    c.type = 0;
    c.params = {0, 0, 0, 0, 0, 0, 0};
    c.samples = std::move(samples);
    return c;
}

std::optional<IccColorSpace> ParseIccProfile(const std::vector<uint8_t>& bytes) {
    if (bytes.size() < 128 || bytes.size() > (64u << 20)) return std::nullopt;
    cmsContext context = cmsCreateContext(nullptr, nullptr);
    if (context == nullptr) return std::nullopt;
    cmsSetLogErrorHandlerTHR(context, [](cmsContext, cmsUInt32Number, const char*) {});
    std::unique_ptr<void, ProfileDeleter> profile(
        cmsOpenProfileFromMemTHR(context, bytes.data(), cmsUInt32Number(bytes.size())), ProfileDeleter{context});
    if (!profile || cmsGetColorSpace(profile.get()) != cmsSigRgbData || !cmsIsMatrixShaper(profile.get())) {
        return std::nullopt;
    }
    const auto* red = static_cast<const cmsCIEXYZ*>(cmsReadTag(profile.get(), cmsSigRedColorantTag));
    const auto* green = static_cast<const cmsCIEXYZ*>(cmsReadTag(profile.get(), cmsSigGreenColorantTag));
    const auto* blue = static_cast<const cmsCIEXYZ*>(cmsReadTag(profile.get(), cmsSigBlueColorantTag));
    if (!red || !green || !blue) return std::nullopt;

    // The colorants are relative to the D50 PCS. Undo the adaptation the profile applied.
    using color::Mat3;
    using color::Vec3;
    Mat3 toDevice = {{{1, 0, 0}, {0, 1, 0}, {0, 0, 1}}};
    Vec3 white = color::kWhiteD50Xyz;
    // `chad` (v4, and v2 profiles that carry it): 9 doubles, row-major, device XYZ -> D50.
    if (const auto* chad = static_cast<const cmsFloat64Number*>(cmsReadTag(profile.get(), cmsSigChromaticAdaptationTag))) {
        const Mat3 m = {{{chad[0], chad[1], chad[2]}, {chad[3], chad[4], chad[5]}, {chad[6], chad[7], chad[8]}}};
        toDevice = color::Inverse(m);
        white = color::Apply(toDevice, color::kWhiteD50Xyz);
    } else if (const auto* wtpt = static_cast<const cmsCIEXYZ*>(cmsReadTag(profile.get(), cmsSigMediaWhitePointTag))) {
        // v2 without chad: the media white is the device white; the colorants were
        // Bradford-adapted from it to D50.
        if (!(wtpt->Y > 0)) return std::nullopt;
        white = {wtpt->X / wtpt->Y, 1.0, wtpt->Z / wtpt->Y};
        toDevice = color::Bradford(color::kWhiteD50Xyz, white);
    }
    auto xy = [](const Vec3& v, double* x, double* y) {
        const double sum = v[0] + v[1] + v[2];
        if (!(sum > 0) || !std::isfinite(sum)) return false;
        *x = v[0] / sum;
        *y = v[1] / sum;
        return true;
    };
    auto device = [&](const cmsCIEXYZ* c) { return color::Apply(toDevice, Vec3{c->X, c->Y, c->Z}); };
    IccColorSpace out;
    color::Chromaticities& c = out.primaries;
    if (!xy(device(red), &c.redX, &c.redY) || !xy(device(green), &c.greenX, &c.greenY) ||
        !xy(device(blue), &c.blueX, &c.blueY) || !xy(white, &c.whiteX, &c.whiteY)) {
        return std::nullopt;
    }
    const std::optional<IccToneCurve> r = CurveOf(static_cast<const cmsToneCurve*>(cmsReadTag(profile.get(), cmsSigRedTRCTag)));
    const std::optional<IccToneCurve> g = CurveOf(static_cast<const cmsToneCurve*>(cmsReadTag(profile.get(), cmsSigGreenTRCTag)));
    const std::optional<IccToneCurve> b = CurveOf(static_cast<const cmsToneCurve*>(cmsReadTag(profile.get(), cmsSigBlueTRCTag)));
    if (r && g && b) {
        out.curves = std::array<IccToneCurve, 3>{*r, *g, *b};
        out.srgbCurve = IsSrgbCurve(*r) && IsSrgbCurve(*g) && IsSrgbCurve(*b);
    }
    char description[256] = {};
    if (cmsGetProfileInfoASCII(profile.get(), cmsInfoDescription, "en", "US", description, sizeof description) > 0) {
        out.description = description;
    }
    return out;
}

std::vector<uint8_t> MakeIccProfile(const color::Chromaticities& c, const std::array<IccToneCurve, 3>& curves,
                                    const std::string& description, double version) {
    cmsContext ctx = cmsCreateContext(nullptr, nullptr);
    if (ctx == nullptr) throw IoError("cannot create an lcms2 context");
    const cmsCIExyY white{c.whiteX, c.whiteY, 1.0};
    const cmsCIExyYTRIPLE primaries{{c.redX, c.redY, 1.0}, {c.greenX, c.greenY, 1.0}, {c.blueX, c.blueY, 1.0}};
    cmsToneCurve* built[3] = {nullptr, nullptr, nullptr};
    cmsToneCurve* use[3] = {nullptr, nullptr, nullptr};
    bool ok = true;
    for (size_t i = 0; i < 3 && ok; ++i) {
        // Equal curves share one lcms2 curve (and one tag).
        for (size_t j = 0; j < i; ++j) {
            if (curves[j] == curves[i]) {
                use[i] = use[j];
                break;
            }
        }
        if (use[i] != nullptr) continue;
        const IccToneCurve& k = curves[i];
        if (k.type == 0) {
            built[i] = k.samples.size() >= 2 ? cmsBuildTabulatedToneCurve16(ctx, cmsUInt32Number(k.samples.size()),
                                                                               k.samples.data())
                                             : nullptr;
        } else {
            built[i] = cmsBuildParametricToneCurve(ctx, k.type, k.params.data());
        }
        use[i] = built[i];
        ok = built[i] != nullptr;
    }
    cmsHPROFILE profile = ok ? cmsCreateRGBProfileTHR(ctx, &white, &primaries, use) : nullptr;
    std::vector<uint8_t> bytes;
    if (profile != nullptr) {
        if (version < 4.0) cmsSetProfileVersion(profile, version);
        cmsMLU* mlu = cmsMLUalloc(ctx, 1);
        cmsMLUsetASCII(mlu, "en", "US", description.c_str());
        cmsWriteTag(profile, cmsSigProfileDescriptionTag, mlu);
        cmsMLUfree(mlu);
        cmsUInt32Number size = 0;
        if (cmsSaveProfileToMem(profile, nullptr, &size) && size > 0) {
            bytes.resize(size);
            if (!cmsSaveProfileToMem(profile, bytes.data(), &size)) bytes.clear();
        }
        cmsCloseProfile(profile);
    }
    for (cmsToneCurve* k : built) {
        if (k) cmsFreeToneCurve(k);
    }
    cmsDeleteContext(ctx);
    if (bytes.empty()) throw IoError("cannot build the ICC profile " + description);
    return bytes;
}

}  // namespace softcam
