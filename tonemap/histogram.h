// Log2-luminance histograms in integers (ALGORITHMS §4.1, DECISIONS D14, RASTER_RULES R18).
//
// 1024 bins of 1/16 stop over [-32, +32) EV. The bin of a value is found from its float bits,
// without libm: the exponent gives the stop, and 15 precomputed mantissa thresholds (the float
// mantissas of 2^(k/16), rounded up) give the sixteenth. Weights are 16-bit fixed point and
// counts are uint64 sums, so histograms built in any number of pieces, in any order, merge to the
// same bits: the statistics are identical for every thread count, tile size and SIMD target.
#pragma once

#include <array>
#include <cstdint>
#include <optional>

namespace softcam::tonemap {

inline constexpr int kHistogramBins = 1024;
inline constexpr int kBinsPerStop = 16;
inline constexpr int kHistogramMinStop = -32;  ///< bin 0 starts at 2^-32
/// One sample at full weight: weights are 16-bit fixed point, 1.0 = 65535.
inline constexpr uint32_t kWeightOne = 65535;

/// The bin of a luminance value: -1 for the underflow counter (y <= 2^-32, zero, negative, NaN),
/// otherwise 0..1023; values at or above 2^32 (and +Inf) land in the last bin. Bin b holds
/// 2^(-32 + b/16) <= y < 2^(-32 + (b+1)/16), each edge rounded up to a float.
int HistogramBin(float y);

/// The 15 mantissa thresholds (23-bit fields): a mantissa at or above kMantissaThreshold[k - 1]
/// is in sixteenth k or higher of its stop. Exposed for tests.
extern const std::array<uint32_t, 15> kMantissaThreshold;

/// log2 of bin b's lower edge, -32 + b/16 (exact in double), and of its centre.
constexpr double BinLowerLog2(int b) { return kHistogramMinStop + b / double(kBinsPerStop); }
constexpr double BinCentreLog2(int b) { return BinLowerLog2(b) + 0.5 / kBinsPerStop; }

struct LogHistogram {
    std::array<uint64_t, kHistogramBins> counts{};
    /// Weight of the samples at or below 2^-32 (zeros, negatives): reported, never in a percentile.
    uint64_t underflow = 0;

    void Add(float y, uint32_t weight) {
        const int b = HistogramBin(y);
        if (b < 0) underflow += weight;
        else counts[static_cast<size_t>(b)] += weight;
    }
    void Merge(const LogHistogram& other);
    /// The sum of the bins (the underflow counter excluded).
    uint64_t Total() const;
    bool Empty() const { return Total() == 0; }
    bool operator==(const LogHistogram&) const = default;
};

/// The percentile p (0..1) of a histogram, as log2 of the value: the bin where the cumulative
/// weight first reaches p * total, interpolated linearly in log2 inside it (ALGORITHMS §4.1).
/// Computed in double with + - * / only (R19), in bin order. nullopt for an empty histogram.
std::optional<double> PercentileLog2(const LogHistogram& histogram, double p);

}  // namespace softcam::tonemap
