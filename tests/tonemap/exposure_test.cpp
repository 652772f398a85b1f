// Histograms, statistics and the three tone modes (issue 5; ALGORITHMS §4, §5, §9).
#include <doctest/doctest.h>
#include <tbb/global_control.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <cstring>
#include <limits>
#include <memory>
#include <random>

#include "core/level_texels.h"
#include "core/math.h"
#include "core/mip.h"
#include "core/patterns.h"
#include "core/tile_source.h"
#include "tonemap/exposure.h"
#include "tonemap/histogram.h"
#include "tonemap/histogram_kernel.h"
#include "tonemap/statistics.h"
#include "tonemap/tone_kernel.h"
#include "tests/test_util.h"

using namespace softcam;
using namespace softcam::tonemap;

namespace {

const LumaWeights kGreyLuma = {0.25f, 0.5f, 0.25f};  // sums to 1: grey Y equals its value

ImageRGBA Constant(int w, int h, float v, float a = 1) {
    ImageRGBA image(w, h);
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            float* p = image.Pixel(x, y);
            p[0] = p[1] = p[2] = v * a, p[3] = a;
        }
    return image;
}

/// A histogram with `weight` at each of the given bins.
LogHistogram Bins(std::initializer_list<std::pair<int, uint64_t>> bins) {
    LogHistogram h;
    for (auto [b, w] : bins) h.counts[size_t(b)] += w;
    return h;
}

int BinOf(double log2Value) { return int(std::floor((log2Value - kHistogramMinStop) * kBinsPerStop)); }

/// Statistics made by hand: a median, a context range and modes.
ExposureStatistics HandStatistics(double median, double rangeMin, double rangeMax,
                                  std::vector<std::pair<double, double>> modes) {
    ExposureStatistics s;
    s.empty = false;
    s.median = median, s.rangeMin = rangeMin, s.rangeMax = rangeMax;
    for (auto [lo, hi] : modes) {
        HistogramMode m;
        m.lowLog2 = lo, m.highLog2 = hi, m.mass = 0.5;
        s.modes.push_back(m);
    }
    return s;
}

}  // namespace

TEST_CASE("the mantissa thresholds are the floats just at or above 2^(k/16) (D14)") {
    for (int k = 1; k <= 15; ++k) {
        const double edge = dmath::Exp2(k / 16.0);
        const float threshold = std::bit_cast<float>((127u << 23) | kMantissaThreshold[size_t(k - 1)]);
        CHECK(double(threshold) >= edge);
        CHECK(double(std::nextafter(threshold, 0.0f)) < edge);
    }
}

TEST_CASE("HistogramBin: underflow, exact edges, the top bin, and agreement with log2") {
    CHECK(HistogramBin(0.0f) == -1);
    CHECK(HistogramBin(-0.0f) == -1);
    CHECK(HistogramBin(-1.0f) == -1);
    CHECK(HistogramBin(std::nanf("")) == -1);
    CHECK(HistogramBin(0x1p-32f) == -1);  // "Y <= 2^-32" is underflow
    CHECK(HistogramBin(std::nextafter(0x1p-32f, 1.0f)) == 0);
    CHECK(HistogramBin(1e-30f) == -1);
    CHECK(HistogramBin(1.0f) == 512);
    CHECK(HistogramBin(2.0f) == 528);
    CHECK(HistogramBin(0.5f) == 496);
    CHECK(HistogramBin(std::nextafter(1.0f, 0.0f)) == 511);
    CHECK(HistogramBin(0x1p32f) == 1023);
    CHECK(HistogramBin(65504.0f) == BinOf(std::log2(65504.0)));
    CHECK(HistogramBin(INFINITY) == 1023);
    for (int k = 1; k <= 15; ++k) {
        const float threshold = std::bit_cast<float>((127u << 23) | kMantissaThreshold[size_t(k - 1)]);
        CHECK(HistogramBin(threshold) == 512 + k);
        CHECK(HistogramBin(std::nextafter(threshold, 0.0f)) == 512 + k - 1);
        CHECK(HistogramBin(threshold * 0x1p-20f) == 512 - 320 + k);  // the same sixteenth 20 stops down
    }
    std::mt19937 rng(7);
    std::uniform_real_distribution<double> exponent(-31.9, 31.9);
    int checked = 0;
    for (int i = 0; i < 200000; ++i) {
        const float y = float(dmath::Exp2(exponent(rng)));
        const double position = (dmath::Log2(y) - kHistogramMinStop) * kBinsPerStop;
        if (std::fabs(position - std::round(position)) < 1e-7) continue;  // too near an edge for log2
        CHECK(HistogramBin(y) == int(std::floor(position)));
        ++checked;
    }
    CHECK(checked > 199000);
}

TEST_CASE("PercentileLog2 interpolates in log2 inside the bin and ignores the underflow counter") {
    CHECK_FALSE(PercentileLog2(LogHistogram{}, 0.5).has_value());
    LogHistogram one = Bins({{512, 100}});
    one.underflow = 1000000;
    CHECK(*PercentileLog2(one, 0.5) == doctest::Approx(0.5 / 16));
    CHECK(*PercentileLog2(one, 0.0) == doctest::Approx(0.0));
    CHECK(*PercentileLog2(one, 1.0) == doctest::Approx(1.0 / 16));
    const LogHistogram two = Bins({{512, 50}, {528, 150}});
    CHECK(*PercentileLog2(two, 0.25) == doctest::Approx(1.0 / 16));  // the top of the first bin
    CHECK(*PercentileLog2(two, 0.5) == doctest::Approx(1.0 + (50.0 / 150) / 16));
}

