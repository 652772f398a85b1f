#include <doctest/doctest.h>

#include <cmath>
#include <cstdlib>
#include <cstring>
#include <string>

#include "core/bitmap_font.h"
#include "tonemap/hud.h"

using namespace softcam;
using namespace softcam::tonemap;

namespace {

// A frame whose every pixel is different, so "untouched" can be checked bit for bit.
ImageRGBA Pattern(int w, int h) {
    ImageRGBA image(w, h);
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            float* p = image.Pixel(x, y);
            p[0] = 0.001f * float(x % 97), p[1] = 0.002f * float(y % 89), p[2] = 0.3f, p[3] = 1.0f;
        }
    return image;
}

bool SameBits(const float* a, const float* b) { return std::memcmp(a, b, 4 * sizeof(float)) == 0; }

bool IsGreen(const float* p) { return p[1] == 1.0f && p[0] < 0.5f && p[2] < 0.5f && p[3] == 1.0f; }
bool IsRed(const float* p) { return p[0] == 1.0f && p[1] < 0.5f && p[2] < 0.5f && p[3] == 1.0f; }
bool IsOrange(const float* p) { return p[0] == 1.0f && p[1] == 0.5f && p[2] == 0.0f && p[3] == 1.0f; }
// The histogram bars: opaque neutral mid grey.
bool IsBar(const float* p) { return p[0] == 0.55f && p[1] == 0.55f && p[2] == 0.55f && p[3] == 1.0f; }

// Two triangular modes: A centred on log2 -4 (bin 448, half-width 24 bins, the taller), B on
// log2 +1 (bin 528, half-width 16 bins), zero between them; boundaries as AnalyseHistograms
// would put them (the ends of the support and the minimum between).
ExposureStatistics TwoModes() {
    ExposureStatistics stats;
    stats.empty = false;
    stats.smoothed.assign(kHistogramBins, 0.0);
    for (int b = 0; b < kHistogramBins; ++b) {
        const int da = std::abs(b - 448), db = std::abs(b - 528);
        if (da < 24) stats.smoothed[b] += 0.03 * (24 - da) / 24.0;
        if (db < 16) stats.smoothed[b] += 0.02 * (16 - db) / 16.0;
    }
    HistogramMode a;
    a.lowBin = 424, a.highBin = 472;
    a.lowLog2 = BinCentreLog2(424), a.highLog2 = BinCentreLog2(472);
    a.mass = 0.7;
    HistogramMode b;
    b.lowBin = 512, b.highBin = 544;
    b.lowLog2 = BinCentreLog2(512), b.highLog2 = BinCentreLog2(544);
    b.mass = 0.3;
    stats.modes = {a, b};
    stats.median = 1.0 / 11.3137084989847604;  // 2^-3.5
    stats.rangeMin = 1.0 / 128, stats.rangeMax = 4;
    return stats;
}

ToneParameters AutoParams() {
    ToneParameters params;
    params.mode = ToneMode::Auto;
    params.finalScale = 0.25;  // L_max = 2^2, the top of mode B
    params.metered = true;
    return params;
}

// The pixels of `text` drawn at (x, y) are exactly those of `frame` in grey `level` (alpha 1),
// inside the rectangle [x0, x1) x [y0, y1).
void CheckText(const ImageRGBA& frame, int x, int y, const std::string& text, float level, int x0, int y0, int x1,
               int y1) {
    CAPTURE(text);
    ImageRGBA reference(frame.Width(), frame.Height());
    font::DrawText(reference, x, y, text, {});
    int set = 0, mismatched = 0;
    for (int py = y0; py < y1; ++py)
        for (int px = x0; px < x1; ++px) {
            const float* p = frame.Pixel(px, py);
            const bool drawn = p[3] == 1.0f && p[0] == level && p[1] == level && p[2] == level;
            const bool expected = reference.Pixel(px, py)[3] == 1.0f;
            mismatched += drawn != expected;
            set += expected;
        }
    CHECK(mismatched == 0);
    CHECK(set > 8 * int(text.size()));  // something was drawn
}

}  // namespace

