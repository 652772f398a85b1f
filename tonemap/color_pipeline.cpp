#include "tonemap/color_pipeline.h"

#include <OpenColorIO/OpenColorIO.h>
#include <lcms2.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <iterator>
#include <sstream>

#include "core/error.h"
#include "core/fp_env.h"
#include "tonemap/builtin_ocio_config.h"
#include "tonemap/display.h"
#include "tonemap/display_kernel.h"

namespace OCIO = OCIO_NAMESPACE;

namespace softcam::tonemap {

namespace {

std::string Lower(std::string s) {
    std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return char(std::tolower(c)); });
    return s;
}

// The built-in config's displays: softcam's short names, the config's display and colour space.
struct BuiltinDisplay {
    const char* shortName;
    const char* alias;
    const char* ocioDisplay;
    const char* ocioColorSpace;
};
constexpr BuiltinDisplay kBuiltinDisplays[] = {
    {"srgb", "srgb", "sRGB", "srgb_display"},
    {"p3", "display-p3", "Display P3", "p3_display"},
    {"rec2020", "rec2020", "Rec.2020", "rec2020_display"},
};

const BuiltinDisplay* FindBuiltinDisplay(const std::string& name) {
    const std::string n = Lower(name);
    for (const BuiltinDisplay& d : kBuiltinDisplays) {
        if (n == d.shortName || n == d.alias || n == Lower(d.ocioDisplay)) return &d;
    }
    return nullptr;
}

OCIO::ConstConfigRcPtr BuiltinConfig() {
    static const OCIO::ConstConfigRcPtr config = [] {
        std::istringstream text(BuiltinOcioConfig());
        return OCIO::Config::CreateFromStream(text);
    }();
    return config;
}

float RowSum(const float* row) { return (row[0] * 1.0f + row[1] * 1.0f) + row[2] * 1.0f; }

// The matrix in float. A row whose sum is 1 (white -> white: every display matrix, ALGORITHMS
// §7.3) has one element nudged by the fewest ulps (at most 64) that make the kernel's
// (m0 + m1) + m2 exactly 1.0f too: white input then clips to exactly 1, undithered (D15).
std::array<float, 9> ToFloat(const color::Mat3& m) {
    std::array<float, 9> f{};
    for (size_t i = 0; i < 3; ++i) {
        float* row = f.data() + 3 * i;
        for (size_t j = 0; j < 3; ++j) row[j] = float(m[i][j]);
        if (std::fabs(m[i][0] + m[i][1] + m[i][2] - 1.0) > 1e-9 || RowSum(row) == 1.0f) continue;
        double bestChange = 1.0;
        size_t bestJ = 0;
        float bestValue = row[0];
        for (size_t j = 0; j < 3; ++j) {
            const float original = row[j];
            for (float direction : {1.0f, -1.0f}) {
                float v = original;
                for (int k = 0; k < 64; ++k) {
                    v = std::nextafter(v, direction * 1e30f);
                    row[j] = v;
                    if (RowSum(row) == 1.0f) {
                        if (std::fabs(double(v) - original) < bestChange) {
                            bestChange = std::fabs(double(v) - original), bestJ = j, bestValue = v;
                        }
                        break;
                    }
                }
            }
            row[j] = original;
        }
        if (bestChange < 1.0) row[bestJ] = bestValue;
    }
    return f;
}

// Un-premultiplies one pixel for the OCIO and ICC paths, sanitising as the kernel does
// (display_kernel.h): NaN -> 0, colour clamped to +-1e30, alpha to [0, 1].
float StraightPixel(const float* p, float out[3]) {
    float a = std::isnan(p[3]) ? 0.0f : std::clamp(p[3], 0.0f, 1.0f);
    a = a + 0.0f;
    const float denominator = a > 0.0f ? a : 1.0f;
    for (int c = 0; c < 3; ++c) {
        const float v = p[c] / denominator;
        out[c] = std::isnan(v) ? 0.0f : std::clamp(v, -1e30f, 1e30f);
    }
    return a;
}

struct LcmsContextDeleter {
    void operator()(void* c) const { cmsDeleteContext(static_cast<cmsContext>(c)); }
};
struct LcmsTransformDeleter {
    void operator()(void* t) const { cmsDeleteTransform(static_cast<cmsHTRANSFORM>(t)); }
};