TEST_CASE("histograms merge to the same bits in any split and order") {
    std::mt19937 rng(3);
    std::uniform_real_distribution<double> e(-40, 20);
    std::vector<float> values(5000);
    for (float& v : values) v = float(dmath::Exp2(e(rng)));
    LogHistogram whole;
    for (float v : values) whole.Add(v, 1 + uint32_t(v * 7) % 65535);
    for (int parts : {2, 3, 7}) {
        std::vector<LogHistogram> partial(static_cast<size_t>(parts));
        for (size_t i = 0; i < values.size(); ++i) partial[(i * 2654435761u) % parts].Add(values[i], 1 + uint32_t(values[i] * 7) % 65535);
        LogHistogram merged;
        for (int k = parts - 1; k >= 0; --k) merged.Merge(partial[size_t(k)]);
        CHECK(merged == whole);
    }
}

TEST_CASE("the view histogram: cos^4 centre weights, coverage, background left out (D7)") {
    StatisticsOptions o;
    o.viewStride = 1;
    FrameHistograms h;
    ImageRGBA frame = Constant(64, 32, 1.0f);
    CollectViewHistograms(frame, kGreyLuma, o, &h);
    CHECK(h.viewPlain.counts[512] == uint64_t(64) * 32 * kWeightOne);
    CHECK(h.viewPlain.Total() == h.viewPlain.counts[512]);
    // The weighted total is the sum of min(column, row) cos^4 weights.
    double expected = 0;
    auto falloff = [](int i, int n) {
        const double d = std::min(std::fabs(2.0 * (i + 0.5 - 0.5 * n) / n), 1.0);
        return std::floor(std::pow(std::cos(M_PI / 2 * d), 4) * kWeightOne + 0.5);
    };
    for (int y = 0; y < 32; ++y)
        for (int x = 0; x < 64; ++x) expected += std::min(falloff(x, 64), falloff(y, 32));
    CHECK(double(h.view.counts[512]) == doctest::Approx(expected).epsilon(1e-6));
    // Half coverage halves the weight; the straight colour's luminance is binned.
    FrameHistograms half;
    CollectViewHistograms(Constant(64, 32, 1.0f, 0.5f), kGreyLuma, o, &half);
    CHECK(half.viewPlain.counts[512] == uint64_t(64) * 32 * 32768);
    FrameHistograms none;
    CollectViewHistograms(Constant(64, 32, 1.0f, 0.0f), kGreyLuma, o, &none);
    CHECK(none.view.Empty());
    CHECK(none.viewPlain.Empty());
    CHECK(none.view.underflow == 0);
}

TEST_CASE("the view histogram counted tile by tile equals the whole frame's, for any tiling and order") {
    // A frame with every kind of pixel: opaque, partly covered, background, a wide range of
    // luminance, zero and negative values.
    std::mt19937_64 rng(83);
    const int w = 203, h = 117;
    ImageRGBA frame(w, h);
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            float* p = frame.Pixel(x, y);
            const int kind = int(rng() % 8);
            const float a = kind == 0 ? 0.0f : kind == 1 ? float(rng() % 1000) / 1000.0f : 1.0f;
            for (int c = 0; c < 3; ++c) p[c] = a * std::ldexp(float(rng() % 4096) / 4096.0f, int(rng() % 24) - 12);
            if (kind == 2) p[1] = -p[1];
            p[3] = a;
        }
    for (int stride : {1, 2, 3}) {
        StatisticsOptions o;
        o.viewStride = stride;
        FrameHistograms whole;
        CollectViewHistograms(frame, kGreyLuma, o, &whole);
        CHECK_FALSE(whole.view.Empty());
        for (int tile : {16, 37, 64}) {
            std::vector<std::array<int, 4>> rects;
            for (int y = 0; y < h; y += tile)
                for (int x = 0; x < w; x += tile) rects.push_back({x, y, std::min(w, x + tile), std::min(h, y + tile)});
            std::shuffle(rects.begin(), rects.end(), rng);
            ViewHistogramCollector collector(w, h, kGreyLuma, o);
            tbb::parallel_for(size_t(0), rects.size(), [&](size_t k) {
                collector.Add(frame, rects[k][0], rects[k][1], rects[k][2], rects[k][3]);
            });
            CAPTURE(stride);
            CAPTURE(tile);
            CHECK(collector.Complete());
            FrameHistograms tiled;
            collector.AddTo(&tiled);
            CHECK(tiled.view == whole.view);
            CHECK(tiled.viewPlain == whole.viewPlain);
            // A tile left out, or one counted twice, is noticed.
            ViewHistogramCollector missing(w, h, kGreyLuma, o), twice(w, h, kGreyLuma, o);
            for (size_t k = 0; k < rects.size(); ++k) {
                if (k != 0) missing.Add(frame, rects[k][0], rects[k][1], rects[k][2], rects[k][3]);
                twice.Add(frame, rects[k][0], rects[k][1], rects[k][2], rects[k][3]);
            }
            twice.Add(frame, rects[0][0], rects[0][1], rects[0][2], rects[0][3]);
            CHECK_FALSE(missing.Complete());
            CHECK_FALSE(twice.Complete());
        }
    }
}

TEST_CASE("statistics are identical for 1, 2, 3 and 7 threads") {
    const ImageRGBA ramp = patterns::LuminanceRamp(512, 256);
    const MipChain mips(ramp.Clone());
    const MipChainTexels texels(mips);
    const InputMapping mapping = InputMapping::Planar(512, 256, 80 * kDegrees, NAN, NAN);
    const View view = ResolveView(ViewSpec::Parse("lens=perspective,fov=40,yaw=5"), 320, 200, Projection::Planar);
    std::optional<FrameHistograms> first;
    for (int threads : {1, 2, 3, 7}) {
        tbb::global_control limit(tbb::global_control::max_allowed_parallelism, size_t(threads));
        FrameHistograms h;
        const StatisticsPlan plan = PlanStatistics(mapping, view, texels);
        CollectTexelHistograms(texels, plan, kGreyLuma, &h);
        CollectViewHistograms(ramp, kGreyLuma, {}, &h);
        if (!first) {
            first = h;
            continue;
        }
        CHECK(h.view == first->view);
        CHECK(h.context == first->context);
        CHECK(h.gradient == first->gradient);
    }
}