TEST_CASE("LayoutHud: the panel, the plot and the axis around two modes and L_max") {
    const ExposureStatistics stats = TwoModes();
    const ToneParameters params = AutoParams();
    CHECK(params.WhiteLog2() == 2.0);
    const HudLayout layout = LayoutHud(480, 200, stats, params);
    CHECK(layout.panelX0 == 16);
    CHECK(layout.panelY0 == 16);
    CHECK(layout.panelX1 == 400);
    CHECK(layout.panelY1 == 144);
    CHECK(layout.full);
    CHECK(layout.brackets);
    CHECK(layout.plotX0 == 22);
    CHECK(layout.plotX1 == 394);
    CHECK(layout.plotY0 == 40);
    CHECK(layout.plotY1 == 122);
    // Support [-5.4375, 2.0), modes [-5.46875, 2.03125], L_max 2: half a stop to spare, whole stops.
    CHECK(layout.axisLo == -6.0);
    CHECK(layout.axisHi == 3.0);
    // 372 columns over 9 stops: L_max at 8 stops * 372 / 9 = 330.67.
    CHECK(layout.Column(2.0) == 22 + 330);
    CHECK(layout.Column(-6.0) == 22);
    CHECK(layout.Column(-100.0) == 22);
    CHECK(layout.Column(3.0) == 393);
    CHECK(layout.labelStep == 1);  // 41 pixels per stop

    HudOptions corner;
    corner.corner = HudCorner::BottomLeft;
    const HudLayout bottom = LayoutHud(480, 200, stats, params, corner);
    CHECK(bottom.panelX0 == 16);
    CHECK(bottom.panelY1 == 200 - 16);
    corner.corner = HudCorner::TopRight;
    CHECK(LayoutHud(480, 200, stats, params, corner).panelX1 == 480 - 16);

    // A very dark exposure: the window is capped at 24 stops about the median and L_max.
    ToneParameters dark = params;
    dark.finalScale = 1.0 / (1 << 18);  // L_max 2^18: [-6, 19] is 25 stops
    const HudLayout wide = LayoutHud(480, 200, stats, dark);
    CHECK(wide.axisHi - wide.axisLo == 24.0);
    CHECK(wide.axisLo == -5.0);  // floor((-3.5 + 18) / 2 - 12 + 0.5)
    CHECK(wide.Column(18.0) < wide.plotX1 - 1);
    CHECK(wide.Column(-3.5) > wide.plotX0);
    // A fixed span.
    HudOptions fixed;
    fixed.spanStops = 16;
    const HudLayout sixteen = LayoutHud(480, 200, stats, params, fixed);
    CHECK(sixteen.axisHi - sixteen.axisLo == 16.0);
    CHECK(sixteen.axisLo == -9.0);  // floor((-3.5 + 2) / 2 - 8 + 0.5)
}

