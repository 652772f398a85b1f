// Comparing two images: coverage, |Δ| histograms in LSB of 8 bits, PSNR, worst pixel
// (RASTER_RULES R26, DECISIONS D13). `softcam compare` (viewer/cmd_compare.cpp) prints this.
//
// What is compared. CompareImages compares the values it is given, channel by channel; the
// caller chooses the value domain:
//  - Display images (8- or 16-bit integer files such as PNG) are compared on their *encoded*
//    values in [0, 1], the values the file stores divided by 255 (or 65535), straight alpha, as
//    stored. `softcam compare` reads integer files that way through OpenImageIO (no colour
//    conversion, no alpha association), so "1 LSB" is exactly one code value of an 8-bit file.
//    A linear image can be brought into that domain with EncodeSrgbForCompare.
//  - Scene-referred images (EXR, HDR) are compared on their linear premultiplied values, as
//    softcam::ReadImage returns them; D13's PSNR is defined on those at exposure 0, clamped.
//
// Definitions (a pixel is *covered* when its alpha is > 0):
//  - Coverage: coverageMismatchCount counts pixels covered in exactly one of A and B (R26
//    demands exact equality); alphaMismatchCount counts pixels whose alpha values differ at all.
//  - |Δ| in LSB of 8 bits: round(|clamp01(a) - clamp01(b)| * 255) for each channel of each pixel
//    covered in both, 0..255 (NaN counts as 0 everywhere). Histograms are full 0..255
//    histograms; CoarseBuckets folds one into 0, 1, 2, 3, 4-7, 8-15, 16-31, 32+.
//  - Colour statistics (R, G, B of pixels covered in both):
//      * colorLsbHistogram counts channel values (3 per pixel); pixelMaxLsbHistogram counts
//        pixels by their largest channel |Δ| (for R26's "≤ 1 LSB on ≥ 99.5% of pixels");
//      * mse = mean of (clamp01(a) - clamp01(b))^2 over those channel values, and
//        psnrDb = 10 * log10(1 / mse): peak 1. When mse == 0 (identical, or nothing covered in
//        both) psnrDb is +infinity; `softcam compare` prints "inf" and writes JSON null;
//      * maxAbsDelta, meanAbsDelta and worst use the values *unclamped*, so HDR differences
//        above 1 are still visible there; for display images the two agree.
//  - Alpha statistics: channel 3 of pixels covered in both (alphaLsbHistogram), and over every
//    pixel maxAlphaDelta with its location.
//  - Ties for the worst value go to the first in scan order (y, then x, then channel).
//
// Deterministic: rows are processed in fixed blocks and merged in order, so every number is the
// same whatever the thread count.
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <limits>
#include <string>
#include <vector>

#include "core/image.h"

namespace softcam {

/// Number of |Δ| levels in LSB of 8 bits: 0 .. 255.
inline constexpr int kLsbLevels = 256;
/// A full |Δ| histogram: entry k counts values whose |Δ| rounds to k LSB.
using LsbHistogram = std::array<uint64_t, kLsbLevels>;

/// Number of coarse buckets and their labels: "0", "1", "2", "3", "4-7", "8-15", "16-31", "32+".
inline constexpr int kCoarseBuckets = 8;
extern const std::array<const char*, kCoarseBuckets> kCoarseBucketLabels;
/// Folds a full histogram into the coarse buckets above.
std::array<uint64_t, kCoarseBuckets> CoarseBuckets(const LsbHistogram& histogram);
/// The largest k with histogram[k] > 0, or -1 for an empty histogram.
int MaxLsb(const LsbHistogram& histogram);

/// One channel value of one pixel and its value in A and B.
struct ValueLocation {
    int x = -1;        ///< -1 when there is none (nothing compared)
    int y = -1;
    int channel = -1;  ///< 0 R, 1 G, 2 B, 3 A
    double a = 0.0;
    double b = 0.0;
    double absDelta = 0.0;
};

/// Statistics of one channel over the pixels covered in both images.
struct ChannelStats {
    LsbHistogram lsbHistogram{};
    double maxAbsDelta = 0.0;   ///< unclamped
    double meanAbsDelta = 0.0;  ///< unclamped, over the pixels covered in both (0 when none)
};

/// The result of CompareImages; see the header comment for the definitions.
struct ImageComparison {
    int width = 0;
    int height = 0;
    uint64_t pixelCount = 0;

    // Coverage.
    uint64_t coveredA = 0;
    uint64_t coveredB = 0;
    uint64_t coveredBoth = 0;
    uint64_t coverageMismatchCount = 0;  ///< covered in exactly one image
    uint64_t alphaMismatchCount = 0;     ///< alpha values differ (any pixel)
    double maxAlphaDelta = 0.0;          ///< over every pixel
    ValueLocation worstAlpha;            ///< where maxAlphaDelta is (x = -1 when it is 0)
    LsbHistogram alphaLsbHistogram{};    ///< alpha of pixels covered in both