TEST_CASE("PlanStatistics: the context is 9x the view's extent, three levels coarser, wrapped on a sphere") {
    const MipChain mips(Constant(4096, 2048, 1.0f));
    const MipChainTexels texels(mips);
    const InputMapping sphere = InputMapping::Spherical(4096, 2048);
    // A 1024-pixel-wide view of 22.5 degrees: 256 level-0 texels across, so LOD about -2, level 0.
    const View narrow = ResolveView(ViewSpec::Parse("lens=perspective,fov=22.5,yaw=180"), 1024, 512, Projection::Spherical);
    const StatisticsPlan plan = PlanStatistics(sphere, narrow, texels);
    REQUIRE(plan.visible);
    CHECK(plan.lod == doctest::Approx(-2).epsilon(0.05));
    CHECK(plan.viewLevel == 0);
    CHECK(plan.contextLevel == 3);
    // Looking at the seam (yaw 180): one interval across it.
    CHECK(plan.gradient.wrap);
    const int64_t width = plan.gradient.x1 - plan.gradient.x0;
    CHECK(width == doctest::Approx(256).epsilon(0.02));
    CHECK(plan.gradient.x0 < 0);  // starts left of u = 0 and wraps
    const int64_t contextWidth = plan.context.x1 - plan.context.x0;
    CHECK(double(contextWidth) == doctest::Approx(9 * 256 / 8.0).epsilon(0.03));
    // A wide view: the context's 9x covers the whole width, clamped to it.
    const View wide = ResolveView(ViewSpec::Parse("lens=perspective,fov=90"), 256, 256, Projection::Spherical);
    const StatisticsPlan widePlan = PlanStatistics(sphere, wide, texels);
    // f = 128 pixels per radian against 4096 / 2pi texels: 5.09 texels per pixel, LOD 2.35.
    CHECK(widePlan.lod == doctest::Approx(std::log2(4096 / (2 * M_PI) / 128)).epsilon(1e-3));
    CHECK(widePlan.viewLevel == 2);
    CHECK(widePlan.contextLevel == 5);
    CHECK(widePlan.context.x0 == 0);
    CHECK(widePlan.context.x1 == texels.Width(widePlan.contextLevel));
    CHECK(widePlan.context.stride >= 1);
    // Looking away from a planar image: nothing visible.
    const InputMapping planar = InputMapping::Planar(4096, 2048, 60 * kDegrees, NAN, NAN);
    const View away = ResolveView(ViewSpec::Parse("lens=perspective,fov=60,yaw=180"), 64, 64, Projection::Planar);
    CHECK_FALSE(PlanStatistics(planar, away, texels).visible);
}

TEST_CASE("the gradient histogram holds only non-zero differences, G_min is their P5") {
    // Columns alternate 1 and 1.5: |dY| = 0.5 horizontally, 0 vertically (left out).
    ImageRGBA stripes(64, 64);
    for (int y = 0; y < 64; ++y)
        for (int x = 0; x < 64; ++x) {
            float* p = stripes.Pixel(x, y);
            p[0] = p[1] = p[2] = x % 2 ? 1.5f : 1.0f, p[3] = 1;
        }
    const MipChain mips(stripes.Clone());
    const MipChainTexels texels(mips);
    StatisticsPlan plan;
    plan.visible = true;
    plan.gradient = TexelRegion{0, 0, 64, 0, 64, 1, false};
    plan.context = TexelRegion{0, 0, 64, 0, 64, 1, false};
    FrameHistograms h;
    CollectTexelHistograms(texels, plan, kGreyLuma, &h);
    CHECK(h.gradient.Total() == uint64_t(63) * 64 * kWeightOne);  // 63 horizontal pairs per row
    CHECK(h.gradient.counts[size_t(BinOf(-1.0))] == h.gradient.Total());
    CollectViewHistograms(stripes, kGreyLuma, {}, &h);
    const ExposureStatistics s = AnalyseHistograms(h);
    CHECK(s.darkWeighting);
    CHECK(s.gMin == doctest::Approx(0.5).epsilon(1.0 / 16));
    CHECK_FALSE(s.contextFromView);
    CHECK(s.rangeMin == doctest::Approx(1.0).epsilon(0.05));
    CHECK(s.rangeMax == doctest::Approx(1.5).epsilon(0.05));
}

TEST_CASE("dark weight and boost vectors (ALGORITHMS §9)") {
    CHECK(DarkWeight(20.0, 1.0) == doctest::Approx(0.6321).epsilon(1e-4));
    CHECK(DarkWeight(1.0, 1.0) == doctest::Approx(0.0025).epsilon(0.01));
    CHECK(DarkWeight(40.0, 1.0) == doctest::Approx(0.98).epsilon(0.01));
    CHECK(ContrastBoost(1.0, 1.1) == doctest::Approx(1.2230).epsilon(1e-4));
    CHECK(ContrastBoost(3.0, 3.0) == doctest::Approx(2.5));
    CHECK(ContrastBoost(1.0, 2.0) == doctest::Approx(1.0).epsilon(1e-5));
}

TEST_CASE("Reinhard eq. 4 vectors (ALGORITHMS §9)") {
    for (double l : {0.0, 0.01, 0.18, 0.5, 0.99, 1.0}) CHECK(Reinhard(l, 1.0) == doctest::Approx(l));
    CHECK(Reinhard(32.0, 32.0) == doctest::Approx(1.0));
    CHECK(Reinhard(5.0, 5.0) == doctest::Approx(1.0));
    CHECK(Reinhard(0.18, 32.0) == doctest::Approx(0.1526).epsilon(1e-3));
    CHECK(Reinhard(0.18, 1e30) == doctest::Approx(0.1525).epsilon(1e-3));
    CHECK(Reinhard(1.0, 32.0) == doctest::Approx(0.5005).epsilon(1e-3));
}