TEST_CASE("DrawHud puts the L_max marker, the bars and the mode brackets where the axis says") {
    const ExposureStatistics stats = TwoModes();
    const ToneParameters params = AutoParams();
    const ImageRGBA original = Pattern(480, 200);
    ImageRGBA frame = original.Clone();
    DrawHud(frame, stats, params);
    const HudLayout l = LayoutHud(480, 200, stats, params);

    // The L_max marker: green from plotY0 down to the baseline in its column, and only there
    // below the bar across its top.
    const int marker = l.Column(2.0);
    REQUIRE(marker == 352);
    for (int y = l.plotY0; y <= l.plotY1; ++y) CHECK(IsGreen(frame.Pixel(marker, y)));
    CHECK(IsGreen(frame.Pixel(marker - 2, l.plotY0)));
    CHECK(IsGreen(frame.Pixel(marker + 2, l.plotY0 + 1)));
    CHECK_FALSE(IsGreen(frame.Pixel(marker - 3, l.plotY0)));
    for (int x = l.panelX0; x < l.panelX1; ++x) {
        for (int y = l.plotY0 + 2; y < l.panelY1; ++y) {
            if (x != marker) CHECK_FALSE(IsGreen(frame.Pixel(x, y)));
        }
    }

    // Bars only inside the plot; the tallest (mode A's peak, bin 448 at log2 -4 + 1/32) is the
    // full plot height; nothing between the modes or beyond the support.
    int barPixels = 0;
    for (int y = 0; y < 200; ++y) {
        for (int x = 0; x < 480; ++x) {
            if (!IsBar(frame.Pixel(x, y))) continue;
            ++barPixels;
            CHECK(x >= l.plotX0);
            CHECK(x < l.plotX1);
            CHECK(y >= l.plotY0);
            CHECK(y < l.plotY1);
        }
    }
    CHECK(barPixels > 500);
    const int peakA = l.Column(BinCentreLog2(448));
    for (int y = l.plotY0 + 2; y < l.plotY1; ++y) CHECK(IsBar(frame.Pixel(peakA, y)));
    // Mode B's peak is 2/3 as tall: 55 of 82 rows.
    const int peakB = l.Column(BinCentreLog2(528));
    CHECK(IsBar(frame.Pixel(peakB, l.plotY1 - 55)));
    CHECK_FALSE(IsBar(frame.Pixel(peakB, l.plotY1 - 56)));
    for (double v : {-1.0, -6.0 + 0.1, 2.5}) CHECK_FALSE(IsBar(frame.Pixel(l.Column(v), l.plotY1 - 1)));

    // The brackets: a red line on row bracketY0 + 3 from one column inside each boundary to one
    // column inside the other, end ticks above it, and a gap between the modes.
    const int line = l.bracketY0 + 3;
    for (const HistogramMode& mode : stats.modes) {
        const int a = l.Column(mode.lowLog2) + 1, b = l.Column(mode.highLog2) - 1;
        for (int x = a; x <= b; ++x) CHECK(IsRed(frame.Pixel(x, line)));
        CHECK_FALSE(IsRed(frame.Pixel(a - 1, line)));
        CHECK_FALSE(IsRed(frame.Pixel(b + 1, line)));
        for (int y = l.bracketY0; y < line; ++y) {
            CHECK(IsRed(frame.Pixel(a, y)));
            CHECK(IsRed(frame.Pixel(b, y)));
            CHECK_FALSE(IsRed(frame.Pixel(a + 1, y)));
        }
    }
    CHECK_FALSE(IsRed(frame.Pixel(l.Column(-1.0), line)));
    CHECK_FALSE(IsRed(frame.Pixel(l.Column(-5.9), line)));

    // The text lines, and the EV labels every stop under the ticks.
    CHECK(l.textY == 20);
    CheckText(frame, 22, 20, "AUTO   EXPOSURE -2.00 EV   LMAX 2.00", 0.9f, l.panelX0, 20, l.panelX1, 27);
    CheckText(frame, 22, 29, "MEDIAN -3.5   RANGE 9.0 STOPS", 0.7f, l.panelX0, 29, l.panelX1, 36);
    const int minus4 = l.Column(-4.0);
    CheckText(frame, minus4 - 5, l.labelY, "-4", 0.7f, minus4 - 8, l.labelY, minus4 + 8, l.labelY + 7);
    const int plus2 = l.Column(2.0);
    CheckText(frame, plus2 - 2, l.labelY, "2", 0.7f, plus2 - 8, l.labelY, plus2 + 8, l.labelY + 7);
    for (int y = l.tickY0; y < l.tickY0 + 4; ++y) {
        CHECK(frame.Pixel(minus4, y)[0] == 0.3f);
        CHECK(frame.Pixel(minus4 + 1, y)[0] != 0.3f);
    }
}

