#include "core/image_compare.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <string>
#include <vector>

#include "core/color.h"
#include "core/error.h"

namespace softcam {

const std::array<const char*, kCoarseBuckets> kCoarseBucketLabels = {
    "0", "1", "2", "3", "4-7", "8-15", "16-31", "32+"};

namespace {

double NanToZero(double v) { return v == v ? v : 0.0; }

double Clamp01(double v) { return v > 0.0 ? (v < 1.0 ? v : 1.0) : 0.0; }  // NaN -> 0

// round(|Δ| * 255) of the clamped values; both are in [0, 1], so the result is 0..255.
int LsbDelta(double a, double b) {
    const double d = std::fabs(Clamp01(a) - Clamp01(b)) * 255.0;
    return static_cast<int>(std::floor(d + 0.5));
}

// Partial result of one block of rows; merged in block order so that sums and ties come out the
// same whatever the thread count.
struct Partial {
    uint64_t coveredA = 0, coveredB = 0, coveredBoth = 0;
    uint64_t coverageMismatch = 0, alphaMismatch = 0;
    ValueLocation worstAlpha;
    LsbHistogram alphaHistogram{};
    std::array<ChannelStats, 3> channels{};
    std::array<double, 3> channelSum{};  // unclamped |Δ|
    LsbHistogram colorHistogram{};
    LsbHistogram pixelMaxHistogram{};
    ValueLocation worst;
    double squaredSum = 0.0;  // clamped
};

void AddHistogram(LsbHistogram& into, const LsbHistogram& from) {
    for (int k = 0; k < kLsbLevels; ++k) into[static_cast<size_t>(k)] += from[static_cast<size_t>(k)];
}

// Keeps `candidate` when it is strictly worse: ties keep the earlier value in scan order.
void KeepWorse(ValueLocation& current, const ValueLocation& candidate) {
    if (candidate.absDelta > current.absDelta) current = candidate;
}

void CompareRows(const ImageRGBA& a, const ImageRGBA& b, int y0, int y1, Partial& p) {
    const int width = a.Width();
    for (int y = y0; y < y1; ++y) {
        const float* rowA = a.Row(y);
        const float* rowB = b.Row(y);
        for (int x = 0; x < width; ++x) {
            const float* pa = rowA + static_cast<size_t>(x) * ImageRGBA::kChannels;
            const float* pb = rowB + static_cast<size_t>(x) * ImageRGBA::kChannels;
            const double alphaA = NanToZero(pa[3]);
            const double alphaB = NanToZero(pb[3]);
            const bool coveredA = alphaA > 0.0;
            const bool coveredB = alphaB > 0.0;
            p.coveredA += coveredA;
            p.coveredB += coveredB;
            if (coveredA != coveredB) ++p.coverageMismatch;
            if (alphaA != alphaB) {
                ++p.alphaMismatch;
                KeepWorse(p.worstAlpha, {x, y, 3, alphaA, alphaB, std::fabs(alphaA - alphaB)});
            }
            if (!(coveredA && coveredB)) continue;
            ++p.coveredBoth;
            ++p.alphaHistogram[static_cast<size_t>(LsbDelta(alphaA, alphaB))];
            int pixelMax = 0;
            for (int c = 0; c < 3; ++c) {
                const double va = NanToZero(pa[c]);
                const double vb = NanToZero(pb[c]);
                const double absDelta = std::fabs(va - vb);
                const int lsb = LsbDelta(va, vb);
                const double clampedDelta = Clamp01(va) - Clamp01(vb);
                ChannelStats& stats = p.channels[static_cast<size_t>(c)];
                ++stats.lsbHistogram[static_cast<size_t>(lsb)];
                stats.maxAbsDelta = std::max(stats.maxAbsDelta, absDelta);
                p.channelSum[static_cast<size_t>(c)] += absDelta;
                ++p.colorHistogram[static_cast<size_t>(lsb)];
                pixelMax = std::max(pixelMax, lsb);
                p.squaredSum += clampedDelta * clampedDelta;
                KeepWorse(p.worst, {x, y, c, va, vb, absDelta});
            }
            ++p.pixelMaxHistogram[static_cast<size_t>(pixelMax)];
        }
    }
}

}  // namespace

std::array<uint64_t, kCoarseBuckets> CoarseBuckets(const LsbHistogram& histogram) {
    std::array<uint64_t, kCoarseBuckets> buckets{};
    for (int k = 0; k < kLsbLevels; ++k) {
        int bucket = 0;
        if (k < 4) bucket = k;
        else if (k < 8) bucket = 4;
        else if (k < 16) bucket = 5;
        else if (k < 32) bucket = 6;
        else bucket = 7;
        buckets[static_cast<size_t>(bucket)] += histogram[static_cast<size_t>(k)];
    }
    return buckets;
}

int MaxLsb(const LsbHistogram& histogram) {
    for (int k = kLsbLevels - 1; k >= 0; --k) {
        if (histogram[static_cast<size_t>(k)] > 0) return k;
    }
    return -1;
}

bool ImageComparison::Identical() const {
    return coverageMismatchCount == 0 && alphaMismatchCount == 0 && maxAbsDelta == 0.0;
}

const char* ChannelName(int channel) {
    static constexpr const char* kNames[] = {"R", "G", "B", "A"};
    return channel >= 0 && channel < 4 ? kNames[channel] : "?";
}

ImageComparison CompareImages(const ImageRGBA& a, const ImageRGBA& b) {
    if (a.Width() != b.Width() || a.Height() != b.Height()) {
        throw Error("image sizes differ: " + std::to_string(a.Width()) + "x" +
                    std::to_string(a.Height()) + " vs " + std::to_string(b.Width()) + "x" +
                    std::to_string(b.Height()));
    }
    ImageComparison r;
    r.width = a.Width();
    r.height = a.Height();
    r.pixelCount = a.PixelCount();

    // Blocks depend only on the image size, never on the thread count (determinism).
    constexpr int kRowsPerBlock = 16;
    const int blocks = (r.height + kRowsPerBlock - 1) / kRowsPerBlock;
    std::vector<Partial> partials(static_cast<size_t>(blocks));
    tbb::parallel_for(0, blocks, [&](int block) {
        const int y0 = block * kRowsPerBlock;
        CompareRows(a, b, y0, std::min(r.height, y0 + kRowsPerBlock), partials[static_cast<size_t>(block)]);
    });

    std::array<double, 3> channelSum{};
    double squaredSum = 0.0;
    for (const Partial& p : partials) {
        r.coveredA += p.coveredA;
        r.coveredB += p.coveredB;
        r.coveredBoth += p.coveredBoth;
        r.coverageMismatchCount += p.coverageMismatch;
        r.alphaMismatchCount += p.alphaMismatch;
        KeepWorse(r.worstAlpha, p.worstAlpha);
        AddHistogram(r.alphaLsbHistogram, p.alphaHistogram);
        for (size_t c = 0; c < 3; ++c) {
            AddHistogram(r.channels[c].lsbHistogram, p.channels[c].lsbHistogram);
            r.channels[c].maxAbsDelta = std::max(r.channels[c].maxAbsDelta, p.channels[c].maxAbsDelta);
            channelSum[c] += p.channelSum[c];
        }
        AddHistogram(r.colorLsbHistogram, p.colorHistogram);
        AddHistogram(r.pixelMaxLsbHistogram, p.pixelMaxHistogram);
        KeepWorse(r.worst, p.worst);
        squaredSum += p.squaredSum;
    }
    r.maxAlphaDelta = r.worstAlpha.absDelta;
    r.maxAbsDelta = r.worst.absDelta;
    if (r.coveredBoth > 0) {
        const double n = static_cast<double>(r.coveredBoth);
        for (size_t c = 0; c < 3; ++c) r.channels[c].meanAbsDelta = channelSum[c] / n;
        r.meanAbsDelta = (channelSum[0] + channelSum[1] + channelSum[2]) / (3.0 * n);
        r.mse = squaredSum / (3.0 * n);
    }
    // Peak 1 (values clamped to [0, 1]): PSNR = 10 log10(1 / MSE). A report, not a pixel, so
    // libm's log10 is fine here.
    r.psnrDb = r.mse > 0.0 ? -10.0 * std::log10(r.mse) : std::numeric_limits<double>::infinity();
    return r;
}

ImageRGBA EncodeSrgbForCompare(const ImageRGBA& linearPremultiplied) {
    ImageRGBA out(linearPremultiplied.Width(), linearPremultiplied.Height());
    const size_t count = linearPremultiplied.PixelCount();
    const float* src = linearPremultiplied.Data();
    float* dst = out.Data();
    for (size_t i = 0; i < count; ++i) {
        const float* p = src + i * ImageRGBA::kChannels;
        float* q = dst + i * ImageRGBA::kChannels;
        const double alpha = Clamp01(p[3]);
        for (int c = 0; c < 3; ++c) {
            const double straight = alpha > 0.0 ? NanToZero(p[c]) / NanToZero(p[3]) : 0.0;
            q[c] = static_cast<float>(color::SrgbEncode(Clamp01(straight)));
        }
        q[3] = static_cast<float>(alpha);
    }
    return out;
}

ToleranceRule ParseToleranceRule(const std::string& name) {
    if (name == "r26") return ToleranceRule::kR26;
    if (name == "exact") return ToleranceRule::kExact;
    if (name == "relative") return ToleranceRule::kRelative;
    throw UsageError("unknown tolerance rule '" + name + "' (r26, exact or relative)");
}

const char* ToleranceRuleName(ToleranceRule rule) {
    switch (rule) {
        case ToleranceRule::kR26: return "r26";
        case ToleranceRule::kExact: return "exact";
        case ToleranceRule::kRelative: return "relative";
    }
    return "?";
}

const std::array<const char*, kRelativeBuckets> kRelativeBucketLabels = {
    "0", "<=2^-12", "<=2^-10", "<=2^-8", "<=2^-6", "<=2^-4", "<=2^-2", ">2^-2"};

namespace {

int RelativeBucket(double e) {
    if (e == 0.0) return 0;
    for (int k = 1; k < kRelativeBuckets - 1; ++k) {
        if (e <= std::ldexp(1.0, -14 + 2 * k)) return k;
    }
    return kRelativeBuckets - 1;
}

std::string Percent(uint64_t part, uint64_t whole) {
    char buffer[32];
    std::snprintf(buffer, sizeof buffer, "%.4f%%", whole == 0 ? 0.0 : 100.0 * double(part) / double(whole));
    return buffer;
}

}  // namespace

ToleranceVerdict CheckTolerance(const ImageRGBA& a, const ImageRGBA& b, const ImageComparison& comparison,
                                const Tolerance& tolerance, const ChannelExcuse& excuse) {
    ToleranceVerdict v;
    if (comparison.coverageMismatchCount != 0) {
        v.broken.push_back(std::to_string(comparison.coverageMismatchCount) +
                           " pixels are covered in only one image (coverage must match exactly)");
    }
    if (tolerance.rule == ToleranceRule::kExact) {
        if (comparison.alphaMismatchCount != 0) {
            v.broken.push_back(std::to_string(comparison.alphaMismatchCount) + " pixels differ in alpha");
        }
        if (comparison.maxAbsDelta != 0.0) {
            v.broken.push_back("colour differs: max |d| " + std::to_string(comparison.maxAbsDelta) + " (" +
                               std::to_string(MaxLsb(comparison.colorLsbHistogram)) + " LSB)");
        }
        v.channels = 3 * comparison.coveredBoth;
        v.pass = v.broken.empty() && comparison.Identical();
        return v;
    }
    const bool relative = tolerance.rule == ToleranceRule::kRelative;
    // Serial in scan order: the counts and the first unexcused channel do not depend on threads.
    for (int y = 0; y < a.Height(); ++y) {
        const float* rowA = a.Row(y);
        const float* rowB = b.Row(y);
        for (int x = 0; x < a.Width(); ++x) {
            const float* pa = rowA + size_t(x) * ImageRGBA::kChannels;
            const float* pb = rowB + size_t(x) * ImageRGBA::kChannels;
            if (!(pa[3] > 0.0f && pb[3] > 0.0f)) continue;
            for (int c = 0; c < 3; ++c) {
                ++v.channels;
                bool most = false, all = false;
                double delta = 0.0;
                if (relative) {
                    const double va = pa[c], vb = pb[c];
                    double e = std::numeric_limits<double>::infinity();
                    if (std::isfinite(va) && std::isfinite(vb)) {
                        delta = std::fabs(va - vb);
                        e = delta / std::max({std::fabs(va), std::fabs(vb), tolerance.relativeFloor});
                    }
                    ++v.relativeHistogram[size_t(RelativeBucket(e))];
                    v.worstRelative = std::max(v.worstRelative, e);
                    most = e <= tolerance.maxRelative;
                    all = e <= tolerance.maxRelativeAll;
                } else {
                    const int lsb = LsbDelta(pa[c], pb[c]);
                    delta = lsb;
                    most = lsb <= tolerance.mostLsb;
                    all = lsb <= tolerance.allLsb;
                }
                if (most) ++v.withinMost;
                if (all) continue;
                if (excuse && excuse(x, y, c)) {
                    ++v.excused;
                    continue;
                }
                if (v.beyondAll++ == 0) v.firstBeyond = {x, y, c, pa[c], pb[c], delta};
            }
        }
    }
    const double needed = tolerance.fraction * double(v.channels);
    char buffer[256];
    if (double(v.withinMost) < needed) {
        if (relative) {
            std::snprintf(buffer, sizeof buffer, "only %s of the channels have relative error <= %g (%s needed)",
                          Percent(v.withinMost, v.channels).c_str(), tolerance.maxRelative,
                          Percent(uint64_t(std::ceil(needed)), v.channels).c_str());
        } else {
            std::snprintf(buffer, sizeof buffer, "only %s of the channels are within %d LSB (%s needed)",
                          Percent(v.withinMost, v.channels).c_str(), tolerance.mostLsb,
                          Percent(uint64_t(std::ceil(needed)), v.channels).c_str());
        }
        v.broken.push_back(buffer);
    }
    if (v.beyondAll != 0) {
        const ValueLocation& w = v.firstBeyond;
        if (relative) {
            std::snprintf(buffer, sizeof buffer,
                          "%llu channels have relative error > %g; the first at x=%d y=%d %s: %.9g vs %.9g",
                          static_cast<unsigned long long>(v.beyondAll), tolerance.maxRelativeAll, w.x, w.y,
                          ChannelName(w.channel), w.a, w.b);
        } else {
            std::snprintf(buffer, sizeof buffer, "%llu channels differ by more than %d LSB; the first at x=%d y=%d %s: %.0f LSB",
                          static_cast<unsigned long long>(v.beyondAll), tolerance.allLsb, w.x, w.y,
                          ChannelName(w.channel), w.absDelta);
        }
        v.broken.push_back(buffer);
    }
    v.pass = v.broken.empty();
    return v;
}

ImageRGBA DifferenceHeatMap(const ImageRGBA& a, const ImageRGBA& b) {
    if (a.Width() != b.Width() || a.Height() != b.Height()) {
        throw Error("image sizes differ: " + std::to_string(a.Width()) + "x" + std::to_string(a.Height()) + " and " +
                    std::to_string(b.Width()) + "x" + std::to_string(b.Height()));
    }
    ImageRGBA out(a.Width(), a.Height());
    struct Colour { float r, g, b; };
    const auto ramp = [](int lsb) -> Colour {
        if (lsb == 0) return {0, 0, 0};
        if (lsb == 1) return {0.15f, 0.3f, 1.0f};
        if (lsb <= 3) return {0.1f, 0.85f, 0.2f};
        if (lsb <= 7) return {1.0f, 0.95f, 0.1f};
        if (lsb <= 31) return {1.0f, 0.55f, 0.0f};
        return {1.0f, 0.0f, 0.0f};
    };
    tbb::parallel_for(0, a.Height(), [&](int y) {
        for (int x = 0; x < a.Width(); ++x) {
            const float* pa = a.Pixel(x, y);
            const float* pb = b.Pixel(x, y);
            const bool ca = pa[3] > 0.0f, cb = pb[3] > 0.0f;
            Colour colour{0.2f, 0.2f, 0.2f};
            if (ca != cb) {
                colour = {1.0f, 0.0f, 1.0f};
            } else if (ca) {
                int worst = 0;
                for (int c = 0; c < 4; ++c) worst = std::max(worst, LsbDelta(pa[c], pb[c]));
                colour = ramp(worst);
            }
            float* o = out.Pixel(x, y);
            o[0] = colour.r, o[1] = colour.g, o[2] = colour.b, o[3] = 1.0f;
        }
    });
    return out;
}

}  // namespace softcam