void SilentLcmsErrors(cmsContext, cmsUInt32Number, const char*) {}

}  // namespace

struct ColorPipeline::Impl {
    // Path::Kernel: the kernel's parameters and the reference processor.
    DisplayKernel kernel;
    OCIO::ConstCPUProcessorRcPtr reference;
    // Path::Ocio: the user's processor.
    OCIO::ConstCPUProcessorRcPtr processor;
    // Path::Icc: M(input -> ProPhoto) and the lcms2 transform (created with cmsFLAGS_NOCACHE:
    // cmsDoTransform is then safe from several threads).
    std::array<float, 9> toWorking{};
    std::unique_ptr<void, LcmsContextDeleter> lcmsContext;
    std::unique_ptr<void, LcmsTransformDeleter> lcmsTransform;
};

const std::string& BuiltinOcioConfig() {
    static const std::string text(kBuiltinOcioConfigText);
    return text;
}

std::optional<color::Chromaticities> PrimariesForColorSpaceName(const std::string& name) {
    if (auto c = color::ChromaticitiesByName(Lower(name))) return c;
    const std::string n = Lower(name);
    if (n == "lin_prophoto") return color::ProPhoto();
    if (n == "lin_srgb") return color::Rec709();
    if (n == "lin_p3") return color::DisplayP3();
    if (n == "lin_rec2020") return color::Rec2020();
    if (n == "acescg") return color::AcesAP1();
    return std::nullopt;
}

std::string UserOcioConfigPath() {
    const char* env = std::getenv("OCIO");
    return env != nullptr ? std::string(env) : std::string();
}

namespace {

void CheckBits(const DisplaySpec& spec) {
    if (spec.bits != 8 && spec.bits != 10 && spec.bits != 16)
        throw UsageError("--bits: expected 8, 10 or 16, not " + std::to_string(spec.bits));
}

std::vector<uint8_t> ReadProfileBytes(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw IoError("--display-icc " + path + ": cannot open the file");
    std::vector<uint8_t> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    if (in.bad()) throw IoError("--display-icc " + path + ": cannot read the file");
    return bytes;
}

std::string DisplayNames(const OCIO::ConstConfigRcPtr& config) {
    std::string names;
    for (int i = 0; i < config->getNumDisplays(); ++i) names += std::string(names.empty() ? "" : ", ") + config->getDisplay(i);
    return names;
}

}  // namespace