TEST_CASE("DrawHud leaves every pixel outside the panel untouched and darkens the background by the opacity") {
    const ExposureStatistics stats = TwoModes();
    ToneParameters params = AutoParams();
    params.mode = ToneMode::Compressive;  // the longest text
    params.locked = true;
    params.contrast = 1.25;
    params.lWhite = 8;
    struct Case {
        int x, y, width, height;
        HudCorner corner;
    };
    // Full and compact panels, panels bigger than the frame and offsets past its edges: text that
    // does not fit must be clipped to the panel, not to the frame.
    for (const Case& c : {Case{16, 16, 384, 128, HudCorner::TopLeft}, Case{5, 7, 64, 64, HudCorner::BottomRight},
                          Case{30, 3, 40, 30, HudCorner::TopRight}, Case{2, 2, 70, 11, HudCorner::BottomLeft},
                          Case{1000, -5, 100, 100, HudCorner::TopLeft}, Case{0, 0, 5000, 5000, HudCorner::TopLeft}}) {
        CAPTURE(c.x);
        CAPTURE(c.width);
        HudOptions options;
        options.x = c.x, options.y = c.y, options.width = c.width, options.height = c.height;
        options.corner = c.corner;
        const ImageRGBA original = Pattern(200, 150);
        ImageRGBA frame = original.Clone();
        DrawHud(frame, stats, params, options);
        const HudLayout l = LayoutHud(200, 150, stats, params, options);
        REQUIRE(l.HasPanel());
        CHECK(l.panelX0 >= 0);
        CHECK(l.panelY0 >= 0);
        CHECK(l.panelX1 <= 200);
        CHECK(l.panelY1 <= 150);
        CHECK(l.panelX1 - l.panelX0 == std::min(c.width, 200));
        CHECK(l.panelY1 - l.panelY0 == std::min(c.height, 150));
        int changed = 0, outside = 0;
        for (int y = 0; y < 150; ++y) {
            for (int x = 0; x < 200; ++x) {
                const bool inside = x >= l.panelX0 && x < l.panelX1 && y >= l.panelY0 && y < l.panelY1;
                const bool same = SameBits(frame.Pixel(x, y), original.Pixel(x, y));
                if (!inside && !same) ++outside;
                if (inside && !same) ++changed;
            }
        }
        CHECK(outside == 0);
        CHECK(changed == (l.panelX1 - l.panelX0) * (l.panelY1 - l.panelY0));
    }
    // The panel's corner pixel is background: 0 + frame * (1 - 0.75).
    const ImageRGBA original = Pattern(480, 200);
    ImageRGBA frame = original.Clone();
    DrawHud(frame, stats, params);
    for (int ch = 0; ch < 3; ++ch) CHECK(frame.Pixel(16, 16)[ch] == original.Pixel(16, 16)[ch] * 0.25f);
    CHECK(frame.Pixel(16, 16)[3] == 0.75f + original.Pixel(16, 16)[3] * 0.25f);
    CHECK(frame.Pixel(16, 16)[2] == 0.3f * 0.25f);
    HudOptions clear;
    clear.opacity = 0;
    ImageRGBA see = original.Clone();
    DrawHud(see, stats, params, clear);
    CHECK(SameBits(see.Pixel(16, 16), original.Pixel(16, 16)));
}

TEST_CASE("DrawHud marks L_white in compressive mode, in scene units") {
    const ExposureStatistics stats = TwoModes();
    ToneParameters params = AutoParams();
    params.mode = ToneMode::Compressive;
    params.finalScale = 1;   // L_max 2^0
    params.lWhite = 4;       // L_white 2^2 in scene units
    ImageRGBA frame = Pattern(480, 200);
    DrawHud(frame, stats, params);
    const HudLayout l = LayoutHud(480, 200, stats, params);
    CHECK(l.axisLo == -6.0);
    CHECK(l.axisHi == 3.0);
    const int white = l.Column(0.0), lWhite = l.Column(2.0);
    CHECK(white == 22 + 248);  // 6 * 372 / 9
    CHECK(lWhite == 352);
    CHECK(IsGreen(frame.Pixel(white, l.plotY0 + 40)));
    // Dashed: two rows on, two off.
    CHECK(IsOrange(frame.Pixel(lWhite, l.plotY0 + 40)));
    CHECK(IsOrange(frame.Pixel(lWhite, l.plotY0 + 41)));
    CHECK_FALSE(IsOrange(frame.Pixel(lWhite, l.plotY0 + 42)));
    CHECK_FALSE(IsOrange(frame.Pixel(lWhite, l.plotY0 + 43)));
    CHECK_FALSE(IsOrange(frame.Pixel(lWhite + 1, l.plotY0 + 40)));
    // Not in auto mode.
    ImageRGBA linear = Pattern(480, 200);
    params.mode = ToneMode::Auto;
    DrawHud(linear, stats, params);
    for (int y = 0; y < 200; ++y)
        for (int x = 0; x < 480; ++x) CHECK_FALSE(IsOrange(linear.Pixel(x, y)));
}

