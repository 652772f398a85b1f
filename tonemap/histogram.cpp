#include "tonemap/histogram.h"

#include <bit>

namespace softcam::tonemap {

// ceil((2^(k/16) - 1) * 2^23) for k = 1..15: the mantissa field of the smallest float at or above
// 2^(k/16) (computed with 50-digit decimal arithmetic; tests/tonemap/histogram_test.cpp checks them
// against dmath::Exp2).
const std::array<uint32_t, 15> kMantissaThreshold = {
    0x05aac4, 0x0b95c2, 0x11c3d4, 0x1837f1, 0x1ef533, 0x25fed7, 0x2d583f, 0x3504f4,
    0x3d08a4, 0x45672b, 0x4e248d, 0x5744fd, 0x60ccdf, 0x6ac0c7, 0x75257e,
};

namespace {

// The thresholds are at least 0.044 apart in the mantissa, so each 1/64 of it (the mantissa's top
// six bits) holds at most one: the sixteenth is the count of thresholds below that 1/64, plus one
// comparison with the threshold inside it, if any.
struct SixteenthTable {
    std::array<uint8_t, 64> below{};
    std::array<uint32_t, 64> inside{};
    SixteenthTable() {
        for (uint32_t top = 0; top < 64; ++top) {
            const uint32_t lo = top << 17, hi = (top + 1) << 17;
            uint8_t count = 0;
            uint32_t within = ~0u;  // no threshold inside: the comparison never succeeds
            for (uint32_t t : kMantissaThreshold) {
                if (t <= lo) ++count;
                else if (t < hi) within = t;
            }
            below[top] = count;
            inside[top] = within;
        }
    }
};
const SixteenthTable kSixteenths;

}  // namespace

int HistogramBin(float y) {
    const uint32_t bits = std::bit_cast<uint32_t>(y);
    if (bits == 0 || (bits >> 31) != 0) return -1;  // +0, negatives, -0 and negative NaNs
    const int exponent = int(bits >> 23);
    const uint32_t mantissa = bits & 0x7fffffu;
    if (exponent == 255) return mantissa != 0 ? -1 : kHistogramBins - 1;  // NaN; +Inf in the last bin
    const int stop = exponent - 127;
    if (stop < kHistogramMinStop || (stop == kHistogramMinStop && mantissa == 0)) return -1;  // <= 2^-32
    if (stop >= kHistogramMinStop + kHistogramBins / kBinsPerStop) return kHistogramBins - 1;
    const uint32_t top = mantissa >> 17;
    const int sixteenth = kSixteenths.below[top] + (mantissa >= kSixteenths.inside[top] ? 1 : 0);
    return (stop - kHistogramMinStop) * kBinsPerStop + sixteenth;
}

void LogHistogram::Merge(const LogHistogram& other) {
    for (int b = 0; b < kHistogramBins; ++b) counts[size_t(b)] += other.counts[size_t(b)];
    underflow += other.underflow;
}

uint64_t LogHistogram::Total() const {
    uint64_t total = 0;
    for (uint64_t c : counts) total += c;
    return total;
}

std::optional<double> PercentileLog2(const LogHistogram& histogram, double p) {
    const uint64_t total = histogram.Total();
    if (total == 0) return std::nullopt;
    const double target = p * double(total);
    uint64_t before = 0;
    int last = 0;
    for (int b = 0; b < kHistogramBins; ++b) {
        const uint64_t count = histogram.counts[size_t(b)];
        if (count == 0) continue;
        last = b;
        if (double(before + count) >= target) {
            double fraction = (target - double(before)) / double(count);
            if (fraction < 0) fraction = 0;
            return BinLowerLog2(b) + fraction / kBinsPerStop;
        }
        before += count;
    }
    // p >= 1 with rounding: the top of the last occupied bin.
    return BinLowerLog2(last + 1);
}

}  // namespace softcam::tonemap
