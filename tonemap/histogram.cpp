#include "tonemap/histogram.h"

namespace softcam::tonemap {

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