TEST_CASE("target zone: grey in flat contexts, III to VII across a wide one") {
    CHECK(TargetZone(1.0, 0.5, 2.0) == doctest::Approx(5.0));         // 2 stops: no shift
    CHECK(TargetZone(1.0, 1.0 / 32, 32.0) == doctest::Approx(5.0));   // in the middle of 10 stops
    CHECK(TargetZone(32.0, 1.0 / 32, 32.0) == doctest::Approx(7.0));  // at the top
    CHECK(TargetZone(1.0 / 32, 1.0 / 32, 32.0) == doctest::Approx(3.0));
    CHECK(TargetZone(1e6, 1.0 / 32, 32.0) == doctest::Approx(7.0));   // t clamps
    CHECK(TargetZone(2.0, 2.0, 2.0) == doctest::Approx(5.0));         // D = 0
    CHECK(ZoneLuminance(5) == doctest::Approx(0.18));
    CHECK(ZoneLuminance(7) == doctest::Approx(0.72));
}

TEST_CASE("linear mode: L_max snaps to the top of its mode within the cap, never beyond it") {
    ToneSettings settings;
    settings.mode = ToneMode::Auto;
    // Median 1 in a 2-stop context: zone V, scale0 = 0.18, L_max0 = 2^2.474.
    const double log2LMax0 = std::log2(1 / 0.18);
    ToneTarget t = SolveTone(HandStatistics(1.0, 0.5, 2.0, {{-3, log2LMax0 + 1.5}}), settings);
    CHECK(t.lMax0 == doctest::Approx(1 / 0.18));
    CHECK(std::log2(t.lMax) == doctest::Approx(log2LMax0 + 1.5));
    CHECK(t.snappedMode == 0);
    t = SolveTone(HandStatistics(1.0, 0.5, 2.0, {{-3, log2LMax0 + 2.5}}), settings);
    CHECK(t.lMax == doctest::Approx(t.lMax0));  // beyond the 2-stop cap
    CHECK(t.snappedMode == -1);
    settings.snapCapStops = 3;
    t = SolveTone(HandStatistics(1.0, 0.5, 2.0, {{-3, log2LMax0 + 2.5}}), settings);
    CHECK(std::log2(t.lMax) == doctest::Approx(log2LMax0 + 2.5));
    // L_max0 between modes: no snap.
    t = SolveTone(HandStatistics(1.0, 0.5, 2.0, {{-3, 0}, {3, 5}}), settings);
    CHECK(t.lMax == doctest::Approx(t.lMax0));
}

TEST_CASE("compressive mode: L_white is the highest boosted mode top within five octaves (reading R1)") {
    ToneSettings settings;
    settings.mode = ToneMode::Compressive;
    const double lMax0 = 1 / 0.18;
    // A wide context (c = 1), tops at L_max0 * 2^1, 2^4 and 2^7.
    ToneTarget t = SolveTone(HandStatistics(1.0, 0.5, 2.0, {{-3, std::log2(lMax0) + 1}, {3, std::log2(lMax0) + 4},
                                                           {6, std::log2(lMax0) + 7}}),
                             settings);
    CHECK(t.contrast == doctest::Approx(1.0).epsilon(1e-5));
    CHECK(t.lMax == doctest::Approx(lMax0));  // no snap of the scale
    CHECK(t.lWhiteRaw == doctest::Approx(lMax0 * 16).epsilon(1e-4));
    // Only a top beyond the cap: the cap.
    t = SolveTone(HandStatistics(1.0, 0.5, 2.0, {{6, std::log2(lMax0) + 7}}), settings);
    CHECK(t.lWhiteRaw == doctest::Approx(lMax0 * 32));
    // Nothing above L_max0: L_white = L_max0, and Reinhard is then the identity.
    t = SolveTone(HandStatistics(1.0, 0.5, 2.0, {{-6, 0}}), settings);
    CHECK(t.lWhiteRaw == doctest::Approx(lMax0));
}

TEST_CASE("hysteresis: beta = 1 - exp(-dt/0.75), frame-rate independent, never overshoots (ALGORITHMS §9)") {
    ToneSettings settings;
    settings.mode = ToneMode::Auto;
    // Statistics whose target scale is 1, then 2 (median halves).
    const double median1 = 0.18;
    auto stats = [&](double median) { return HandStatistics(median, 0.5, 2.0, {}); };
    auto log2Scale = [](const ToneParameters& p) { return std::log2(p.finalScale); };

    ExposureController one(settings);
    CHECK(log2Scale(one.Update(stats(median1), 0.0)) == doctest::Approx(0.0));  // the first frame jumps
    const double afterOne = log2Scale(one.Update(stats(median1 / 2), 0.75));
    CHECK(afterOne == doctest::Approx(1 - std::exp(-1.0)).epsilon(1e-9));
    CHECK(afterOne == doctest::Approx(0.632).epsilon(1e-3));

    ExposureController two(settings);
    two.Update(stats(median1), 0.0);
    two.Update(stats(median1 / 2), 0.375);
    const double afterTwo = log2Scale(two.Update(stats(median1 / 2), 0.75));
    CHECK(std::fabs(afterTwo - afterOne) < 1e-6);

    // A long stall and a zero step: no overshoot, no change.
    ExposureController stall(settings);
    stall.Update(stats(median1), 0.0);
    const double afterStall = log2Scale(stall.Update(stats(median1 / 2), 100.0));
    CHECK(afterStall <= 1.0);
    CHECK(afterStall > 0.999999);
    CHECK(log2Scale(stall.Update(stats(median1), 100.0)) == doctest::Approx(afterStall));
    // Monotone approach from below, each step short of the target.
    ExposureController glide(settings);
    glide.Update(stats(median1), 0.0);
    double previous = 0;
    for (int frame = 1; frame <= 240; ++frame) {
        const double now = log2Scale(glide.Update(stats(median1 / 2), frame / 60.0));
        CHECK(now > previous);
        CHECK(now < 1.0);
        previous = now;
    }
}

