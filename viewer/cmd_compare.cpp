// `softcam compare A B`: coverage, |Δ| histograms in LSB of 8 bits, PSNR and the worst pixel of
// two images of the same size (core/image_compare.h has the definitions).
#include <OpenImageIO/imageio.h>

#include <CLI/CLI.hpp>
#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "core/error.h"
#include "core/image.h"
#include "core/image_compare.h"
#include "core/image_io.h"
#include "viewer/cli_common.h"

namespace softcam::cli {

namespace {

// Keys in the order they are written, so that the report reads top-down like the text summary.
using Json = nlohmann::ordered_json;

enum class ValueDomain { kEncoded, kLinear };

const char* DomainName(ValueDomain d) { return d == ValueDomain::kEncoded ? "encoded" : "linear"; }

// Integer files (PNG, 8/16-bit TIFF, JPEG, ...) store display-encoded code values.
bool IsIntegerFile(const ImageInfo& info) {
    return info.srgbEncoded || info.pixelType.rfind("uint", 0) == 0 ||
           info.pixelType.rfind("int", 0) == 0;
}

// Reads the code values an integer file stores, as value / max code (0..1), without colour
// conversion and without OpenImageIO's alpha association (which for PNG even applies a gamma),
// so that one LSB is exactly one code value. Grey becomes RGB, a missing alpha becomes 1.
// The header was validated by ProbeImage first (D22); the decoded size is capped the same way
// ReadImage caps it.
ImageRGBA ReadStoredValues(const std::string& path) {
    OIIO::ImageSpec config;
    config.attribute("oiio:UnassociatedAlpha", 1);
    auto in = OIIO::ImageInput::open(path, &config);
    if (!in) throw IoError(path + ": cannot open: " + OIIO::geterror());
    const OIIO::ImageSpec& spec = in->spec();
    const int channels = spec.nchannels;
    if (channels < 1) throw FormatError(path + ": no channels");
    const uint64_t bytes = static_cast<uint64_t>(spec.width) * static_cast<uint64_t>(spec.height) *
                           static_cast<uint64_t>(channels) * sizeof(float);
    if (bytes > ReadOptions{}.maxDecodedBytes) {
        throw FormatError(path + ": decoded image would need " + std::to_string(bytes) +
                          " bytes, more than the memory cap");
    }
    std::vector<float> stored(static_cast<size_t>(bytes / sizeof(float)));
    if (!in->read_image(0, 0, 0, channels, OIIO::TypeDesc::FLOAT, stored.data())) {
        throw FormatError(path + ": cannot decode: " + in->geterror());
    }
    int alpha = spec.alpha_channel;
    if (alpha < 0 && channels == 2) alpha = 1;  // grey + alpha
    const bool grey = channels < 3;
    ImageRGBA image(spec.width, spec.height);
    const size_t count = image.PixelCount();
    for (size_t i = 0; i < count; ++i) {
        const float* s = stored.data() + i * static_cast<size_t>(channels);
        float* p = image.Data() + i * ImageRGBA::kChannels;
        for (int c = 0; c < 3; ++c) p[c] = grey ? s[0] : s[c];
        p[3] = alpha >= 0 && alpha < channels ? s[alpha] : 1.0f;
    }
    return image;
}

struct Input {
    std::string path;
    ImageInfo info;
    bool integer = false;
    ImageRGBA values;
};

ImageRGBA Load(const Input& input, ValueDomain domain) {
    if (domain == ValueDomain::kEncoded) {
        if (input.integer) return ReadStoredValues(input.path);
        return EncodeSrgbForCompare(ReadImage(input.path).pixels);
    }
    return ReadImage(input.path).pixels;
}

std::string HowRead(const Input& input, ValueDomain domain) {
    if (domain == ValueDomain::kLinear) return "linear premultiplied (as decoded by softcam)";
    return input.integer ? "stored code values / max code, straight alpha"
                         : "linear un-premultiplied, sRGB-encoded, straight alpha";
}

Json LocationJson(const ValueLocation& v) {
    if (v.x < 0) return nullptr;
    return {{"x", v.x}, {"y", v.y}, {"channel", ChannelName(v.channel)},
            {"a", v.a}, {"b", v.b}, {"absDelta", v.absDelta}};
}

// The full histogram without its all-zero tail (entries past the largest |Δ|).
Json HistogramJson(const LsbHistogram& h) {
    Json out = Json::array();
    for (int k = 0; k <= MaxLsb(h); ++k) out.push_back(h[static_cast<size_t>(k)]);
    return out;
}

Json BucketsJson(const LsbHistogram& h) {
    const auto buckets = CoarseBuckets(h);
    Json out = Json::object();
    for (int i = 0; i < kCoarseBuckets; ++i) out[kCoarseBucketLabels[static_cast<size_t>(i)]] = buckets[static_cast<size_t>(i)];
    return out;
}

Json InputJson(const Input& input, ValueDomain domain) {
    return {{"path", input.path},
            {"format", input.info.format},
            {"pixelType", input.info.pixelType},
            {"read", HowRead(input, domain)}};
}

Json ReportJson(const Input& a, const Input& b, ValueDomain domain,
                          const ImageComparison& r) {
    Json channels = Json::object();
    for (int c = 0; c < 3; ++c) {
        const ChannelStats& s = r.channels[static_cast<size_t>(c)];
        channels[ChannelName(c)] = {{"lsbHistogram", HistogramJson(s.lsbHistogram)},
                                    {"maxLsb", MaxLsb(s.lsbHistogram)},
                                    {"maxAbsDelta", s.maxAbsDelta},
                                    {"meanAbsDelta", s.meanAbsDelta}};
    }
    Json psnr = nullptr;  // null: infinite (mse == 0)
    if (std::isfinite(r.psnrDb)) psnr = r.psnrDb;
    return {
        {"a", InputJson(a, domain)},
        {"b", InputJson(b, domain)},
        {"values", DomainName(domain)},
        {"width", r.width},
        {"height", r.height},
        {"pixels", r.pixelCount},
        {"identical", r.Identical()},
        {"coverage",
         {{"coveredA", r.coveredA},
          {"coveredB", r.coveredB},
          {"coveredBoth", r.coveredBoth},
          {"mismatchCount", r.coverageMismatchCount}}},
        {"alpha",
         {{"differentCount", r.alphaMismatchCount},
          {"maxAbsDelta", r.maxAlphaDelta},
          {"worst", LocationJson(r.worstAlpha)},
          {"lsbHistogram", HistogramJson(r.alphaLsbHistogram)},
          {"maxLsb", MaxLsb(r.alphaLsbHistogram)}}},
        {"color",
         {{"lsbHistogram", HistogramJson(r.colorLsbHistogram)},
          {"lsbBuckets", BucketsJson(r.colorLsbHistogram)},
          {"pixelMaxLsbHistogram", HistogramJson(r.pixelMaxLsbHistogram)},
          {"maxLsb", MaxLsb(r.colorLsbHistogram)},
          {"channels", channels},
          {"maxAbsDelta", r.maxAbsDelta},
          {"meanAbsDelta", r.meanAbsDelta},
          {"worst", LocationJson(r.worst)},
          {"mse", r.mse},
          {"psnrDb", psnr}}},
    };
}

double Percent(uint64_t part, uint64_t whole) {
    return whole == 0 ? 0.0 : 100.0 * static_cast<double>(part) / static_cast<double>(whole);
}

void PrintText(const Input& a, const Input& b, ValueDomain domain, const ImageComparison& r) {
    std::printf("A: %s (%s, %s)\n", a.path.c_str(), a.info.format.c_str(), a.info.pixelType.c_str());
    std::printf("B: %s (%s, %s)\n", b.path.c_str(), b.info.format.c_str(), b.info.pixelType.c_str());
    std::printf("values: %s (A: %s; B: %s)\n", DomainName(domain), HowRead(a, domain).c_str(),
                HowRead(b, domain).c_str());
    std::printf("size: %dx%d (%llu pixels)\n", r.width, r.height,
                static_cast<unsigned long long>(r.pixelCount));
    std::printf("coverage (alpha > 0): A %llu, B %llu, both %llu; covered in only one: %llu\n",
                static_cast<unsigned long long>(r.coveredA), static_cast<unsigned long long>(r.coveredB),
                static_cast<unsigned long long>(r.coveredBoth),
                static_cast<unsigned long long>(r.coverageMismatchCount));
    std::printf("alpha: %llu pixels differ, max |d| %.9g", static_cast<unsigned long long>(r.alphaMismatchCount),
                r.maxAlphaDelta);
    if (r.worstAlpha.x >= 0) {
        std::printf(" at x=%d y=%d (A %.9g, B %.9g)", r.worstAlpha.x, r.worstAlpha.y, r.worstAlpha.a,
                    r.worstAlpha.b);
    }
    std::printf("\n");
    const uint64_t values = 3 * r.coveredBoth;
    const auto colour = CoarseBuckets(r.colorLsbHistogram);
    const auto pixels = CoarseBuckets(r.pixelMaxLsbHistogram);
    const auto alpha = CoarseBuckets(r.alphaLsbHistogram);
    std::printf("|d| in LSB of 8 bits, pixels covered in both (values clamped to [0, 1]):\n");
    std::printf("  %-6s %14s %9s %14s %9s %14s\n", "LSB", "R,G,B values", "%", "pixels (max)", "%",
                "alpha");
    for (int i = 0; i < kCoarseBuckets; ++i) {
        const size_t k = static_cast<size_t>(i);
        std::printf("  %-6s %14llu %9.5f %14llu %9.5f %14llu\n", kCoarseBucketLabels[k],
                    static_cast<unsigned long long>(colour[k]), Percent(colour[k], values),
                    static_cast<unsigned long long>(pixels[k]), Percent(pixels[k], r.coveredBoth),
                    static_cast<unsigned long long>(alpha[k]));
    }
    std::printf("  largest: R %d, G %d, B %d, A %d LSB\n", MaxLsb(r.channels[0].lsbHistogram),
                MaxLsb(r.channels[1].lsbHistogram), MaxLsb(r.channels[2].lsbHistogram),
                MaxLsb(r.alphaLsbHistogram));
    std::printf("max |d|: %.9g", r.maxAbsDelta);
    if (r.worst.x >= 0) {
        std::printf(" at x=%d y=%d channel %s (A %.9g, B %.9g)", r.worst.x, r.worst.y,
                    ChannelName(r.worst.channel), r.worst.a, r.worst.b);
    }
    std::printf("\nmean |d|: %.9g (R %.9g, G %.9g, B %.9g)\n", r.meanAbsDelta, r.channels[0].meanAbsDelta,
                r.channels[1].meanAbsDelta, r.channels[2].meanAbsDelta);
    if (std::isfinite(r.psnrDb)) {
        std::printf("PSNR: %.6f dB (MSE %.9g)\n", r.psnrDb, r.mse);
    } else {
        std::printf("PSNR: inf (MSE 0)\n");
    }
    std::printf("%s\n", r.Identical() ? "identical" : "different");
}

constexpr const char* kFooter = R"(Values compared (--values):
  encoded  display values in [0, 1]: integer files (PNG, 8/16-bit TIFF, ...) as stored, code
           value / 255 (or / 65535), straight alpha, no colour conversion; float files (EXR,
           HDR) un-premultiplied, clamped and sRGB-encoded.
  linear   the linear premultiplied values softcam decodes (EXR as stored; integer files
           decoded from sRGB).
  auto     (default) encoded when both files are integer files, linear when both are float,
           encoded otherwise (with a notice).
Metrics (a pixel is covered when its alpha is > 0):
  coverage   pixels covered in A, in B, in both; "covered in only one" must be 0 for an exact
             coverage match. Alpha: pixels whose alpha values differ at all, and the largest
             alpha |d| with its pixel.
  |d| LSB    round(|clamp(a) - clamp(b)| * 255) per channel of the pixels covered in both,
             clamp to [0, 1]: histogram buckets 0, 1, 2, 3, 4-7, 8-15, 16-31, 32+ over the R,G,B
             values, over pixels by their largest channel |d|, and over alpha. --json also gives
             the full 0..255 histograms (the all-zero tail left out).
  max |d|    the largest unclamped R,G,B difference, with its pixel (x, y from the top left),
             channel and both values; mean |d| the mean unclamped R,G,B difference.
  PSNR       10 log10(1 / MSE), MSE over the R,G,B values of pixels covered in both, clamped
             to [0, 1] (peak 1). "inf" (JSON null) when the MSE is 0.
Tolerance (--tolerance, sets the exit code; every rule first needs coverage to match exactly):
  r26       (default) RASTER_RULES R26, over the R,G,B values of pixels covered in both:
            |d| <= 1 LSB on at least --fraction (99.5%) of them and <= 3 LSB on every one.
  exact     every value equal, alpha included.
  relative  for float images: e = |a - b| / max(|a|, |b|, --relative-floor) <= --max-relative on
            at least --fraction of the values and <= --max-relative-all on every one; NaN or Inf
            on either side fails the value.
--diff OUT.png writes a heat map of each pixel's largest |d| in LSB: black 0, blue 1, green 2-3,
yellow 4-7, orange 8-31, red 32+, magenta covered in only one image, grey covered in neither.
Exit codes: 0 within the tolerance, 1 outside it (the report says which clause broke), unreadable
files or sizes that differ, 2 bad flags.
)";

Json VerdictJson(const Tolerance& t, const ToleranceVerdict& v) {
    Json j = {{"rule", ToleranceRuleName(t.rule)}, {"pass", v.pass}, {"broken", v.broken},
              {"channels", v.channels}, {"withinMost", v.withinMost}, {"beyondAll", v.beyondAll}};
    if (t.rule == ToleranceRule::kRelative) {
        Json buckets = Json::object();
        for (int k = 0; k < kRelativeBuckets; ++k) buckets[kRelativeBucketLabels[size_t(k)]] = v.relativeHistogram[size_t(k)];
        j["relativeHistogram"] = buckets;
        j["worstRelative"] = std::isfinite(v.worstRelative) ? Json(v.worstRelative) : Json(nullptr);
    }
    return j;
}

void PrintVerdict(const Tolerance& t, const ToleranceVerdict& v) {
    if (t.rule == ToleranceRule::kRelative) {
        std::printf("relative error e = |a - b| / max(|a|, |b|, %g), R,G,B values covered in both:\n", t.relativeFloor);
        for (int k = 0; k < kRelativeBuckets; ++k) {
            std::printf("  %-8s %14llu\n", kRelativeBucketLabels[size_t(k)],
                        static_cast<unsigned long long>(v.relativeHistogram[size_t(k)]));
        }
        std::printf("  largest: %.9g\n", v.worstRelative);
    }
    std::printf("tolerance %s: %s\n", ToleranceRuleName(t.rule), v.pass ? "pass" : "FAIL");
    for (const std::string& b : v.broken) std::printf("  broken: %s\n", b.c_str());
}


}  // namespace

