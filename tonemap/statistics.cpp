#include "tonemap/statistics.h"

#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cstddef>
#include <cmath>
#include <cstring>
#include <stdexcept>
#include <utility>

#include "core/fp_env.h"
#include "core/math.h"
#include "tonemap/histogram_kernel.h"

namespace softcam::tonemap {

namespace {

/// Coverage (alpha) as a 16-bit fixed-point weight.
uint32_t CoverageWeight(float alpha) {
    if (!(alpha > 0)) return 0;
    if (alpha >= 1) return kWeightOne;
    return uint32_t(alpha * float(kWeightOne) + 0.5f);
}

/// A histogram while it is filled: slot 0 is the underflow counter, slot b + 1 bin b, so that a
/// sample is one add at HistogramBin + 1 without a branch.
struct Accumulator {
    std::array<uint64_t, kHistogramBins + 1> slots{};
    void AddTo(LogHistogram* h) const {
        h->underflow += slots[0];
        for (int b = 0; b < kHistogramBins; ++b) h->counts[size_t(b)] += slots[size_t(b) + 1];
    }
};

/// A thread's buffers for one row of samples.
struct RowScratch {
    std::vector<float> rgba[3];
    std::vector<float> luminance[3];
    std::vector<int32_t> bins[2];
    void Reserve(size_t n) {
        for (auto& v : rgba) v.resize(4 * n);
        for (auto& v : luminance) v.resize(n);
        for (auto& v : bins) v.resize(n);
    }
};

/// The texels of one row of a level at a fixed list of columns (-1: none, read as transparent
/// black). Reads a MipChainTexels' level directly (a pointer into it when the columns are one
/// contiguous run), anything else through LevelTexels::Texel, so a TileRecorder sees every texel.
class RowReader {
public:
    RowReader(const LevelTexels& texels, int level, std::vector<int> columns)
        : texels_(texels), level_(level), columns_(std::move(columns)) {
        if (const auto* chain = dynamic_cast<const MipChainTexels*>(&texels)) direct_ = &chain->Chain().Level(level);
        tiles_ = dynamic_cast<const TileSetTexels*>(&texels);
        recorder_ = dynamic_cast<const TileRecorder*>(&texels);
        contiguous_ = !columns_.empty() && columns_[0] >= 0;
        for (size_t i = 1; contiguous_ && i < columns_.size(); ++i) contiguous_ = columns_[i] == columns_[0] + int(i);
        if (tiles_ || recorder_) {
            // Runs of samples in one tile column: a row reads (or records) each tile once.
            const TileAxes axes(tiles_ ? tiles_->Info() : recorder_->Info());
            for (size_t i = 0; i < columns_.size(); ++i) {
                if (columns_[i] < 0) continue;
                const int tx = axes.TileX(columns_[i]);
                if (runs_.empty() || runs_.back().tileX != tx || runs_.back().end != i) runs_.push_back({i, i, tx, true});
                Run& run = runs_.back();
                run.contiguous = run.contiguous && columns_[i] - columns_[run.begin] == int(i - run.begin);
                run.end = i + 1;
            }
        }
    }
    size_t Size() const { return columns_.size(); }
    /// Row y's texels as float RGBA, in `buffer` (4 Size() floats) or in the level itself; null
    /// for a TileRecorder, which only records the tiles.
    const float* Read(int y, float* buffer) const {
        const size_t n = columns_.size();
        if (direct_) {
            const float* row = direct_->Row(y);
            if (contiguous_) return row + 4 * size_t(columns_[0]);
            for (size_t i = 0; i < n; ++i) {
                const int x = columns_[i];
                if (x >= 0) std::memcpy(buffer + 4 * i, row + 4 * size_t(x), 4 * sizeof(float));
                else std::memset(buffer + 4 * i, 0, 4 * sizeof(float));
            }
            return buffer;
        }
        if (recorder_) {
            // A recording pass: which tiles the row reads, one record per run. Nothing is read
            // (CollectTexelHistograms stops there): null.
            for (const Run& run : runs_) recorder_->RecordTexel(level_, columns_[run.begin], y);
            return nullptr;
        }
        std::memset(buffer, 0, 4 * sizeof(float) * n);  // columns < 0 read as zeros
        if (tiles_) {
            for (const Run& run : runs_) {
                // The run's first texel tells whether its tile is resident; then its row in the
                // tile holds them all.
                const float* first = tiles_->ResidentTexel(level_, columns_[run.begin], y);
                if (first && run.contiguous) {
                    std::memcpy(buffer + 4 * run.begin, first, 4 * sizeof(float) * (run.end - run.begin));
                    continue;
                }
                // An absent tile read from one resident ancestor (the same texels Texel finds and
                // counts, without walking the coarser levels per texel: 2% of a streaming
                // session's time was that walk).
                TileSetTexels::FallbackWindow fallback;
                if (!first && tiles_->AbsentTileFallback(level_, columns_[run.begin], y, &fallback)) {
                    for (size_t i = run.begin; i < run.end; ++i) {
                        std::memcpy(buffer + 4 * i, fallback.Texel(columns_[i], y), 4 * sizeof(float));
                    }
                    tiles_->AddFallbacks(run.end - run.begin);
                    continue;
                }
                for (size_t i = run.begin; i < run.end; ++i) {
                    const float* texel = first ? first + 4 * std::ptrdiff_t(columns_[i] - columns_[run.begin])
                                               : texels_.Texel(level_, columns_[i], y);  // its ancestor
                    std::memcpy(buffer + 4 * i, texel, 4 * sizeof(float));
                }
            }
            return buffer;
        }
        for (size_t i = 0; i < n; ++i) {
            if (columns_[i] >= 0) std::memcpy(buffer + 4 * i, texels_.Texel(level_, columns_[i], y), 4 * sizeof(float));
        }
        return buffer;
    }

private:
    struct Run {
        size_t begin = 0, end = 0;  ///< samples [begin, end), all in one tile column
        int tileX = 0;
        bool contiguous = true;  ///< consecutive columns: one copy from the tile's row
    };
    const LevelTexels& texels_;
    int level_;
    std::vector<int> columns_;
    std::vector<Run> runs_;
    const ImageRGBA* direct_ = nullptr;
    const TileSetTexels* tiles_ = nullptr;   // resident texels read a run at a time
    const TileRecorder* recorder_ = nullptr;  // recorded a run at a time
    bool contiguous_ = false;
};

/// Per-thread accumulators (kSlots histograms each) with their row buffers, merged by addition
/// (order-independent: integers).
template <size_t kSlots>
struct ThreadHistograms {
    struct Partial {
        RowScratch scratch;
        std::array<Accumulator, kSlots> accumulators;
        uint64_t samples = 0;  ///< what the filler counted, if it counts
    };
    tbb::enumerable_thread_specific<Partial> partials;