TEST_CASE("controller: fixed mode, empty frames, lock, bias and resets") {
    ToneSettings fixed;
    fixed.exposureEv = 2;
    ExposureController c(fixed);
    CHECK(c.Update(ExposureStatistics{}, 0).finalScale == doctest::Approx(4.0));
    fixed.white = 8.0;
    c.SetSettings(fixed);
    CHECK(c.Update(ExposureStatistics{}, 1).finalScale == doctest::Approx(1 / 8.0));

    ToneSettings automatic;
    automatic.mode = ToneMode::Auto;
    ExposureController a(automatic);
    // The very first frame empty: scale 1.
    ToneParameters p = a.Update(ExposureStatistics{}, 0);
    CHECK(p.finalScale == 1.0);
    CHECK_FALSE(p.metered);
    p = a.Update(HandStatistics(0.18 / 4, 0.1, 0.2, {}), 0.1);  // first frame with data jumps: scale 4
    CHECK(p.finalScale == doctest::Approx(4.0));
    // An empty frame keeps the exposure.
    CHECK(a.Update(ExposureStatistics{}, 0.2).finalScale == doctest::Approx(4.0));
    // Locked: new statistics are ignored.
    a.SetLocked(true);
    p = a.Update(HandStatistics(0.18 * 8, 0.1, 0.2, {}), 5.0);
    CHECK(p.finalScale == doctest::Approx(4.0));
    CHECK(p.locked);
    a.SetLocked(false);
    // Bias: a turn of the dial, at once, without a reset.
    ToneSettings biased = automatic;
    biased.evBias = 1;
    a.SetSettings(biased);
    CHECK(a.Update(HandStatistics(0.18 / 4, 0.1, 0.2, {}), 5.0).finalScale == doctest::Approx(8.0));
    // A mode switch resets: the next frame jumps to its target.
    ToneSettings compressive = biased;
    compressive.mode = ToneMode::Compressive;
    a.SetSettings(compressive);
    CHECK(a.Update(HandStatistics(0.18, 0.1, 0.2, {}), 5.01).finalScale == doctest::Approx(2.0));
    a.Reset();
    CHECK(a.Update(HandStatistics(0.18 * 2, 0.1, 0.2, {}), 5.02).finalScale == doctest::Approx(1.0));
}

TEST_CASE("ApplyTone: linear scaling, compressive against the double reference, no NaN from hostile values") {
    ImageRGBA frame(8, 4);
    const float values[] = {0.0f, 1e-8f, 0.01f, 0.18f, 1.0f, 3.0f, 100.0f, 65504.0f};
    for (int y = 0; y < 4; ++y)
        for (int x = 0; x < 8; ++x) {
            float* p = frame.Pixel(x, y);
            const float v = values[x];
            p[0] = v * (y == 1 ? 2.0f : 1.0f), p[1] = v, p[2] = y == 2 ? -v : v;  // colours and a negative
            p[3] = y == 3 ? 0.5f : 1.0f;
            if (y == 3) p[0] *= 0.5f, p[1] *= 0.5f, p[2] *= 0.5f;  // premultiplied grey at half coverage
        }
    ToneParameters linear;
    linear.mode = ToneMode::Auto;
    linear.finalScale = 0.5;
    ImageRGBA scaled = frame.Clone();
    ApplyTone(scaled, linear, kGreyLuma);
    CHECK(scaled.Pixel(4, 0)[0] == 0.5f);
    CHECK(scaled.Pixel(4, 3)[3] == 0.5f);

    ToneParameters comp;
    comp.mode = ToneMode::Compressive;
    comp.finalScale = 0.25, comp.contrast = 1.2, comp.median = 0.5, comp.lWhite = 16;
    ImageRGBA toned = frame.Clone();
    ApplyTone(toned, comp, kGreyLuma);
    for (int y = 0; y < 4; ++y)
        for (int x = 0; x < 8; ++x) {
            const float* in = frame.Pixel(x, y);
            const float* out = toned.Pixel(x, y);
            for (int c = 0; c < 4; ++c) CHECK(std::isfinite(out[c]));
            CHECK(out[3] == in[3]);
            const double a = in[3];
            const double yIn = (0.25 * in[0] + 0.5 * in[1] + 0.25 * in[2]) / a;
            const double yOut = (0.25 * out[0] + 0.5 * out[1] + 0.25 * out[2]) / a;
            const double expected = yIn > 0 ? Reinhard(0.25 * std::max(1.2 * (yIn - 0.5) + 0.5, 0.0), 16) : 0;
            CHECK(yOut == doctest::Approx(expected).epsilon(1e-5));
            CHECK(yOut <= 1.0 + 1e-6);
        }
    // Grey stays grey; colour ratios are kept.
    const float* red = toned.Pixel(3, 1);
    CHECK(red[0] / red[1] == doctest::Approx(2.0));
}

TEST_CASE("auto mode on the 20-stop ramp puts the view's median at the target zone within 1/16 stop") {
    const ImageRGBA ramp = patterns::LuminanceRamp(1024, 512);
    // Only the clean top 7/8 of the ramp, as the frame and as the context.
    ImageRGBA clean(1024, 448);
    for (int y = 0; y < 448; ++y)
        for (int x = 0; x < 1024; ++x)
            for (int c = 0; c < 4; ++c) clean.Pixel(x, y)[c] = ramp.Pixel(x, y)[c];
    const MipChain mips(clean.Clone());
    const MipChainTexels texels(mips);
    FrameHistograms h;
    StatisticsPlan plan;
    plan.visible = true;
    plan.context = TexelRegion{0, 0, 1024, 0, 448, 1, false};
    plan.gradient = plan.context;
    CollectTexelHistograms(texels, plan, kGreyLuma, &h);
    CollectViewHistograms(clean, kGreyLuma, {}, &h);
    const ExposureStatistics s = AnalyseHistograms(h);
    REQUIRE_FALSE(s.empty);
    CHECK(std::log2(s.rangeMax / s.rangeMin) == doctest::Approx(0.96 * 20).epsilon(0.01));
    ToneSettings settings;
    settings.mode = ToneMode::Auto;
    ExposureController controller(settings);
    const ToneParameters p = controller.Update(s, 0);
    ImageRGBA toned = clean.Clone();
    ApplyTone(toned, p, kGreyLuma);
    FrameHistograms after;
    CollectViewHistograms(toned, kGreyLuma, {}, &after);
    // The median of the toned view, with the same dark-end weighting as the metering.
    FrameHistograms weighted = h;
    weighted.view = after.view;
    for (auto& c : weighted.gradient.counts) c = 0;
    weighted.gradient.counts[size_t(BinOf(std::log2(s.gMin * p.finalScale)))] = 1;
    const ExposureStatistics toneStats = AnalyseHistograms(weighted);
    const double zone = TargetZone(s.median, s.rangeMin, s.rangeMax);
    CHECK(std::fabs(std::log2(toneStats.median) - std::log2(ZoneLuminance(zone))) <= 1.0 / 16);
    CHECK(p.target.snappedMode == -1);  // the ramp's one mode ends far beyond the 2-stop cap
}