ColorPipeline ColorPipeline::Create(const color::Chromaticities& inputPrimaries, const DisplaySpec& spec) {
    CheckBits(spec);
    ColorPipeline p;
    p.bits_ = spec.bits;
    p.dither_ = spec.dither && spec.bits == 8;
    auto impl = std::make_shared<Impl>();
    const color::Mat3 toWorking = color::ConversionMatrix(inputPrimaries, color::ProPhoto());
    const color::Vec3 workingY = color::LuminanceWeights(color::ProPhoto());
    for (int j = 0; j < 3; ++j) {
        p.luminance_[size_t(j)] =
            float(workingY[0] * toWorking[0][size_t(j)] + workingY[1] * toWorking[1][size_t(j)] +
                  workingY[2] * toWorking[2][size_t(j)]);
    }

    if (!spec.iccPath.empty()) {
        // A monitor profile: lcms2 from linear ProPhoto (D50, the ICC PCS white) to the profile.
        p.path_ = Path::Icc;
        p.icc_ = ReadProfileBytes(spec.iccPath);
        impl->lcmsContext.reset(cmsCreateContext(nullptr, nullptr));
        cmsContext ctx = static_cast<cmsContext>(impl->lcmsContext.get());
        if (ctx == nullptr) throw IoError("cannot create an lcms2 context");
        cmsSetLogErrorHandlerTHR(ctx, SilentLcmsErrors);
        cmsHPROFILE monitor = cmsOpenProfileFromMemTHR(ctx, p.icc_.data(), cmsUInt32Number(p.icc_.size()));
        if (monitor == nullptr)
            throw FormatError("--display-icc " + spec.iccPath + ": not a valid ICC profile (corrupt or truncated)");
        if (cmsGetColorSpace(monitor) != cmsSigRgbData) {
            cmsCloseProfile(monitor);
            throw FormatError("--display-icc " + spec.iccPath + ": not an RGB profile (a display profile must be RGB)");
        }
        const color::Chromaticities w = color::ProPhoto();
        const cmsCIExyY white{w.whiteX, w.whiteY, 1.0};
        const cmsCIExyYTRIPLE primaries{{w.redX, w.redY, 1.0}, {w.greenX, w.greenY, 1.0}, {w.blueX, w.blueY, 1.0}};
        cmsToneCurve* linear = cmsBuildGamma(ctx, 1.0);
        cmsToneCurve* curves[3] = {linear, linear, linear};
        cmsHPROFILE working = cmsCreateRGBProfileTHR(ctx, &white, &primaries, curves);
        cmsFreeToneCurve(linear);
        cmsHTRANSFORM transform =
            working != nullptr ? cmsCreateTransformTHR(ctx, working, TYPE_RGB_FLT, monitor, TYPE_RGB_FLT,
                                                       INTENT_RELATIVE_COLORIMETRIC, cmsFLAGS_NOCACHE)
                               : nullptr;
        char description[256] = "";
        cmsGetProfileInfoASCII(monitor, cmsInfoDescription, "en", "US", description, sizeof description);
        if (working) cmsCloseProfile(working);
        cmsCloseProfile(monitor);
        if (transform == nullptr)
            throw FormatError("--display-icc " + spec.iccPath + ": lcms2 cannot use it as a display profile");
        impl->lcmsTransform.reset(transform);
        impl->toWorking = ToFloat(toWorking);
        p.description_ = "monitor profile " + spec.iccPath + (description[0] ? " (\"" + std::string(description) + "\")" : "") +
                         ", lcms2 relative colorimetric from linear ProPhoto";
        p.tag_ = "";
        p.impl_ = std::move(impl);
        return p;
    }

    const std::string userConfig = UserOcioConfigPath();
    if (!userConfig.empty()) {
        // D16: a user's config. Its scene_linear role (or the named colour space) to a display
        // and view, through OCIO's own CPU processor.
        p.path_ = Path::Ocio;
        OCIO::ConstConfigRcPtr config;
        try {
            config = OCIO::Config::CreateFromFile(userConfig.c_str());
        } catch (const OCIO::ExceptionMissingFile& e) {
            throw IoError("$OCIO " + userConfig + ": " + e.what());
        } catch (const std::exception& e) {
            throw FormatError("$OCIO " + userConfig + ": " + e.what());
        }
        const std::string source = spec.inputColorSpace.empty() ? std::string(OCIO::ROLE_SCENE_LINEAR) : spec.inputColorSpace;
        if (!config->getColorSpace(source.c_str())) {
            throw UsageError(spec.inputColorSpace.empty()
                                 ? "$OCIO " + userConfig + ": the config has no scene_linear role"
                                 : "--input-colorspace: '" + source + "' is not a colour space of the $OCIO config " +
                                       userConfig);
        }
        std::string display = spec.display, view;
        auto hasDisplay = [&](const std::string& name) {
            for (int i = 0; i < config->getNumDisplays(); ++i)
                if (name == config->getDisplay(i)) return true;
            return false;
        };
        if (!hasDisplay(display)) {
            std::string found;
            for (int i = 0; i < config->getNumDisplays(); ++i)
                if (Lower(display) == Lower(config->getDisplay(i))) found = config->getDisplay(i);
            const size_t slash = display.rfind('/');
            if (!found.empty()) {
                display = found;
            } else if (slash != std::string::npos && hasDisplay(display.substr(0, slash))) {
                view = display.substr(slash + 1);
                display = display.substr(0, slash);
            } else if (Lower(spec.display) == "srgb") {
                display = config->getDefaultDisplay();
            } else {
                throw UsageError("--display: '" + spec.display + "' is not a display of the $OCIO config " +
                                 userConfig + " (its displays: " + DisplayNames(config) + ")");
            }
        }
        if (view.empty()) view = config->getDefaultView(display.c_str());
        bool viewFound = false;
        for (int i = 0; i < config->getNumViews(display.c_str()); ++i)
            if (view == config->getView(display.c_str(), i)) viewFound = true;
        if (!viewFound)
            throw UsageError("--display: '" + display + "' of the $OCIO config " + userConfig + " has no view '" + view + "'");
        try {
            OCIO::DisplayViewTransformRcPtr t = OCIO::DisplayViewTransform::Create();
            t->setSrc(source.c_str());
            t->setDisplay(display.c_str());
            t->setView(view.c_str());
            impl->processor = config->getProcessor(t)->getOptimizedCPUProcessor(OCIO::OPTIMIZATION_LOSSLESS);
            // Luminance: the config's luma coefficients (for scene_linear) composed with the
            // source's matrix to scene_linear, probed on the unit vectors (the source is linear).
            double luma[3];
            config->getDefaultLumaCoefs(luma);
            OCIO::ConstCPUProcessorRcPtr toLinear =
                config->getProcessor(source.c_str(), OCIO::ROLE_SCENE_LINEAR)->getDefaultCPUProcessor();
            for (int j = 0; j < 3; ++j) {
                float unit[3] = {0, 0, 0};
                unit[j] = 1.0f;
                toLinear->applyRGB(unit);
                p.luminance_[size_t(j)] = float(luma[0] * unit[0] + luma[1] * unit[1] + luma[2] * unit[2]);
            }
        } catch (const OCIO::Exception& e) {
            throw FormatError("$OCIO " + userConfig + ": " + e.what());
        }
        p.description_ = "display " + display + ", view " + view + " ($OCIO config " + userConfig + ")";
        p.tag_ = "";
        p.impl_ = std::move(impl);
        return p;
    }

    // The built-in config: softcam's kernel.
    const BuiltinDisplay* d = FindBuiltinDisplay(spec.display);
    if (d == nullptr)
        throw UsageError("--display: unknown display '" + spec.display + "' (known: srgb, p3 (display-p3), rec2020)");
    const DisplayTarget target = *DisplayByName(d->shortName);
    p.path_ = Path::Kernel;
    p.curve_ = int(target.curve);
    p.matrix_ = ToFloat(color::Multiply(color::ConversionMatrix(color::ProPhoto(), target.primaries), toWorking));
    impl->kernel.matrix = p.matrix_;
    impl->kernel.tables = &TablesFor(target.curve);
    impl->kernel.maxCode = (1 << spec.bits) - 1;
    impl->kernel.dither = p.dither_;
    impl->reference = BuiltinConfig()->getProcessor("lin_prophoto", d->ocioColorSpace)
                          ->getOptimizedCPUProcessor(OCIO::OPTIMIZATION_LOSSLESS);
    p.description_ = std::string("display ") + d->ocioDisplay + " (built-in OCIO config)";
    p.tag_ = target.name;
    p.impl_ = std::move(impl);
    return p;
}