    // Colour, over R, G, B of pixels covered in both.
    std::array<ChannelStats, 3> channels{};  ///< R, G, B
    LsbHistogram colorLsbHistogram{};        ///< all three channels together
    LsbHistogram pixelMaxLsbHistogram{};     ///< per pixel, its largest channel |Δ|
    double maxAbsDelta = 0.0;                ///< unclamped
    double meanAbsDelta = 0.0;               ///< unclamped
    ValueLocation worst;                     ///< where maxAbsDelta is (x = -1 when it is 0)
    double mse = 0.0;                        ///< on values clamped to [0, 1]
    double psnrDb = std::numeric_limits<double>::infinity();  ///< +inf when mse == 0

    /// True when no colour or alpha value differs at all (coverage equal, every |Δ| == 0).
    bool Identical() const;
};

/// Compares two images of the same size. Thread-safe; runs in parallel (oneTBB) with a
/// deterministic result. Throws softcam::Error (a data error: exit code 1 in the CLI) when the
/// sizes differ, naming both.
ImageComparison CompareImages(const ImageRGBA& a, const ImageRGBA& b);

/// Brings a linear, premultiplied image into the encoded domain of display images: colour is
/// un-premultiplied (0 where alpha is 0), clamped to [0, 1] and sRGB-encoded with
/// color::SrgbEncode; alpha is clamped to [0, 1] and kept straight. Not quantised.
ImageRGBA EncodeSrgbForCompare(const ImageRGBA& linearPremultiplied);

/// Tolerance rules: whether B is A within a stated error (`softcam compare --tolerance`,
/// `softcam validate`). Every rule first demands exact coverage (no pixel covered in only one),
/// then looks at R, G, B of the pixels covered in both, counted over channels:
///  - kR26 (RASTER_RULES R26): |Δ| in LSB of 8 bits (as above) <= mostLsb on at least `fraction`
///    of the channels, and <= allLsb on every one;
///  - kExact: every value equal (alpha too): ImageComparison::Identical;
///  - kRelative, for float images: e = |a - b| / max(|a|, |b|, relativeFloor) (unclamped values;
///    relativeFloor keeps values near 0 absolute) <= maxRelative on at least `fraction` of the
///    channels and <= maxRelativeAll on every one. A NaN or Inf on either side fails the channel.
/// A caller may excuse a channel beyond the every-channel bound with its own, finer check
/// (`softcam validate`'s interval check); excused channels are counted.
enum class ToleranceRule { kR26, kExact, kRelative };
struct Tolerance {
    ToleranceRule rule = ToleranceRule::kR26;
    double fraction = 0.995;
    int mostLsb = 1, allLsb = 3;
    double maxRelative = 1.0 / 32, maxRelativeAll = 1.0 / 8, relativeFloor = 1.0 / 1024;
};
/// "r26", "exact", "relative" (UsageError otherwise) and back.
ToleranceRule ParseToleranceRule(const std::string& name);
const char* ToleranceRuleName(ToleranceRule rule);

/// Relative-error buckets of kRelative: e == 0, <= 2^-12, 2^-10, 2^-8, 2^-6, 2^-4, 2^-2, > 2^-2.
inline constexpr int kRelativeBuckets = 8;
extern const std::array<const char*, kRelativeBuckets> kRelativeBucketLabels;

struct ToleranceVerdict {
    bool pass = true;
    std::vector<std::string> broken;  ///< one sentence per broken clause, with its numbers
    uint64_t channels = 0;            ///< R, G, B values compared (3 per pixel covered in both)
    uint64_t withinMost = 0;          ///< within mostLsb / maxRelative
    uint64_t beyondAll = 0;           ///< beyond allLsb / maxRelativeAll, not excused
    uint64_t excused = 0;             ///< beyond it, but excused by the caller's check
    double worstRelative = 0.0;       ///< kRelative: the largest e
    ValueLocation firstBeyond;        ///< the first channel (scan order) beyond the every-channel bound, unexcused
    std::array<uint64_t, kRelativeBuckets> relativeHistogram{};  ///< kRelative
};
/// Accepts (x, y, channel) beyond the every-channel bound when it returns true.
using ChannelExcuse = std::function<bool(int x, int y, int channel)>;
/// Applies `tolerance` to A and B, whose comparison is `comparison` (CompareImages(a, b)).
ToleranceVerdict CheckTolerance(const ImageRGBA& a, const ImageRGBA& b, const ImageComparison& comparison,
                                const Tolerance& tolerance, const ChannelExcuse& excuse = {});

/// A heat map of B against A for `--diff`: per pixel its largest channel |Δ| in LSB of 8 bits
/// (values clamped to [0, 1]): 0 black, 1 blue, 2-3 green, 4-7 yellow, 8-31 orange, 32+ red;
/// covered in only one image magenta; covered in neither dark grey. Straight sRGB code values / 255
/// with alpha 1, ready for an 8-bit PNG.
ImageRGBA DifferenceHeatMap(const ImageRGBA& a, const ImageRGBA& b);

/// Name of a channel index for reports: "R", "G", "B", "A".
const char* ChannelName(int channel);

}  // namespace softcam