TEST_CASE("the tone kernel gives the scalar reference's bits on every compiled SIMD target") {
    std::mt19937 rng(11);
    std::uniform_real_distribution<double> e(-30, 17);
    std::uniform_real_distribution<float> unit(0, 1);
    const size_t n = 4099;  // not a multiple of any vector width: the tail runs too
    std::vector<float> input(4 * n);
    for (size_t i = 0; i < n; ++i) {
        const float a = i % 7 == 0 ? 0.0f : i % 5 == 0 ? unit(rng) : 1.0f;
        for (int c = 0; c < 3; ++c) {
            float v = float(dmath::Exp2(e(rng)));
            if (i % 11 == size_t(c)) v = -v;  // negative radiance (scRGB)
            if (i % 13 == 0) v = 0;
            input[4 * i + size_t(c)] = a > 0 ? v * a : v;
        }
        input[4 * i + 3] = a;
    }
    const LumaWeights luma = WorkingSpaceLuma(color::Rec709());
    for (bool compressive : {false, true}) {
        ToneKernel k;
        k.compressive = compressive;
        k.scale = 0.37f, k.luma = luma, k.contrast = 1.7f, k.median = 0.21f, k.white = 11.0f;
        k.invWhite2 = float(1.0 / (11.0 * 11.0));
        std::vector<float> expected = input;
        ToneRowReference(k, expected.data(), n);
        const std::vector<std::string> targets = test::ForEachSimdTarget([&](const std::string& target) {
            std::vector<float> got = input;
            ToneRow(k, got.data(), n);
            INFO(target << (compressive ? " compressive" : " linear"));
            CHECK(std::memcmp(got.data(), expected.data(), got.size() * sizeof(float)) == 0);
        });
        CHECK(targets.size() >= 2);
        for (float v : expected) CHECK(std::isfinite(v));
    }
}

namespace {

/// Forwards to another LevelTexels through the virtual Texel only: the path a tile set takes.
class ForwardingTexels final : public LevelTexels {
public:
    explicit ForwardingTexels(const LevelTexels& inner) : inner_(inner) {}
    int LevelCount() const override { return inner_.LevelCount(); }
    int Width(int level) const override { return inner_.Width(level); }
    int Height(int level) const override { return inner_.Height(level); }
    const float* Texel(int level, int x, int y) const override { return inner_.Texel(level, x, y); }

private:
    const LevelTexels& inner_;
};

uint32_t ReferenceCoverage(float alpha) {
    if (!(alpha > 0)) return 0;
    if (alpha >= 1) return kWeightOne;
    return uint32_t(alpha * float(kWeightOne) + 0.5f);
}

float ReferenceStraight(const LumaWeights& luma, const float* p) {
    const float y = Luminance(luma, p[0], p[1], p[2]);
    return p[3] == 1.0f ? y : y / p[3];
}

/// The metering written sample by sample from its definition (the implementation before the row
/// kernels): the histograms the fast paths must reproduce bit for bit.
void ReferenceTexelHistograms(const LevelTexels& texels, const StatisticsPlan& plan, const LumaWeights& luma,
                              FrameHistograms* out) {
    auto column = [](const TexelRegion& r, int64_t x, int width) {
        return int(r.wrap ? ((x % width) + width) % width : x);
    };
    const TexelRegion& c = plan.context;
    for (int y = c.y0; y < c.y1; y += c.stride)
        for (int64_t x = c.x0; x < c.x1; x += c.stride) {
            const float* p = texels.Texel(c.level, column(c, x, texels.Width(c.level)), y);
            const uint32_t coverage = ReferenceCoverage(p[3]);
            if (coverage != 0) out->context.Add(ReferenceStraight(luma, p), coverage);
        }
    const TexelRegion& g = plan.gradient;
    const int width = texels.Width(g.level), height = texels.Height(g.level);
    for (int y = g.y0; y < g.y1; y += g.stride)
        for (int64_t x = g.x0; x < g.x1; x += g.stride) {
            const int xi = column(g, x, width);
            const float* p = texels.Texel(g.level, xi, y);
            if (!(p[3] > 0)) continue;
            const float l = ReferenceStraight(luma, p);
            const int xr = xi + 1 < width ? xi + 1 : (g.wrap ? 0 : -1);
            if (xr >= 0) {
                const float* q = texels.Texel(g.level, xr, y);
                if (q[3] > 0) out->gradient.Add(std::fabs(ReferenceStraight(luma, q) - l), kWeightOne);
            }
            if (y + 1 < height) {
                const float* q = texels.Texel(g.level, xi, y + 1);
                if (q[3] > 0) out->gradient.Add(std::fabs(ReferenceStraight(luma, q) - l), kWeightOne);
            }
        }
}

void ReferenceViewHistograms(const ImageRGBA& frame, const LumaWeights& luma, int stride, FrameHistograms* out) {
    const int w = frame.Width(), h = frame.Height();
    auto falloff = [](double position, int size) {
        const double d = std::min(std::fabs(2.0 * (position + 0.5 - 0.5 * size) / size), 1.0);
        const double c = dmath::Cos(dmath::kHalfPi * d);
        const double c2 = c * c;
        return uint32_t(std::floor(c2 * c2 * kWeightOne + 0.5));
    };
    for (int y = stride / 2; y < h; y += stride)
        for (int x = stride / 2; x < w; x += stride) {
            const float* p = frame.Pixel(x, y);
            const uint32_t coverage = ReferenceCoverage(p[3]);
            if (coverage == 0) continue;
            const float l = ReferenceStraight(luma, p);
            const uint32_t centre = std::min(falloff(x, w), falloff(y, h));
            out->viewPlain.Add(l, coverage);
            out->view.Add(l, uint32_t((uint64_t(centre) * coverage + kWeightOne / 2) / kWeightOne));
        }
}

/// A frame of hostile samples: wide range, negatives, zeros, NaN, Inf, partial and zero alpha.
ImageRGBA HostileImage(int w, int h, uint32_t seed) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> e(-40, 20);
    std::uniform_real_distribution<float> unit(0, 1);
    ImageRGBA image(w, h);
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            float* p = image.Pixel(x, y);
            const uint32_t k = rng() % 16;
            const float a = k == 0 ? 0.0f : k == 1 ? unit(rng) : k == 2 ? 1.5f : 1.0f;
            for (int c = 0; c < 3; ++c) {
                float v = float(dmath::Exp2(e(rng)));
                if (rng() % 9 == 0) v = -v;
                if (rng() % 17 == 0) v = 0;
                if (x % 8 < 3 && y % 5 < 2) v = 0.25f;  // flat patches: zero differences, long runs
                p[c] = v * (a > 0 ? a : 1.0f);
            }
            if (k == 3) p[0] = std::nanf("");
            if (k == 4) p[1] = INFINITY;
            p[3] = a;
        }
    return image;
}

}  // namespace