std::array<float, 3> ColorPipeline::LuminanceWeights() const { return luminance_; }

namespace {

// The OCIO and ICC paths for one row: straight colour through the transform. Fills `encoded`
// with width * stride display-encoded values (stride 3 for lcms2, 4 for OCIO) and `alpha`.
void TransformRow(const ColorPipeline::Impl& impl, bool icc, const float* in, size_t width,
                  std::vector<float>* encoded, std::vector<float>* alpha) {
    const size_t stride = icc ? 3 : 4;
    encoded->resize(width * stride);
    alpha->resize(width);
    for (size_t x = 0; x < width; ++x) {
        float straight[3];
        (*alpha)[x] = StraightPixel(in + 4 * x, straight);
        float* o = encoded->data() + stride * x;
        if (icc) {
            const std::array<float, 9>& m = impl.toWorking;
            for (size_t c = 0; c < 3; ++c)
                o[c] = m[3 * c] * straight[0] + m[3 * c + 1] * straight[1] + m[3 * c + 2] * straight[2];
        } else {
            o[0] = straight[0], o[1] = straight[1], o[2] = straight[2], o[3] = (*alpha)[x];
        }
    }
    if (icc) {
        cmsDoTransform(impl.lcmsTransform.get(), encoded->data(), encoded->data(), cmsUInt32Number(width));
    } else {
        OCIO::PackedImageDesc desc(encoded->data(), long(width), 1, 4);
        impl.processor->apply(desc);
    }
}

}  // namespace