    /// This thread's, its buffers holding rows of at least rowSamples.
    Partial& Local(size_t rowSamples) {
        Partial& p = partials.local();
        if (p.scratch.luminance[0].size() < rowSamples) p.scratch.Reserve(rowSamples);
        return p;
    }
    std::array<LogHistogram, kSlots> Merged() const {
        std::array<LogHistogram, kSlots> merged;
        for (const Partial& p : partials)
            for (size_t k = 0; k < kSlots; ++k) p.accumulators[k].AddTo(&merged[k]);
        return merged;
    }
};

/// Rows [0, rows) filled in parallel into per-thread accumulators (`slots` of them each), merged
/// by addition. fill(row, scratch, accumulators).
template <size_t kSlots, typename Fill>
std::array<LogHistogram, kSlots> ParallelHistograms(int rows, size_t rowSamples, Fill fill) {
    ThreadHistograms<kSlots> threads;
    tbb::parallel_for(tbb::blocked_range<int>(0, rows, 8), [&](const tbb::blocked_range<int>& r) {
        ScopedFpEnvironment fp;
        auto& p = threads.Local(rowSamples);
        for (int row = r.begin(); row < r.end(); ++row) fill(row, p.scratch, p.accumulators);
    });
    return threads.Merged();
}

/// The smallest stride s with ceil(w/s) * ceil(h/s) <= budget.
int StrideFor(int64_t width, int64_t height, int64_t budget) {
    int s = 1;
    while (((width + s - 1) / s) * ((height + s - 1) / s) > budget) ++s;
    return s;
}

int64_t FloorToInt(double v) { return int64_t(std::floor(v)); }

}  // namespace

LumaWeights WorkingSpaceLuma(const color::Chromaticities& input) {
    const color::Vec3 y = color::LuminanceWeights(color::ProPhoto());
    const color::Mat3 m = color::ConversionMatrix(input, color::ProPhoto());
    LumaWeights w;
    for (int c = 0; c < 3; ++c) w[size_t(c)] = float(y[0] * m[0][size_t(c)] + y[1] * m[1][size_t(c)] + y[2] * m[2][size_t(c)]);
    return w;
}

StatisticsPlan PlanStatistics(const InputMapping& mapping, const View& view, const LevelTexels& levels,
                              const StatisticsOptions& options) {
    StatisticsPlan plan;
    const int levelCount = levels.LevelCount();
    if (levelCount <= 0 || view.width <= 0 || view.height <= 0) return plan;
    const double w0 = levels.Width(0), h0 = levels.Height(0);
    const bool wrap = mapping.WrapU();

    auto texelAt = [&](double x, double y, Vec2* uv) {
        Vec3 d;
        if (!view.PixelToDirection(x, y, &d)) return false;
        const TexelHit hit = mapping.DirectionToTexel(d);
        if (!hit.valid || !hit.inside) return false;
        *uv = Vec2(hit.u, hit.v);
        return true;
    };
    // Unwraps u around a reference, so that a view across the 360-degree seam is one interval.
    auto unwrap = [&](double u, double reference) {
        if (!wrap) return u;
        double du = u - reference;
        du -= w0 * std::floor(du / w0 + 0.5);
        return reference + du;
    };

    // A grid of rays, centre first: the LOD comes from the first point whose neighbours one pixel
    // right and down are visible too.
    constexpr int kGrid = 33;
    bool haveReference = false, haveLod = false;
    double reference = 0, uMin = 0, uMax = 0, vMin = 0, vMax = 0;
    auto consider = [&](double x, double y) {
        Vec2 uv;
        if (!texelAt(x, y, &uv)) return;
        if (!haveReference) {
            reference = uv.x;
            uMin = uMax = uv.x;
            vMin = vMax = uv.y;
            haveReference = true;
        }
        const double u = unwrap(uv.x, reference);
        uMin = std::min(uMin, u), uMax = std::max(uMax, u);
        vMin = std::min(vMin, uv.y), vMax = std::max(vMax, uv.y);
        if (!haveLod) {
            Vec2 right, down;
            if (texelAt(x + 1, y, &right) && texelAt(x, y + 1, &down)) {
                const double dux = unwrap(right.x, uv.x) - uv.x, dvx = right.y - uv.y;
                const double duy = unwrap(down.x, uv.x) - uv.x, dvy = down.y - uv.y;
                const double rho = std::max(std::sqrt(dux * dux + dvx * dvx), std::sqrt(duy * duy + dvy * dvy));
                plan.lod = rho > 0 ? dmath::Log2(rho) : 0;
                haveLod = true;
            }
        }
    };
    const double cx = 0.5 * view.width, cy = 0.5 * view.height;
    consider(cx, cy);
    for (int j = 0; j < kGrid; ++j) {
        for (int i = 0; i < kGrid; ++i) {
            const double x = std::clamp(view.width * (i / double(kGrid - 1)), 0.5, view.width - 0.5);
            const double y = std::clamp(view.height * (j / double(kGrid - 1)), 0.5, view.height - 0.5);
            consider(x, y);
        }
    }
    // The grid's bounding box misses what lies between its rays: an input seen from outside (a
    // planar image smaller than the view, which may fall between rays altogether) and a pole in
    // view. The corners of a bounded input and the poles of a full sphere that are on screen
    // belong to the extent too.
    bool wholeWidth = false;
    auto onScreen = [&](const Vec3& direction) {
        Vec2 pixel;
        Vec3 back;
        return view.DirectionToPixel(direction, &pixel) && pixel.x >= 0 && pixel.x <= view.width && pixel.y >= 0 &&
               pixel.y <= view.height && view.PixelToDirection(pixel.x, pixel.y, &back);
    };
    auto include = [&](double u, double v) {
        if (!haveReference) {
            reference = u;
            uMin = uMax = u;
            vMin = vMax = v;
            haveReference = true;
        }
        const double uu = unwrap(u, reference);
        uMin = std::min(uMin, uu), uMax = std::max(uMax, uu);
        vMin = std::min(vMin, v), vMax = std::max(vMax, v);
    };
    if (!wrap) {
        for (double v : {0.0, h0})
            for (double u : {0.0, w0})
                if (onScreen(mapping.TexelToDirection(u, v))) include(u, v);
    }
    if (mapping.projection == Projection::Spherical && wrap) {
        if (mapping.TopLatitude() >= dmath::kHalfPi - 1e-9 && onScreen(mapping.TexelToDirection(0.5 * w0, 0.0))) {
            include(haveReference ? reference : 0.5 * w0, 0.0);
            wholeWidth = true;
        }
        if (mapping.BottomLatitude() <= -dmath::kHalfPi + 1e-9 && onScreen(mapping.TexelToDirection(0.5 * w0, h0))) {
            include(haveReference ? reference : 0.5 * w0, h0);
            wholeWidth = true;
        }
    }
    if (!haveReference) return plan;
    if (wholeWidth) uMin = reference - 0.5 * w0, uMax = reference + 0.5 * w0;
    if (!haveLod) {
        // No ray with visible neighbours (a small image seen from outside): the LOD of the
        // mapping's continuation at the view centre.
        Vec3 d, dr, dd;
        if (view.PixelToDirection(cx, cy, &d) && view.PixelToDirection(cx + 1, cy, &dr) &&
            view.PixelToDirection(cx, cy + 1, &dd)) {
            const TexelHit a = mapping.DirectionToTexel(d), r = mapping.DirectionToTexel(dr), b = mapping.DirectionToTexel(dd);
            if (a.valid && r.valid && b.valid) {
                const double dux = unwrap(r.u, a.u) - a.u, dvx = r.v - a.v;
                const double duy = unwrap(b.u, a.u) - a.u, dvy = b.v - a.v;
                const double rho = std::max(std::sqrt(dux * dux + dvx * dvx), std::sqrt(duy * duy + dvy * dvy));
                plan.lod = rho > 0 ? dmath::Log2(rho) : 0;
            }
        }
    }
    plan.visible = true;
    plan.viewLevel = std::clamp(int(std::floor(plan.lod + 0.5)), 0, levelCount - 1);
    plan.contextLevel = std::min(plan.viewLevel + 3, levelCount - 1);

    // Level-0 extents -> a level's texels (level sizes are the source's, D5).
    auto region = [&](int level, double u0, double u1, double v0, double v1) {
        TexelRegion r;
        r.level = level;
        const int lw = levels.Width(level), lh = levels.Height(level);
        const double sx = lw / w0, sy = lh / h0;
        r.x0 = FloorToInt(u0 * sx);
        r.x1 = FloorToInt(u1 * sx) + 1;
        r.y0 = int(std::clamp<int64_t>(FloorToInt(v0 * sy), 0, lh));
        r.y1 = int(std::clamp<int64_t>(FloorToInt(v1 * sy) + 1, 0, lh));
        r.wrap = wrap;
        if (wrap && r.x1 - r.x0 >= lw) {
            r.x0 = 0, r.x1 = lw;  // the whole width
        } else if (!wrap) {
            r.x0 = std::clamp<int64_t>(r.x0, 0, lw);
            r.x1 = std::clamp<int64_t>(r.x1, 0, lw);
        }
        r.stride = r.Empty() ? 1 : StrideFor(r.x1 - r.x0, r.y1 - r.y0, options.maxTexelSamples);
        return r;
    };
    plan.gradient = region(plan.viewLevel, uMin, uMax, vMin, vMax);
    const double uc = 0.5 * (uMin + uMax), vc = 0.5 * (vMin + vMax);
    const double hu = 4.5 * (uMax - uMin), hv = 4.5 * (vMax - vMin);  // 9x the width and the height
    plan.context = region(plan.contextLevel, uc - hu, uc + hu, vc - hv, vc + hv);
    return plan;
}

namespace {

// The view histogram's falloff, cos⁴(pi/2 min(d, 1)) with d = max(|2x/W|, |2y/H|) (ALGORITHMS
// §4.3): cos⁴ falls with d, so the weight is the smaller of a column's and a row's, each a 16-bit
// fixed-point table entry.
uint32_t Falloff(double position, int size) {
    const double d = std::min(std::fabs(2.0 * (position + 0.5 - 0.5 * size) / size), 1.0);
    const double c = dmath::Cos(dmath::kHalfPi * d);
    const double c2 = c * c;
    return uint32_t(std::floor(c2 * c2 * kWeightOne + 0.5));
}

// `count` samples `stride` pixels apart from `line` (RGBA), with their columns' weights and the
// row's: into acc[0] (weighted by position and coverage) and acc[1] (by coverage).
void AccumulateViewSamples(const float* line, size_t count, int stride, const uint32_t* columnWeight, uint32_t wy,
                           const LumaWeights& luma, RowScratch& scratch, std::array<Accumulator, 2>& acc) {
    const float* samples = line;
    if (stride != 1) {
        float* const packed = scratch.rgba[0].data();
        const size_t step = 4 * size_t(stride);
        for (size_t i = 0; i < count; ++i) std::memcpy(packed + 4 * i, line + step * i, 4 * sizeof(float));
        samples = packed;
    }
    float* const luminance = scratch.luminance[0].data();
    int32_t* const bins = scratch.bins[0].data();
    LuminanceRow(luma, samples, count, luminance);
    BinRow(luminance, count, bins);
    uint64_t* const weighted = acc[0].slots.data();
    uint64_t* const plain = acc[1].slots.data();
    for (size_t i = 0; i < count; ++i) {
        const float alpha = samples[4 * i + 3];
        const size_t slot = size_t(bins[i] + 1);
        const uint32_t centre = std::min(columnWeight[i], wy);
        if (alpha == 1.0f) {  // opaque: coverage 65535, and round(centre 65535 / 65535) = centre
            plain[slot] += kWeightOne;
            weighted[slot] += centre;
            continue;
        }
        const uint32_t coverage = CoverageWeight(alpha);
        if (coverage == 0) continue;  // background (D7)
        plain[slot] += coverage;
        weighted[slot] += uint32_t((uint64_t(centre) * coverage + kWeightOne / 2) / kWeightOne);
    }
}

}  // namespace

struct ViewHistogramCollector::State {
    int width = 0, height = 0, stride = 1, first = 0, rows = 0, columns = 0;
    LumaWeights luma;
    // The weights of the sampled columns and rows only.
    std::vector<uint32_t> columnWeight, rowWeight;
    ThreadHistograms<2> threads;  // 0: weighted by position and coverage, 1: by coverage

