// Log2-luminance histograms in integers (ALGORITHMS §4.1, DECISIONS D14, RASTER_RULES R18).
//
// 1024 bins of 1/16 stop over [-32, +32) EV. The bin of a value is found from its float bits,
// without libm: the exponent gives the stop, and 15 precomputed mantissa thresholds (the float
// mantissas of 2^(k/16), rounded up) give the sixteenth. Weights are 16-bit fixed point and
// counts are uint64 sums, so histograms built in any number of pieces, in any order, merge to the
// same bits: the statistics are identical for every thread count, tile size and SIMD target.
#pragma once

#include <array>
#include <bit>
#include <cstdint>
#include <optional>

namespace softcam::tonemap {

inline constexpr int kHistogramBins = 1024;
inline constexpr int kBinsPerStop = 16;
inline constexpr int kHistogramMinStop = -32;  ///< bin 0 starts at 2^-32
/// One sample at full weight: weights are 16-bit fixed point, 1.0 = 65535.
inline constexpr uint32_t kWeightOne = 65535;

/// The 15 mantissa thresholds (23-bit fields): ceil((2^(k/16) - 1) * 2^23) for k = 1..15, the
/// mantissa field of the smallest float at or above 2^(k/16) (computed with 50-digit decimal
/// arithmetic; a test checks them against dmath::Exp2). A mantissa at or above
/// kMantissaThreshold[k - 1] is in sixteenth k or higher of its stop.
inline constexpr std::array<uint32_t, 15> kMantissaThreshold = {
    0x05aac4, 0x0b95c2, 0x11c3d4, 0x1837f1, 0x1ef533, 0x25fed7, 0x2d583f, 0x3504f4,
    0x3d08a4, 0x45672b, 0x4e248d, 0x5744fd, 0x60ccdf, 0x6ac0c7, 0x75257e,
};

namespace detail {
// The thresholds are at least 0.044 apart in the mantissa, so each 1/64 of it (the mantissa's top
// six bits) holds at most one: the sixteenth is the count of thresholds below that 1/64, plus one
// comparison with the threshold inside it, if any.
struct SixteenthTable {
    std::array<uint8_t, 64> below{};
    std::array<uint32_t, 64> inside{};
};
constexpr SixteenthTable MakeSixteenthTable() {
    SixteenthTable table;
    for (uint32_t top = 0; top < 64; ++top) {
        const uint32_t lo = top << 17, hi = (top + 1) << 17;
        uint8_t count = 0;
        uint32_t within = ~0u;  // no threshold inside: the comparison never succeeds
        for (uint32_t t : kMantissaThreshold) {
            if (t <= lo) ++count;
            else if (t < hi) within = t;
        }
        table.below[top] = count;
        table.inside[top] = within;
    }
    return table;
}
inline constexpr SixteenthTable kSixteenths = MakeSixteenthTable();
/// Float bits at or below this are underflow: +0, 2^-32 and everything smaller, and (as signed
/// integers) every negative value, -0 and negative NaNs.
inline constexpr int32_t kUnderflowBits = int32_t(uint32_t(127 + kHistogramMinStop) << 23);
/// +Inf; float bits above it (as signed integers) are positive NaNs: underflow too.
inline constexpr int32_t kInfinityBits = 0x7f800000;
}  // namespace detail

/// The bin of a luminance value: -1 for the underflow counter (y <= 2^-32, zero, negative, NaN),
/// otherwise 0..1023; values at or above 2^32 (and +Inf) land in the last bin. Bin b holds
/// 2^(-32 + b/16) <= y < 2^(-32 + (b+1)/16), each edge rounded up to a float. Inline: it runs
/// once per sample.
inline int HistogramBin(float y) {
    const int32_t bits = std::bit_cast<int32_t>(y);
    if (bits <= detail::kUnderflowBits || bits > detail::kInfinityBits) return -1;
    const int exponent = bits >> 23;  // 95..255
    if (exponent >= 127 + kHistogramMinStop + kHistogramBins / kBinsPerStop) return kHistogramBins - 1;
    const uint32_t mantissa = uint32_t(bits) & 0x7fffffu;
    const uint32_t top = mantissa >> 17;
    const int sixteenth = detail::kSixteenths.below[top] + (mantissa >= detail::kSixteenths.inside[top] ? 1 : 0);
    return (exponent - 127 - kHistogramMinStop) * kBinsPerStop + sixteenth;
}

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