void ColorPipeline::EncodeRow(const ImageRGBA& toned, int y, uint16_t* out) const {
    const size_t width = size_t(toned.Width());
    if (path_ == Path::Kernel) {
        EncodeRowCodes(impl_->kernel, toned.Row(y), width, 0, uint32_t(y), out);
        return;
    }
    // OCIO and ICC: the transform, then the kernel's clip, dither and quantiser.
    const int maxCode = (1 << bits_) - 1;
    const bool icc = path_ == Path::Icc;
    std::vector<float> encoded, alpha;
    TransformRow(*impl_, icc, toned.Row(y), width, &encoded, &alpha);
    const size_t stride = icc ? 3 : 4;
    for (size_t x = 0; x < width; ++x) {
        const float* v = encoded.data() + stride * x;
        const bool dither = dither_ && alpha[x] > 0.0f;
        for (size_t c = 0; c < 3; ++c)
            out[4 * x + c] = QuantiseEncoded(v[c], maxCode, dither, uint32_t(x), uint32_t(y), uint32_t(c));
        out[4 * x + 3] = QuantiseEncoded(alpha[x], maxCode, false, 0, 0, 0);
    }
}

PngImage ColorPipeline::Encode(const ImageRGBA& toned) const {
    PngImage png;
    png.width = toned.Width();
    png.height = toned.Height();
    png.channels = 4;
    png.bits = bits_;
    png.colorSpace = tag_;
    png.iccProfile = icc_;
    png.pixels.resize(toned.PixelCount() * 4);
    const size_t width = size_t(toned.Width());
    tbb::parallel_for(0, toned.Height(), [&](int y) {
        ScopedFpEnvironment fp;
        EncodeRow(toned, y, png.pixels.data() + size_t(y) * width * 4);
    });
    return png;
}

void ColorPipeline::EncodeRgba8(const ImageRGBA& toned, uint8_t* pixels, WindowByteOrder order) const {
    const size_t width = size_t(toned.Width());
    const int shift = std::max(0, bits_ - 8);
    const size_t red = order == WindowByteOrder::Bgra ? 2 : 0, blue = 2 - red;
    tbb::parallel_for(0, toned.Height(), [&](int y) {
        ScopedFpEnvironment fp;
        uint8_t* out = pixels + size_t(y) * width * 4;
        if (path_ == Path::Kernel) {  // the same codes, straight to 8 bits
            EncodeRowRgba8(impl_->kernel, toned.Row(y), width, 0, uint32_t(y), shift, out, order);
            return;
        }
        thread_local std::vector<uint16_t> codes;
        codes.resize(width * 4);
        EncodeRow(toned, y, codes.data());
        for (size_t x = 0; x < width; ++x) {
            out[4 * x + red] = uint8_t(codes[4 * x] >> shift);
            out[4 * x + 1] = uint8_t(codes[4 * x + 1] >> shift);
            out[4 * x + blue] = uint8_t(codes[4 * x + 2] >> shift);
            out[4 * x + 3] = 255;
        }
    });
}

ImageRGBA ColorPipeline::EncodeFloat(const ImageRGBA& toned) const {
    ImageRGBA out(toned.Width(), toned.Height());
    if (path_ == Path::Kernel) {
        EncodeImageFloat(impl_->kernel, toned, &out);
        return out;
    }
    const size_t width = size_t(toned.Width());
    const bool icc = path_ == Path::Icc;
    tbb::parallel_for(0, toned.Height(), [&](int y) {
        ScopedFpEnvironment fp;
        std::vector<float> encoded, alpha;
        TransformRow(*impl_, icc, toned.Row(y), width, &encoded, &alpha);
        const size_t stride = icc ? 3 : 4;
        float* o = out.Row(y);
        for (size_t x = 0; x < width; ++x) {
            const float* v = encoded.data() + stride * x;
            for (size_t c = 0; c < 3; ++c)
                o[4 * x + c] = std::isnan(v[c]) ? 0.0f : std::clamp(v[c], 0.0f, 1.0f) + 0.0f;
            o[4 * x + 3] = alpha[x];
        }
    });
    return out;
}

std::string ColorPipeline::Describe() const { return description_; }

void ColorPipeline::ApplyReferenceOcio(float* rgba, size_t pixels) const {
    if (path_ != Path::Kernel) throw UsageError("ApplyReferenceOcio: only for the built-in config");
    OCIO::PackedImageDesc desc(rgba, long(pixels), 1, 4);
    impl_->reference->apply(desc);
}

}  // namespace softcam::tonemap