TEST_CASE("DrawHud on 1x1 and 10x10 frames stays in bounds") {
    const ExposureStatistics stats = TwoModes();
    const ToneParameters params = AutoParams();
    for (int size : {1, 2, 10}) {
        CAPTURE(size);
        ImageRGBA frame = Pattern(size, size);
        DrawHud(frame, stats, params);
        const HudLayout l = LayoutHud(size, size, stats, params);
        CHECK(l.panelX0 == 0);
        CHECK(l.panelY0 == 0);
        CHECK(l.panelX1 == size);
        CHECK(l.panelY1 == size);
        CHECK_FALSE(l.full);
        CHECK(frame.Pixel(0, 0)[3] == 1.0f);
        CHECK(l.Column(2.0) >= l.plotX0);
    }
    const HudLayout ten = LayoutHud(10, 10, stats, params);
    CHECK(ten.HasPlot());
    CHECK_FALSE(ten.brackets);
    ImageRGBA frame = Pattern(10, 10);
    DrawHud(frame, stats, params);
    CHECK(IsGreen(frame.Pixel(ten.Column(2.0), ten.plotY1)));
    ImageRGBA empty;
    DrawHud(empty, stats, params);  // nothing to draw on
    ImageRGBA one = Pattern(1, 1);
    HudOptions none;
    none.width = 0;
    DrawHud(one, stats, params, none);
    CHECK(one.Pixel(0, 0)[2] == 0.3f);
}

TEST_CASE("DrawHud gives the same bits twice") {
    const ExposureStatistics stats = TwoModes();
    ToneParameters params = AutoParams();
    params.mode = ToneMode::Compressive;
    params.lWhite = 3;
    const ImageRGBA original = Pattern(480, 200);
    ImageRGBA a = original.Clone(), b = original.Clone();
    DrawHud(a, stats, params);
    DrawHud(b, stats, params);
    CHECK(std::memcmp(a.Data(), b.Data(), a.PixelCount() * 4 * sizeof(float)) == 0);
    CHECK(std::memcmp(a.Data(), original.Data(), a.PixelCount() * 4 * sizeof(float)) != 0);
}

TEST_CASE("DrawHud with empty statistics draws NO DATA and the L_max marker only") {
    ExposureStatistics stats;  // empty
    ToneParameters params = AutoParams();
    params.finalScale = 1;  // L_max 2^0
    ImageRGBA frame(480, 200);
    DrawHud(frame, stats, params);
    const HudLayout l = LayoutHud(480, 200, stats, params);
    CHECK(l.axisLo == -4.0);  // [-1, 1] widened to 8 stops
    CHECK(l.axisHi == 4.0);
    const int marker = l.Column(0.0);
    CHECK(marker == 22 + 186);
    for (int y = l.plotY0; y <= l.plotY1; ++y) CHECK(IsGreen(frame.Pixel(marker, y)));
    for (int y = 0; y < 200; ++y)
        for (int x = 0; x < 480; ++x) {
            CHECK_FALSE(IsBar(frame.Pixel(x, y)));
            CHECK_FALSE(IsRed(frame.Pixel(x, y)));
        }
    // "NO DATA" in the left half of the plot, vertically centred: exactly the font's pixels.
    const font::TextSize size = font::MeasureText("NO DATA", 1);
    const int pw = l.plotX1 - l.plotX0, ph = l.plotY1 - l.plotY0;
    const int tx = l.plotX0 + (pw / 2 - size.width) / 2, ty = l.plotY0 + (ph - size.height) / 2;
    CHECK(tx + size.width < marker);
    CheckText(frame, tx, ty, "NO DATA", 0.9f, l.plotX0, l.plotY0, marker, l.plotY1);
    CheckText(frame, 22, 20, "AUTO   EXPOSURE 0.00 EV   LMAX 0.00", 0.9f, l.panelX0, 20, l.panelX1, 27);
    // The same with data present but stats.empty set: the flag wins.
    ExposureStatistics flagged = TwoModes();
    flagged.empty = true;
    ImageRGBA again(480, 200);
    DrawHud(again, flagged, params);
    CHECK(std::memcmp(again.Data(), frame.Data(), frame.PixelCount() * 4 * sizeof(float)) == 0);
}