TEST_CASE("the histogram kernels give the scalar references' bits on every compiled SIMD target") {
    std::mt19937 rng(5);
    std::uniform_real_distribution<double> e(-40, 40);
    const size_t n = 4099;  // not a multiple of any vector width: the tail runs too
    std::vector<float> values(n), others(n), rgba(4 * n);
    std::vector<float> special = {0.0f, -0.0f, 0x1p-32f, std::nextafter(0x1p-32f, 1.0f), 1.0f, 0x1p32f,
                                  std::nextafter(0x1p32f, 0.0f), INFINITY, -INFINITY, std::nanf(""), -std::nanf(""),
                                  1e-45f, 65504.0f, std::numeric_limits<float>::max()};
    for (int k = 1; k <= 15; ++k) {
        const float t = std::bit_cast<float>((127u << 23) | kMantissaThreshold[size_t(k - 1)]);
        special.push_back(t);
        special.push_back(std::nextafter(t, 0.0f));
        special.push_back(t * 0x1p-31f);
    }
    for (size_t i = 0; i < n; ++i) {
        values[i] = i < special.size() ? special[i] : float(dmath::Exp2(e(rng))) * (i % 7 == 0 ? -1.0f : 1.0f);
        others[i] = i % 3 == 0 ? values[i] : float(dmath::Exp2(e(rng)));
        const float a = i % 5 == 0 ? 0.0f : i % 5 == 1 ? 0.3f : i % 11 == 0 ? -1.0f : 1.0f;
        for (int c = 0; c < 3; ++c) rgba[4 * i + size_t(c)] = float(dmath::Exp2(e(rng) / 2)) * (i % 13 == size_t(c) ? -1.0f : 1.0f);
        rgba[4 * i + 3] = a;
    }
    const LumaWeights luma = WorkingSpaceLuma(color::Rec709());
    std::vector<float> expectedLuminance(n);
    std::vector<int32_t> expectedBins(n), expectedDiff(n);
    LuminanceRowReference(luma, rgba.data(), n, expectedLuminance.data());
    BinRowReference(values.data(), n, expectedBins.data());
    AbsDiffBinRowReference(values.data(), others.data(), n, expectedDiff.data());
    for (size_t i = 0; i < n; ++i) CHECK(expectedBins[i] == HistogramBin(values[i]));
    const std::vector<std::string> targets = test::ForEachSimdTarget([&](const std::string& target) {
        INFO(target);
        for (size_t length : {n, size_t(1), size_t(17)}) {
            std::vector<float> luminance(length);
            std::vector<int32_t> bins(length), diff(length);
            LuminanceRow(luma, rgba.data(), length, luminance.data());
            BinRow(values.data(), length, bins.data());
            AbsDiffBinRow(values.data(), others.data(), length, diff.data());
            CHECK(std::memcmp(luminance.data(), expectedLuminance.data(), length * sizeof(float)) == 0);
            CHECK(std::memcmp(bins.data(), expectedBins.data(), length * sizeof(int32_t)) == 0);
            CHECK(std::memcmp(diff.data(), expectedDiff.data(), length * sizeof(int32_t)) == 0);
        }
    });
    CHECK(targets.size() >= 2);
}

