#include "core/icc_profile.h"

#include <lcms2.h>

#include <cmath>
#include <memory>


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

bool IsSrgbCurve(const cmsToneCurve* curve) {
    if (curve == nullptr) return false;
    for (int i = 0; i <= 32; ++i) {
        const double x = i / 32.0;
        if (std::fabs(cmsEvalToneCurveFloat(curve, float(x)) - color::SrgbDecode(x)) > 1e-3) return false;
    }
    return true;
}

}  // namespace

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
    out.srgbCurve = IsSrgbCurve(static_cast<const cmsToneCurve*>(cmsReadTag(profile.get(), cmsSigRedTRCTag))) &&
                    IsSrgbCurve(static_cast<const cmsToneCurve*>(cmsReadTag(profile.get(), cmsSigGreenTRCTag))) &&
                    IsSrgbCurve(static_cast<const cmsToneCurve*>(cmsReadTag(profile.get(), cmsSigBlueTRCTag)));
    char description[256] = {};
    if (cmsGetProfileInfoASCII(profile.get(), cmsInfoDescription, "en", "US", description, sizeof description) > 0) {
        out.description = description;
    }
    return out;
}

}  // namespace softcam
