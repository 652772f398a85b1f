#include "tonemap/statistics.h"

#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>

#include "core/fp_env.h"
#include "core/math.h"

namespace softcam::tonemap {

namespace {

/// Coverage (alpha) as a 16-bit fixed-point weight.
uint32_t CoverageWeight(float alpha) {
    if (!(alpha > 0)) return 0;
    if (alpha >= 1) return kWeightOne;
    return uint32_t(alpha * float(kWeightOne) + 0.5f);
}

/// Luminance of a premultiplied texel's straight colour; alpha > 0.
float StraightLuminance(const LumaWeights& luma, const float* p) {
    const float y = Luminance(luma, p[0], p[1], p[2]);
    return p[3] == 1.0f ? y : y / p[3];
}

/// Per-thread histograms, merged by addition (order-independent: integers).
template <typename Fill>
LogHistogram ParallelHistogram(int rows, Fill fill) {
    tbb::enumerable_thread_specific<LogHistogram> partial;
    tbb::parallel_for(tbb::blocked_range<int>(0, rows, 16), [&](const tbb::blocked_range<int>& r) {
        ScopedFpEnvironment fp;
        LogHistogram& h = partial.local();
        for (int row = r.begin(); row < r.end(); ++row) fill(row, h);
    });
    LogHistogram merged;
    for (const LogHistogram& h : partial) merged.Merge(h);
    return merged;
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
    if (!haveReference) return plan;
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

void CollectViewHistograms(const ImageRGBA& frame, const LumaWeights& luma, const StatisticsOptions& options,
                           FrameHistograms* out) {
    const int w = frame.Width(), h = frame.Height();
    const int stride = std::max(1, options.viewStride);
    // cos⁴(pi/2 min(d, 1)) with d = max(|2x/W|, |2y/H|) (ALGORITHMS §4.3): cos⁴ falls with d, so the
    // weight is the smaller of a column's and a row's, each a 16-bit fixed-point table entry.
    auto falloff = [](double position, int size) {
        const double d = std::min(std::fabs(2.0 * (position + 0.5 - 0.5 * size) / size), 1.0);
        const double c = dmath::Cos(dmath::kHalfPi * d);
        const double c2 = c * c;
        return uint32_t(std::floor(c2 * c2 * kWeightOne + 0.5));
    };
    std::vector<uint32_t> columnWeight(static_cast<size_t>(w)), rowWeight(static_cast<size_t>(h));
    for (int x = 0; x < w; ++x) columnWeight[size_t(x)] = falloff(x, w);
    for (int y = 0; y < h; ++y) rowWeight[size_t(y)] = falloff(y, h);
    const int first = stride / 2;  // sample the middle of each stride x stride cell
    const int rows = h > first ? (h - first + stride - 1) / stride : 0;

    tbb::enumerable_thread_specific<std::pair<LogHistogram, LogHistogram>> partial;
    tbb::parallel_for(tbb::blocked_range<int>(0, rows, 8), [&](const tbb::blocked_range<int>& r) {
        ScopedFpEnvironment fp;
        auto& [weighted, plain] = partial.local();
        for (int row = r.begin(); row < r.end(); ++row) {
            const int y = first + row * stride;
            const float* line = frame.Row(y);
            const uint32_t wy = rowWeight[size_t(y)];
            for (int x = first; x < w; x += stride) {
                const float* p = line + 4 * x;
                const uint32_t coverage = CoverageWeight(p[3]);
                if (coverage == 0) continue;  // background (D7)
                const float y0 = StraightLuminance(luma, p);
                const uint32_t centre = std::min(columnWeight[size_t(x)], wy);
                plain.Add(y0, coverage);
                weighted.Add(y0, uint32_t((uint64_t(centre) * coverage + kWeightOne / 2) / kWeightOne));
            }
        }
    });
    for (const auto& [weighted, plain] : partial) {
        out->view.Merge(weighted);
        out->viewPlain.Merge(plain);
    }
}

void CollectTexelHistograms(const LevelTexels& texels, const StatisticsPlan& plan, const LumaWeights& luma,
                            FrameHistograms* out) {
    out->plan = plan;
    if (!plan.visible) return;
    auto column = [](const TexelRegion& r, int64_t x, int width) {
        return int(r.wrap ? ((x % width) + width) % width : x);
    };
    const TexelRegion& c = plan.context;
    if (!c.Empty()) {
        const int width = texels.Width(c.level);
        const int rows = (c.y1 - c.y0 + c.stride - 1) / c.stride;
        out->context.Merge(ParallelHistogram(rows, [&](int row, LogHistogram& hist) {
            const int y = c.y0 + row * c.stride;
            for (int64_t x = c.x0; x < c.x1; x += c.stride) {
                const float* p = texels.Texel(c.level, column(c, x, width), y);
                const uint32_t coverage = CoverageWeight(p[3]);
                if (coverage != 0) hist.Add(StraightLuminance(luma, p), coverage);
            }
        }));
    }
    const TexelRegion& g = plan.gradient;
    if (!g.Empty()) {
        const int width = texels.Width(g.level), height = texels.Height(g.level);
        const int rows = (g.y1 - g.y0 + g.stride - 1) / g.stride;
        out->gradient.Merge(ParallelHistogram(rows, [&](int row, LogHistogram& hist) {
            const int y = g.y0 + row * g.stride;
            for (int64_t x = g.x0; x < g.x1; x += g.stride) {
                const int xi = column(g, x, width);
                const float* p = texels.Texel(g.level, xi, y);
                if (!(p[3] > 0)) continue;
                const float l = StraightLuminance(luma, p);
                // Horizontal and vertical neighbours (wrapping across the seam of a 360 input).
                const int xr = xi + 1 < width ? xi + 1 : (g.wrap ? 0 : -1);
                if (xr >= 0) {
                    const float* q = texels.Texel(g.level, xr, y);
                    if (q[3] > 0) hist.Add(std::fabs(StraightLuminance(luma, q) - l), kWeightOne);
                }
                if (y + 1 < height) {
                    const float* q = texels.Texel(g.level, xi, y + 1);
                    if (q[3] > 0) hist.Add(std::fabs(StraightLuminance(luma, q) - l), kWeightOne);
                }
            }
        }));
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