TEST_CASE("the row-based metering gives the per-sample definition's histograms: direct and virtual texels, a tile set missing tiles, wrap, strides") {
    const LumaWeights luma = WorkingSpaceLuma(color::Rec709());
    const MipChain mips(HostileImage(203, 101, 9));
    const MipChainTexels direct(mips);
    const ForwardingTexels forwarded(direct);
    struct Case {
        TexelRegion context, gradient;
    };
    const std::vector<Case> cases = {
        {{0, 0, 203, 0, 101, 1, false}, {0, 0, 203, 0, 101, 1, false}},        // whole level, stride 1
        {{1, 3, 90, 5, 50, 3, false}, {0, 7, 200, 2, 101, 2, false}},          // strides, the bottom edge
        {{2, -20, 30, 0, 25, 1, true}, {0, -37, 180, 10, 60, 1, true}},        // across the seam
        {{0, 150, 203 + 90, 0, 101, 4, true}, {0, 0, 203, 0, 101, 3, true}},   // the whole width wrapped
        {{0, 5, 6, 7, 8, 1, false}, {0, 202, 203, 100, 101, 1, false}},        // one texel, the corner
    };
    for (const Case& c : cases) {
        StatisticsPlan plan;
        plan.visible = true;
        plan.context = c.context, plan.gradient = c.gradient;
        FrameHistograms expected;
        ReferenceTexelHistograms(direct, plan, luma, &expected);
        for (const LevelTexels* texels : {static_cast<const LevelTexels*>(&direct), static_cast<const LevelTexels*>(&forwarded)}) {
            FrameHistograms got;
            CollectTexelHistograms(*texels, plan, luma, &got);
            CHECK(got.context == expected.context);
            CHECK(got.gradient == expected.gradient);
        }
    }
    // A tile set with tiles missing (read from their finest resident ancestor): the same
    // histograms as the definition, and the same fallback count as the same rows read texel by
    // texel (through ForwardingTexels, which hides the tile set from the row reader).
    const auto source = MakeMemoryPyramid(MipChain(HostileImage(256, 128, 9)), 32);  // levels that halve
    TileSetTexels::TileMap tiles;
    for (int l = 0; l < source->Info().LevelCount(); ++l)
        for (int ty = 0; ty < source->Info().TilesY(l); ++ty)
            for (int tx = 0; tx < source->Info().TilesX(l); ++tx) {
                const TileKey key{l, tx, ty};
                if (l >= 2 || (tx * 7 + ty * 3 + l) % 4 < 2)
                    tiles.emplace(key, std::make_shared<const ImageRGBA>(source->ReadTile(key)));
            }
    for (const Case& c : cases) {
        StatisticsPlan plan;
        plan.visible = true;
        plan.context = c.context, plan.gradient = c.gradient;
        const TileSetTexels fast(source->Info(), tiles), reference(source->Info(), tiles),
            texelByTexel(source->Info(), tiles);
        FrameHistograms expected, got, throughForwarding;
        ReferenceTexelHistograms(reference, plan, luma, &expected);
        CollectTexelHistograms(fast, plan, luma, &got);
        CHECK(got.context == expected.context);
        CHECK(got.gradient == expected.gradient);
        CollectTexelHistograms(ForwardingTexels(texelByTexel), plan, luma, &throughForwarding);
        CHECK(throughForwarding.context == expected.context);
        CHECK(fast.FallbackCount() > 0);  // the case reads absent tiles
        CHECK(fast.FallbackCount() == texelByTexel.FallbackCount());
    }
    const ImageRGBA frame = HostileImage(331, 197, 4);
    for (int stride : {1, 2, 3, 4}) {
        StatisticsOptions options;
        options.viewStride = stride;
        FrameHistograms expected, got;
        ReferenceViewHistograms(frame, luma, stride, &expected);
        CollectViewHistograms(frame, luma, options, &got);
        CHECK(got.view == expected.view);
        CHECK(got.viewPlain == expected.viewPlain);
        CHECK(got.view.underflow > 0);
    }
}

TEST_CASE("PlanStatistics: a small planar image between the grid's rays is visible, whole, at its own level") {
    // A 2-degree image seen in a 90-degree view, off the view centre: no ray of the 33x33 grid
    // (2.8 degrees apart) lands on it, but it is on screen.
    const MipChain mips(Constant(256, 128, 1.0f));
    const MipChainTexels texels(mips);
    const InputMapping planar = InputMapping::Planar(256, 128, 2 * kDegrees, NAN, NAN);
    const View view = ResolveView(ViewSpec::Parse("lens=perspective,fov=90,yaw=1.4,pitch=1.4"), 64, 64, Projection::Planar);
    Vec2 pixel;
    REQUIRE(view.DirectionToPixel(planar.TexelToDirection(128, 64), &pixel));
    REQUIRE(pixel.x > 0);
    REQUIRE(pixel.x < 64);
    const StatisticsPlan plan = PlanStatistics(planar, view, texels);
    REQUIRE(plan.visible);
    // 256 texels in about 1.4 pixels: LOD about 7.5.
    CHECK(plan.lod > 6);
    CHECK(plan.viewLevel >= 6);
    CHECK(plan.gradient.x0 == 0);
    CHECK(plan.gradient.x1 == texels.Width(plan.viewLevel));
    CHECK(plan.gradient.y0 == 0);
    CHECK(plan.gradient.y1 == texels.Height(plan.viewLevel));
    // Wholly in view at yaw 0 too: the extent is the whole image, not the grid rays inside it.
    const View centred = ResolveView(ViewSpec::Parse("lens=perspective,fov=90"), 256, 256, Projection::Planar);
    const InputMapping wider = InputMapping::Planar(256, 128, 30 * kDegrees, NAN, NAN);
    const StatisticsPlan whole = PlanStatistics(wider, centred, texels);
    REQUIRE(whole.visible);
    CHECK(whole.gradient.x0 == 0);
    CHECK(whole.gradient.x1 == texels.Width(whole.viewLevel));
    CHECK(whole.gradient.y0 == 0);
    CHECK(whole.gradient.y1 == texels.Height(whole.viewLevel));
}

TEST_CASE("PlanStatistics: a pole in view puts the polar rows and the whole width in the extent") {
    const MipChain mips(Constant(4096, 2048, 1.0f));
    const MipChainTexels texels(mips);
    const InputMapping sphere = InputMapping::Spherical(4096, 2048);
    for (const char* spec : {"lens=perspective,fov=90,pitch=62.3,yaw=17", "lens=perspective,fov=90,pitch=-70.1,yaw=-40"}) {
        INFO(spec);
        const View view = ResolveView(ViewSpec::Parse(spec), 512, 512, Projection::Spherical);
        const StatisticsPlan plan = PlanStatistics(sphere, view, texels);
        REQUIRE(plan.visible);
        const bool top = std::string(spec).find("pitch=-") == std::string::npos;
        if (top) CHECK(plan.gradient.y0 == 0);
        else CHECK(plan.gradient.y1 == texels.Height(plan.viewLevel));
        CHECK(plan.gradient.x1 - plan.gradient.x0 == texels.Width(plan.viewLevel));
    }
}