void AddCompareCommand(CLI::App& app) {
    struct Options {
        std::string a;
        std::string b;
        bool json = false;
        std::string values = "auto";
        std::string tolerance = "r26";
        std::string diff;
        Tolerance rule;
    };
    auto options = std::make_shared<Options>();
    CLI::App* cmd = app.add_subcommand(
        "compare",
        "Compare two images of the same size: coverage, per-channel |difference| histogram in "
        "LSB of 8 bits, PSNR, worst pixel");
    cmd->add_option("A", options->a, "First image")->required();
    cmd->add_option("B", options->b, "Second image")->required();
    cmd->add_flag("--json", options->json, "Print one JSON object instead of the text summary");
    cmd->add_option("--values", options->values, "Value domain: auto, encoded or linear")
        ->check(CLI::IsMember({"auto", "encoded", "linear"}))
        ->capture_default_str();
    cmd->add_option("--tolerance", options->tolerance, "Rule that sets the exit code: r26, exact or relative")
        ->check(CLI::IsMember({"r26", "exact", "relative"}))
        ->capture_default_str();
    cmd->add_option("--fraction", options->rule.fraction,
                    "r26 and relative: the share of values that must be within the tight bound")
        ->check(CLI::Range(0.0, 1.0))
        ->capture_default_str();
    cmd->add_option("--max-relative", options->rule.maxRelative, "relative: the tight bound")
        ->check(CLI::PositiveNumber)
        ->capture_default_str();
    cmd->add_option("--max-relative-all", options->rule.maxRelativeAll, "relative: the bound every value must meet")
        ->check(CLI::PositiveNumber)
        ->capture_default_str();
    cmd->add_option("--relative-floor", options->rule.relativeFloor,
                    "relative: magnitudes below this count as this (absolute error near 0)")
        ->check(CLI::PositiveNumber)
        ->capture_default_str();
    cmd->add_option("--diff", options->diff, "Write a heat map of |d| per pixel (PNG)");
    cmd->footer(kFooter);
    cmd->callback([options] {
        Input a{options->a, ProbeImage(options->a), false, {}};
        Input b{options->b, ProbeImage(options->b), false, {}};
        if (a.info.width != b.info.width || a.info.height != b.info.height) {
            throw Error("image sizes differ: " + a.path + " is " + std::to_string(a.info.width) +
                        "x" + std::to_string(a.info.height) + ", " + b.path + " is " +
                        std::to_string(b.info.width) + "x" + std::to_string(b.info.height));
        }
        a.integer = IsIntegerFile(a.info);
        b.integer = IsIntegerFile(b.info);
        ValueDomain domain = ValueDomain::kEncoded;
        if (options->values == "linear") {
            domain = ValueDomain::kLinear;
        } else if (options->values == "auto") {
            if (!a.integer && !b.integer) {
                domain = ValueDomain::kLinear;
            } else if (a.integer != b.integer) {
                Notice("comparing encoded values: " + std::string(a.integer ? "A" : "B") +
                       " is an integer file, " + (a.integer ? "B" : "A") +
                       " is sRGB-encoded from linear (use --values to choose)");
            }
        }
        if (!options->diff.empty()) RefuseToOverwriteInputs(options->diff, {a.path, b.path});
        a.values = Load(a, domain);
        b.values = Load(b, domain);
        const ImageComparison result = CompareImages(a.values, b.values);
        Tolerance rule = options->rule;
        rule.rule = ParseToleranceRule(options->tolerance);
        const ToleranceVerdict verdict = CheckTolerance(a.values, b.values, result, rule);
        if (options->json) {
            Json report = ReportJson(a, b, domain, result);
            report["tolerance"] = VerdictJson(rule, verdict);
            std::printf("%s\n", report.dump().c_str());
        } else {
            PrintText(a, b, domain, result);
            PrintVerdict(rule, verdict);
        }
        if (!options->diff.empty()) WriteCodeValuesPng(options->diff, DifferenceHeatMap(a.values, b.values), false);
        std::fflush(stdout);
        if (!verdict.pass) {
            throw Error("outside the " + std::string(ToleranceRuleName(rule.rule)) + " tolerance: " + verdict.broken.front());
        }
    });
}

}  // namespace softcam::cli
