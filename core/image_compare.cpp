#include "core/image_compare.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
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

}  // namespace softcam