    // The sampled rows (or columns) j with begin <= first + j * stride < end.
    std::pair<int, int> Samples(int begin, int end, int count) const {
        const auto from = [&](int p) { return p <= first ? 0 : std::min(count, (p - first + stride - 1) / stride); };
        return {from(begin), from(end)};
    }
};

ViewHistogramCollector::ViewHistogramCollector(int width, int height, const LumaWeights& luma,
                                               const StatisticsOptions& options)
    : state_(std::make_unique<State>()) {
    State& s = *state_;
    s.width = std::max(0, width);
    s.height = std::max(0, height);
    s.stride = std::max(1, options.viewStride);
    s.first = s.stride / 2;  // sample the middle of each stride x stride cell
    s.rows = s.height > s.first ? (s.height - s.first + s.stride - 1) / s.stride : 0;
    s.columns = s.width > s.first ? (s.width - s.first + s.stride - 1) / s.stride : 0;
    s.luma = luma;
    s.columnWeight.resize(size_t(s.columns));
    s.rowWeight.resize(size_t(s.rows));
    for (int i = 0; i < s.columns; ++i) s.columnWeight[size_t(i)] = Falloff(s.first + i * s.stride, s.width);
    for (int j = 0; j < s.rows; ++j) s.rowWeight[size_t(j)] = Falloff(s.first + j * s.stride, s.height);
}

ViewHistogramCollector::~ViewHistogramCollector() = default;

void ViewHistogramCollector::Add(const ImageRGBA& frame, int x0, int y0, int x1, int y1) {
    const State& s = *state_;
    if (frame.Width() != s.width || frame.Height() != s.height) {
        throw std::logic_error("ViewHistogramCollector: a frame of another size");
    }
    const auto [i0, i1] = s.Samples(std::max(x0, 0), std::min(x1, s.width), s.columns);
    const auto [j0, j1] = s.Samples(std::max(y0, 0), std::min(y1, s.height), s.rows);
    if (i0 >= i1 || j0 >= j1) return;
    ScopedFpEnvironment fp;
    auto& p = state_->threads.Local(size_t(s.columns));
    const size_t count = size_t(i1 - i0);
    for (int j = j0; j < j1; ++j) {
        const float* line = frame.Pixel(s.first + i0 * s.stride, s.first + j * s.stride);
        AccumulateViewSamples(line, count, s.stride, s.columnWeight.data() + i0, s.rowWeight[size_t(j)], s.luma,
                              p.scratch, p.accumulators);
    }
    p.samples += uint64_t(count) * uint64_t(j1 - j0);
}

bool ViewHistogramCollector::Complete() const {
    uint64_t samples = 0;
    for (const auto& p : state_->threads.partials) samples += p.samples;
    return samples == uint64_t(state_->rows) * uint64_t(state_->columns);
}

void ViewHistogramCollector::AddTo(FrameHistograms* out) const {
    const std::array<LogHistogram, 2> merged = state_->threads.Merged();
    out->view.Merge(merged[0]);
    out->viewPlain.Merge(merged[1]);
}

void CollectViewHistograms(const ImageRGBA& frame, const LumaWeights& luma, const StatisticsOptions& options,
                           FrameHistograms* out) {
    ViewHistogramCollector collector(frame.Width(), frame.Height(), luma, options);
    // Bands of 8 sampled rows in parallel (in int64: any stride).
    const int64_t height = frame.Height(), band = 8 * int64_t(std::max(1, options.viewStride));
    tbb::parallel_for(int64_t{0}, (height + band - 1) / band, [&](int64_t b) {
        collector.Add(frame, 0, int(std::min(b * band, height)), frame.Width(), int(std::min((b + 1) * band, height)));
    });
    collector.AddTo(out);
}

void CollectTexelHistograms(const LevelTexels& texels, const StatisticsPlan& plan, const LumaWeights& luma,
                            FrameHistograms* out) {
    out->plan = plan;
    if (!plan.visible) return;
    // A recording pass only learns which tiles the reads touch: no luminance, no bins.
    const bool recording = dynamic_cast<const TileRecorder*>(&texels) != nullptr;
    auto column = [](const TexelRegion& r, int64_t x, int width) {
        return int(r.wrap ? ((x % width) + width) % width : x);
    };
    const TexelRegion& c = plan.context;
    if (!c.Empty()) {
        const int width = texels.Width(c.level);
        const int rows = (c.y1 - c.y0 + c.stride - 1) / c.stride;
        std::vector<int> columns;
        for (int64_t x = c.x0; x < c.x1; x += c.stride) columns.push_back(column(c, x, width));
        const RowReader reader(texels, c.level, std::move(columns));
        const size_t n = reader.Size();
        const auto merged = ParallelHistograms<1>(rows, n, [&](int row, RowScratch& scratch, std::array<Accumulator, 1>& acc) {
            const float* p = reader.Read(c.y0 + row * c.stride, scratch.rgba[0].data());
            if (recording) return;
            float* luminance = scratch.luminance[0].data();
            int32_t* bins = scratch.bins[0].data();
            LuminanceRow(luma, p, n, luminance);
            BinRow(luminance, n, bins);
            uint64_t* slots = acc[0].slots.data();
            for (size_t i = 0; i < n; ++i) {
                const float alpha = p[4 * i + 3];
                const uint32_t coverage = alpha == 1.0f ? kWeightOne : CoverageWeight(alpha);
                slots[size_t(bins[i] + 1)] += coverage;  // += 0 for alpha-0 texels (D7)
            }
        });
        out->context.Merge(merged[0]);
    }
    const TexelRegion& g = plan.gradient;
    if (!g.Empty()) {
        const int width = texels.Width(g.level), height = texels.Height(g.level);
        const int rows = (g.y1 - g.y0 + g.stride - 1) / g.stride;
        // Each sample's column and its right neighbour's (wrapping across the seam of a 360 input;
        // none past the right edge of a planar one). With stride 1 the neighbours are the next
        // samples, so one row of n + 1 texels holds both.
        std::vector<int> columns, right;
        for (int64_t x = g.x0; x < g.x1; x += g.stride) {
            const int xi = column(g, x, width);
            columns.push_back(xi);
            right.push_back(xi + 1 < width ? xi + 1 : (g.wrap ? 0 : -1));
        }
        const size_t n = columns.size();
        const bool shared = g.stride == 1;
        std::vector<int> base = columns;
        if (shared) base.push_back(right.back());
        const RowReader baseReader(texels, g.level, std::move(base));
        const RowReader rightReader(texels, g.level, shared ? std::vector<int>{} : std::move(right));
        const RowReader downReader(texels, g.level, std::move(columns));
        const auto merged = ParallelHistograms<1>(rows, n + 1, [&](int row, RowScratch& scratch, std::array<Accumulator, 1>& acc) {
            const int y = g.y0 + row * g.stride;
            const float* p = baseReader.Read(y, scratch.rgba[0].data());
            if (recording) {  // the same reads as below
                if (!shared) rightReader.Read(y, scratch.rgba[1].data());
                if (y + 1 < height) downReader.Read(y + 1, scratch.rgba[2].data());
                return;
            }
            float* lp = scratch.luminance[0].data();
            LuminanceRow(luma, p, baseReader.Size(), lp);
            const float* q = p + 4;
            const float* lq = lp + 1;
            if (!shared) {
                q = rightReader.Read(y, scratch.rgba[1].data());
                float* l = scratch.luminance[1].data();
                LuminanceRow(luma, q, n, l);
                lq = l;
            }
            int32_t* horizontal = scratch.bins[0].data();
            AbsDiffBinRow(lp, lq, n, horizontal);
            uint64_t* slots = acc[0].slots.data();
            // Every texel is read (not only those next to a covered one), so that a TileRecorder
            // pass records the neighbours' tiles too.
            const bool down = y + 1 < height;
            const float* d = nullptr;
            int32_t* vertical = scratch.bins[1].data();
            if (down) {
                d = downReader.Read(y + 1, scratch.rgba[2].data());
                float* ld = scratch.luminance[2].data();
                LuminanceRow(luma, d, n, ld);
                AbsDiffBinRow(lp, ld, n, vertical);
            }
            for (size_t i = 0; i < n; ++i) {
                if (!(p[4 * i + 3] > 0)) continue;
                if (q[4 * i + 3] > 0) slots[size_t(horizontal[i] + 1)] += kWeightOne;
                if (down && d[4 * i + 3] > 0) slots[size_t(vertical[i] + 1)] += kWeightOne;
            }
        });
        out->gradient.Merge(merged[0]);
    }
}

double DarkWeight(double luminance, double gMin) {
    const double r = (luminance / gMin) / 20.0;
    return 1.0 - dmath::Exp(-(r * r));
}

ExposureStatistics AnalyseHistograms(const FrameHistograms& histograms) {
    ExposureStatistics s;
    s.underflow = histograms.view.underflow;
    // The context range (ALGORITHMS §4.2), else the plain view's.
    const LogHistogram* range = &histograms.context;
    if (range->Empty()) {
        range = &histograms.viewPlain;
        s.contextFromView = true;
    }
    if (range->Empty()) return s;
    s.rangeMin = dmath::Exp2(*PercentileLog2(*range, 0.02));
    s.rangeMax = dmath::Exp2(*PercentileLog2(*range, 0.98));

    // G_min and the dark-end weight (ALGORITHMS §4.4), in 16-bit fixed point per bin (D14).
    s.darkWeighting = !histograms.gradient.Empty();
    if (s.darkWeighting) s.gMin = std::max(dmath::Exp2(*PercentileLog2(histograms.gradient, 0.05)), 0x1p-32);
    for (int b = 0; b < kHistogramBins; ++b) {
        const uint64_t count = histograms.view.counts[size_t(b)];
        if (!s.darkWeighting || count == 0) {
            s.weighted[size_t(b)] = count;
            continue;
        }
        const double w = DarkWeight(dmath::Exp2(BinCentreLog2(b)), s.gMin);
        const uint64_t fixed = uint64_t(std::floor(w * kWeightOne + 0.5));
        // round(count * fixed / 65535) without a 128-bit product: count = q 65535 + r.
        const uint64_t q = count / kWeightOne, r = count % kWeightOne;
        s.weighted[size_t(b)] = q * fixed + (r * fixed + kWeightOne / 2) / kWeightOne;
    }
    LogHistogram weighted;
    weighted.counts = s.weighted;
    if (weighted.Empty()) return s;
    s.empty = false;
    s.median = dmath::Exp2(*PercentileLog2(weighted, 0.5));

    // Gaussian smoothing, sigma = 4 bins, truncated at 3 sigma, normalised (ALGORITHMS §4.6).
    constexpr int kRadius = 12;
    std::array<double, 2 * kRadius + 1> kernel{};
    double kernelSum = 0;
    for (int j = -kRadius; j <= kRadius; ++j) {
        kernel[size_t(j + kRadius)] = dmath::Exp(-(j * j) / (2.0 * 16.0));
        kernelSum += kernel[size_t(j + kRadius)];
    }
    s.smoothed.assign(kHistogramBins, 0.0);
    double total = 0;
    for (int i = 0; i < kHistogramBins; ++i) {
        double sum = 0;
        for (int j = -kRadius; j <= kRadius; ++j) {
            const int k = i + j;
            if (k >= 0 && k < kHistogramBins) sum += kernel[size_t(j + kRadius)] * double(s.weighted[size_t(k)]);
        }
        s.smoothed[size_t(i)] = sum / kernelSum;
        total += s.smoothed[size_t(i)];
    }
    for (double& v : s.smoothed) v /= total;

    // Boundaries: the ends of the support and every local minimum between them; a run of equal
    // values is one minimum, placed at its first bin (ALGORITHMS §4.6).
    int firstBin = 0, lastBin = kHistogramBins - 1;
    while (firstBin < kHistogramBins && s.smoothed[size_t(firstBin)] == 0) ++firstBin;
    while (lastBin > firstBin && s.smoothed[size_t(lastBin)] == 0) --lastBin;
    const int lo = std::max(firstBin - 1, 0), hi = std::min(lastBin + 1, kHistogramBins - 1);
    std::vector<int> boundaries = {lo};
    for (int i = lo + 1; i < hi;) {
        int end = i;  // the run of values equal to s[i]
        while (end + 1 < hi && s.smoothed[size_t(end + 1)] == s.smoothed[size_t(i)]) ++end;
        const bool fallsInto = s.smoothed[size_t(i - 1)] > s.smoothed[size_t(i)];
        const bool risesOut = s.smoothed[size_t(end + 1)] > s.smoothed[size_t(end)];
        if (fallsInto && risesOut) boundaries.push_back(i);
        i = end + 1;
    }
    boundaries.push_back(hi);
    for (size_t k = 0; k + 1 < boundaries.size(); ++k) {
        double mass = 0;
        for (int i = boundaries[k]; i < boundaries[k + 1]; ++i) mass += s.smoothed[size_t(i)];
        if (mass >= 0.01) {
            HistogramMode m;
            m.lowBin = boundaries[k];
            m.highBin = boundaries[k + 1];
            m.lowLog2 = BinCentreLog2(m.lowBin);
            m.highLog2 = BinCentreLog2(m.highBin);
            m.mass = mass;
            s.modes.push_back(m);
        }
    }
    return s;
}

}  // namespace softcam::tonemap
