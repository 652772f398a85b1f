// Per-frame exposure statistics (ALGORITHMS §4.1–§4.6, DECISIONS D7, D14; RASTER_RULES R18, R19).
//
// Three histograms meter the light of a frame, as HD View's camera does:
//  - the view's: the rendered scene-referred frame, centre-weighted by cos⁴;
//  - the context's: input texels 3 pyramid levels coarser, over 9x9 the view's extent, which gives
//    range_min and range_max (P2, P98): where the view sits in the light of its surroundings;
//  - the gradients': non-zero |dY| of neighbouring input texels at the view's level, whose P5 is
//    G_min, the floor of the dark-end weight.
// Histograms are integers (histogram.h), filled in parallel and merged by addition; everything
// after that (AnalyseHistograms) runs once per frame, single-threaded, in double, in bin order.
// So the statistics are the same bits for any thread count, tile size and SIMD target.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <vector>

#include "core/color.h"
#include "core/image.h"
#include "core/input_mapping.h"
#include "core/level_texels.h"
#include "core/view.h"
#include "tonemap/histogram.h"

namespace softcam::tonemap {

/// Luminance weights for the scene's texels (ALGORITHMS §1, D14): the Y row of the working space
/// composed with the input -> working matrix, as float. Y = w[0]*R + w[1]*G + w[2]*B, multiplied
/// then added left to right, everywhere in softcam.
using LumaWeights = std::array<float, 3>;

/// The weights for texels stored in `input` primaries with softcam's working space, linear
/// ProPhoto (ALGORITHMS §7.2): Y_ProPhoto . M(input -> ProPhoto), Bradford-adapted.
LumaWeights WorkingSpaceLuma(const color::Chromaticities& input);

inline float Luminance(const LumaWeights& w, float r, float g, float b) {
    const float wr = w[0] * r, wg = w[1] * g, wb = w[2] * b;
    return (wr + wg) + wb;
}

/// A rectangle of one pyramid level's texels: columns [x0, x1), rows [y0, y1), visited every
/// `stride` texels. With wrap, columns may leave [0, width) and are taken modulo the width.
struct TexelRegion {
    int level = 0;
    int64_t x0 = 0, x1 = 0;
    int y0 = 0, y1 = 0;
    int stride = 1;
    bool wrap = false;
    bool Empty() const { return x1 <= x0 || y1 <= y0; }
};

/// Where a frame's statistics read input texels.
struct StatisticsPlan {
    bool visible = false;   ///< some of the input is in view
    double lod = 0;         ///< log2 of level-0 texels per pixel at the view centre
    int viewLevel = 0;      ///< the nearest level to that LOD
    int contextLevel = 0;   ///< viewLevel + 3, clamped to the coarsest level
    TexelRegion context;    ///< 9x9 the view's extent (ALGORITHMS §4.2), at contextLevel
    TexelRegion gradient;   ///< the view's extent, at viewLevel (ALGORITHMS §4.4)
};

struct StatisticsOptions {
    /// The view histogram reads every stride-th pixel in x and in y (ALGORITHMS §4.3: "every 2nd–4th
    /// pixel is fine").
    int viewStride = 2;
    /// At most this many texels each for the context and the gradients: the stride of a region
    /// grows until it fits, so a huge extent (a whole sphere at a shallow pyramid) costs no more.
    int64_t maxTexelSamples = int64_t(1) << 18;
};

/// Finds the view's extent in input texels (the bounding box of a grid of screen rays, unwrapped
/// around the view centre for 360-degree inputs) and the two regions. `levels` supplies the level
/// sizes only.
StatisticsPlan PlanStatistics(const InputMapping& mapping, const View& view, const LevelTexels& levels,
                              const StatisticsOptions& options = {});

struct FrameHistograms {
    LogHistogram view;       ///< the frame, weighted by cos⁴ and coverage (alpha), 16-bit fixed point
    LogHistogram viewPlain;  ///< the frame, weighted by coverage only: the range when the context is empty
    LogHistogram context;    ///< unweighted input texels of plan.context (alpha-0 texels left out, D7)
    LogHistogram gradient;   ///< non-zero |dY| between horizontal and vertical texel neighbours
    StatisticsPlan plan;
};

/// Fills the view histograms from a rendered scene-referred frame (premultiplied; alpha-0 pixels,
/// background, are left out, D7; luminance of the straight colour, max(Y, 0) as ALGORITHMS §4.1).
void CollectViewHistograms(const ImageRGBA& frame, const LumaWeights& luma, const StatisticsOptions& options,
                           FrameHistograms* out);
/// CollectViewHistograms split into rectangles of the frame, so that a renderer can count each
/// tile while its pixels are still in the cache (raster::RasterRenderOptions::tileDone) instead
/// of reading the frame back from memory afterwards (docs/exposure.md). Rectangles that cover the
/// frame once, added from any threads in any order, give exactly CollectViewHistograms'
/// histograms: every sample is counted by the same code, and the counts are integers, summed.
/// CollectViewHistograms is itself this over bands of rows.
class ViewHistogramCollector {
public:
    ViewHistogramCollector(int width, int height, const LumaWeights& luma, const StatisticsOptions& options = {});
    ~ViewHistogramCollector();
    ViewHistogramCollector(const ViewHistogramCollector&) = delete;
    ViewHistogramCollector& operator=(const ViewHistogramCollector&) = delete;
    /// Counts the samples of `frame` (width x height; another size is a logic_error) in [x0, x1)
    /// x [y0, y1). Thread-safe: Adds may run concurrently.
    void Add(const ImageRGBA& frame, int x0, int y0, int x1, int y1);
    /// Whether as many samples were counted as the frame has: every one once, for rectangles
    /// that do not overlap (a renderer's tiles; a frame's tiles reported twice give too many).
    /// Call Complete and AddTo only once every Add has returned.
    bool Complete() const;
    /// Adds the counts to out's view histograms (view, viewPlain).
    void AddTo(FrameHistograms* out) const;

private:
    struct State;
    std::unique_ptr<State> state_;
};
/// Fills the context and gradient histograms from input texels. Reads only through `texels`, so a
/// TileRecorder pass finds the tiles they need (complete mode; it only records, leaving `out`'s
/// histograms untouched) and a TileSetTexels reads what is resident (progressive mode, coarser
/// ancestors standing in for missing tiles).
void CollectTexelHistograms(const LevelTexels& texels, const StatisticsPlan& plan, const LumaWeights& luma,
                            FrameHistograms* out);

/// One mode of the smoothed histogram (ALGORITHMS §4.6): the segment between two consecutive
/// boundaries (minima or the ends of the support) holding at least 1% of the mass.
struct HistogramMode {
    int lowBin = 0, highBin = 0;  ///< boundary bins: the mode spans [lowBin, highBin)
    double lowLog2 = 0, highLog2 = 0;  ///< the boundaries' bin centres, log2 luminance
    double mass = 0;              ///< fraction of the total
};

/// What AnalyseHistograms derives; the inputs of the tone modes and of the HUD.
struct ExposureStatistics {
    /// No weighted view samples: the frame keeps the previous exposure (ALGORITHMS §4.1).
    bool empty = true;
    bool contextFromView = false;  ///< the context was empty; the range is the view's P2/P98
    double rangeMin = 0, rangeMax = 0;  ///< linear luminance, P2 and P98
    bool darkWeighting = false;  ///< false when no non-zero gradient exists (w_dark = 1)
    double gMin = 0;             ///< P5 of the non-zero gradients, floored at 2^-32
    double median = 0;           ///< P50 of the dark-weighted view histogram
    uint64_t underflow = 0;      ///< view weight at or below 2^-32
    /// H_w: the view histogram after the dark-end weight (ALGORITHMS §4.4), and its Gaussian
    /// smoothing (sigma = 4 bins, 1/4 stop) normalised to sum 1.
    std::array<uint64_t, kHistogramBins> weighted{};
    std::vector<double> smoothed;
    std::vector<HistogramMode> modes;  ///< in increasing luminance
};

/// Percentiles, G_min, the dark-end weight, the median, the smoothing and the modes.
ExposureStatistics AnalyseHistograms(const FrameHistograms& histograms);

/// The dark-end weight w_dark(l) = 1 - exp(-((l / G_min) / 20)^2) (ALGORITHMS §4.4), in double.
double DarkWeight(double luminance, double gMin);

}  // namespace softcam::tonemap
