// The exposure HUD (hud.h). Everything is drawn into a panel-sized scratch image first, which
// clips every mark to the panel, and then composited over the frame inside the panel only.
#include "tonemap/hud.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <string>
#include <vector>

#include "core/bitmap_font.h"
#include "core/math.h"
#include "tonemap/histogram.h"

namespace softcam::tonemap {
namespace {

using font::Rgba;

// Display-linear, premultiplied, opaque (the panel's background is the only translucent mark).
constexpr Rgba kBarColour = {0.55f, 0.55f, 0.55f, 1.0f};
constexpr Rgba kAxisColour = {0.3f, 0.3f, 0.3f, 1.0f};
constexpr Rgba kLabelColour = {0.7f, 0.7f, 0.7f, 1.0f};
constexpr Rgba kTextColour = {0.9f, 0.9f, 0.9f, 1.0f};
constexpr Rgba kModeColour = {1.0f, 0.08f, 0.05f, 1.0f};   // the paper's red brackets
constexpr Rgba kWhiteColour = {0.1f, 1.0f, 0.1f, 1.0f};    // the paper's green L_max
constexpr Rgba kLWhiteColour = {1.0f, 0.5f, 0.0f, 1.0f};   // compressive L_white

constexpr int kMinSpan = 8, kMaxSpan = 24;
constexpr double kSupportThreshold = 1.0 / (1 << 20);  // of the peak: the smoothed support

bool Finite(double v) { return v == v && v - v == 0; }

bool Positive(double v) { return Finite(v) && v > 0; }

int ClampInt(int v, int lo, int hi) { return std::min(std::max(v, lo), hi); }

// floor of a double as an int, for values already known to be moderate.
int FloorInt(double v) { return static_cast<int>(std::floor(v)); }

/// The mode's name as the HUD prints it (the font draws lower case as upper case anyway).
std::string ModeName(ToneMode mode) {
    std::string name = ToString(mode);
    for (char& c : name) c = char(std::toupper(static_cast<unsigned char>(c)));
    return name;
}

// v with `decimals` decimals (glibc's printf rounds exactly, so this is deterministic); no "-0.0".
std::string Number(double v, int decimals) {
    if (!Finite(v)) return "-";
    v = std::min(std::max(v, -9999.0), 9999.0);
    char buffer[32];
    std::snprintf(buffer, sizeof buffer, "%.*f", decimals, v);
    std::string text = buffer;
    if (text[0] == '-' && text.find_first_not_of("-0.") == std::string::npos) text.erase(0, 1);
    return text;
}

double LWhiteLog2(const ToneParameters& params, double whiteLog2) {
    return Positive(params.lWhite) ? dmath::Log2(params.lWhite) + whiteLog2 : whiteLog2;
}

bool HasHistogram(const ExposureStatistics& stats) {
    if (stats.empty) return false;
    for (double v : stats.smoothed) {
        if (Positive(v)) return true;
    }
    return false;
}

// The window of log2 luminance (hud.h, "The axis").
void ChooseAxis(const ExposureStatistics& stats, const ToneParameters& params, const HudOptions& options,
                double* axisLo, double* axisHi) {
    const double whiteLog2 = std::min(std::max(params.WhiteLog2(), -64.0), 64.0);
    double lo = whiteLog2, hi = whiteLog2;
    auto include = [&](double v) {
        if (!Finite(v)) return;
        v = std::min(std::max(v, -64.0), 64.0);
        lo = std::min(lo, v);
        hi = std::max(hi, v);
    };
    if (params.mode == ToneMode::Compressive) include(LWhiteLog2(params, whiteLog2));
    double mid = whiteLog2;
    if (HasHistogram(stats)) {
        const int n = static_cast<int>(std::min<size_t>(stats.smoothed.size(), kHistogramBins));
        double peak = 0;
        for (int b = 0; b < n; ++b) {
            if (Positive(stats.smoothed[b])) peak = std::max(peak, stats.smoothed[b]);
        }
        int first = -1, last = -1;
        for (int b = 0; b < n; ++b) {
            const double v = stats.smoothed[b];
            if (Positive(v) && v >= peak * kSupportThreshold) {
                if (first < 0) first = b;
                last = b;
            }
        }
        if (first >= 0) {
            include(BinLowerLog2(first));
            include(BinLowerLog2(last + 1));
        }
        for (const HistogramMode& mode : stats.modes) {
            include(mode.lowLog2);
            include(mode.highLog2);
        }
        if (Positive(stats.median)) mid = (dmath::Log2(stats.median) + whiteLog2) * 0.5;
    }
    mid = std::min(std::max(mid, -64.0), 64.0);
    lo = std::floor(lo - 0.5);
    hi = std::ceil(hi + 0.5);
    if (options.spanStops > 0 && Finite(options.spanStops)) {
        const double span = std::min(std::max(std::floor(options.spanStops + 0.5), 1.0), 64.0);
        lo = std::floor(mid - span * 0.5 + 0.5);
        hi = lo + span;
    } else if (hi - lo > kMaxSpan) {
        lo = std::floor(mid - kMaxSpan * 0.5 + 0.5);
        hi = lo + kMaxSpan;
    } else if (hi - lo < kMinSpan) {
        lo -= std::floor((kMinSpan - (hi - lo)) * 0.5);
        hi = lo + kMinSpan;
    }
    if (lo < kHistogramMinStop) {
        hi += kHistogramMinStop - lo;
        lo = kHistogramMinStop;
    }
    if (hi > -kHistogramMinStop) {
        lo -= hi + kHistogramMinStop;
        hi = -kHistogramMinStop;
    }
    *axisLo = lo;
    *axisHi = hi;
}

// The plot position of v in columns (not clamped): (v - lo) * width / span.
double ColumnCoordinate(const HudLayout& layout, double v) {
    return (v - layout.axisLo) * double(layout.plotX1 - layout.plotX0) / (layout.axisHi - layout.axisLo);
}

// Draws in frame coordinates into the panel's scratch image.
class PanelCanvas {
public:
    explicit PanelCanvas(const HudLayout& layout)
        : x0_(layout.panelX0), y0_(layout.panelY0),
          image_(layout.panelX1 - layout.panelX0, layout.panelY1 - layout.panelY0) {}
    void Fill(int x0, int y0, int x1, int y1, const Rgba& colour) {
        font::FillRect(image_, x0 - x0_, y0 - y0_, x1 - x0_, y1 - y0_, colour);
    }
    void Text(int x, int y, const std::string& text, const Rgba& colour) {
        font::TextStyle style;
        style.color = colour;
        font::DrawText(image_, x - x0_, y - y0_, text, style);
    }
    void CompositeOnto(ImageRGBA& frame) const {
        for (int y = 0; y < image_.Height(); ++y) {
            for (int x = 0; x < image_.Width(); ++x) {
                const float* s = image_.Pixel(x, y);
                float* d = frame.Pixel(x0_ + x, y0_ + y);
                if (s[3] == 1.0f) {
                    for (int c = 0; c < 4; ++c) d[c] = s[c];
                } else {
                    const float keep = 1.0f - s[3];
                    for (int c = 0; c < 4; ++c) d[c] = s[c] + d[c] * keep;
                }
            }
        }
    }

private:
    int x0_, y0_;
    ImageRGBA image_;
};

void DrawBars(PanelCanvas& canvas, const HudLayout& layout, const ExposureStatistics& stats) {
    const int width = layout.plotX1 - layout.plotX0;
    const int height = layout.plotY1 - layout.plotY0;
    std::vector<double> columns(static_cast<size_t>(width), 0.0);
    const int n = static_cast<int>(std::min<size_t>(stats.smoothed.size(), kHistogramBins));
    for (int b = 0; b < n; ++b) {
        const double v = stats.smoothed[b];
        if (!Positive(v)) continue;
        // Bin b covers [BinLowerLog2(b), BinLowerLog2(b + 1)): the columns it overlaps.
        const double left = ColumnCoordinate(layout, BinLowerLog2(b));
        const double right = ColumnCoordinate(layout, BinLowerLog2(b + 1));
        if (right <= 0 || left >= width) continue;
        const int c0 = std::max(FloorInt(left), 0);
        const int c1 = std::min(static_cast<int>(std::ceil(right)), width);
        for (int c = c0; c < c1; ++c) columns[c] = std::max(columns[c], v);
    }
    double peak = 0;
    for (double v : columns) peak = std::max(peak, v);
    if (!(peak > 0)) return;
    for (int c = 0; c < width; ++c) {
        const int h = ClampInt(FloorInt(columns[c] / peak * height + 0.5), 0, height);
        if (h > 0) canvas.Fill(layout.plotX0 + c, layout.plotY1 - h, layout.plotX0 + c + 1, layout.plotY1, kBarColour);
    }
}

void DrawBrackets(PanelCanvas& canvas, const HudLayout& layout, const ExposureStatistics& stats) {
    const int line = layout.bracketY0 + 3;
    for (const HistogramMode& mode : stats.modes) {
        if (!Finite(mode.lowLog2) || !Finite(mode.highLog2) || mode.highLog2 < mode.lowLog2) continue;
        if (mode.highLog2 <= layout.axisLo || mode.lowLog2 >= layout.axisHi) continue;
        int a = layout.Column(mode.lowLog2), b = layout.Column(mode.highLog2);
        if (b - a >= 2) ++a, --b;  // inset, so neighbours sharing a boundary stay apart
        canvas.Fill(a, line, b + 1, line + 1, kModeColour);
        if (mode.lowLog2 >= layout.axisLo) canvas.Fill(a, layout.bracketY0, a + 1, line, kModeColour);
        if (mode.highLog2 < layout.axisHi) canvas.Fill(b, layout.bracketY0, b + 1, line, kModeColour);
    }
}

void DrawAxis(PanelCanvas& canvas, const HudLayout& layout) {
    canvas.Fill(layout.plotX0, layout.plotY1, layout.plotX1, layout.plotY1 + 1, kAxisColour);
    if (!layout.full) return;
    const int first = static_cast<int>(std::ceil(layout.axisLo));
    const int last = FloorInt(layout.axisHi);
    for (int k = first; k <= last; ++k) {
        const int x = layout.Column(k);
        const bool labelled = k % layout.labelStep == 0;
        canvas.Fill(x, layout.tickY0, x + 1, layout.tickY0 + (labelled ? 4 : 2), kAxisColour);
        if (!labelled) continue;
        const std::string text = std::to_string(k);
        const int w = font::MeasureText(text, 1).width;
        const int tx = x - w / 2;
        if (tx < layout.panelX0 + 1 || tx + w > layout.panelX1 - 1) continue;
        canvas.Text(tx, layout.labelY, text, kLabelColour);
    }
}

void DrawMarker(PanelCanvas& canvas, const HudLayout& layout, double log2Luminance, const Rgba& colour,
                bool dashed) {
    const int x = layout.Column(log2Luminance);
    for (int y = layout.plotY0; y <= layout.plotY1; ++y) {
        if (!dashed || (y - layout.plotY0) % 4 < 2) canvas.Fill(x, y, x + 1, y + 1, colour);
    }
    if (!dashed && layout.plotY1 - layout.plotY0 >= 4) {
        // The bar across the top, kept inside the plot.
        const int a = std::max(x - 2, layout.plotX0), b = std::min(x + 3, layout.plotX1);
        canvas.Fill(a, layout.plotY0, b, layout.plotY0 + 2, colour);
    }
}

}  // namespace

int HudLayout::Column(double log2Luminance) const {
    if (plotX1 <= plotX0) return plotX0;
    const double t = ColumnCoordinate(*this, log2Luminance);
    if (!(t >= 0)) return plotX0;  // NaN too
    if (t >= double(plotX1 - plotX0 - 1)) return plotX1 - 1;
    return plotX0 + FloorInt(t);
}

HudLayout LayoutHud(int frameWidth, int frameHeight, const ExposureStatistics& stats,
                    const ToneParameters& params, const HudOptions& options) {
    HudLayout layout;
    const int w = ClampInt(options.width, 0, std::max(frameWidth, 0));
    const int h = ClampInt(options.height, 0, std::max(frameHeight, 0));
    if (w == 0 || h == 0) return layout;
    const int ox = std::max(options.x, 0), oy = std::max(options.y, 0);
    const bool left = options.corner == HudCorner::TopLeft || options.corner == HudCorner::BottomLeft;
    const bool top = options.corner == HudCorner::TopLeft || options.corner == HudCorner::TopRight;
    // In int64 arithmetic: huge offsets must not overflow before the clamp.
    const int64_t x = left ? int64_t{ox} : int64_t{frameWidth} - w - ox;
    const int64_t y = top ? int64_t{oy} : int64_t{frameHeight} - h - oy;
    layout.panelX0 = static_cast<int>(std::clamp<int64_t>(x, 0, frameWidth - w));
    layout.panelY0 = static_cast<int>(std::clamp<int64_t>(y, 0, frameHeight - h));
    layout.panelX1 = layout.panelX0 + w;
    layout.panelY1 = layout.panelY0 + h;

    layout.full = w >= 64 && h >= 64;
    if (layout.full) {
        layout.textY = layout.panelY0 + 4;
        layout.plotY0 = layout.textY + font::kLineAdvance + font::kGlyphHeight + 4;
        layout.labelY = layout.panelY1 - 3 - font::kGlyphHeight;
        layout.tickY0 = layout.labelY - 5;
        layout.bracketY0 = layout.tickY0 - 5;
        layout.plotY1 = layout.bracketY0 - 2;
        layout.brackets = true;
        layout.plotX0 = layout.panelX0 + 6;
        layout.plotX1 = layout.panelX1 - 6;
    } else {
        layout.plotY0 = layout.panelY0 + 1;
        layout.brackets = h >= 12;
        layout.bracketY0 = layout.panelY1 - 5;
        layout.plotY1 = layout.brackets ? layout.bracketY0 - 2 : layout.panelY1 - 2;
        layout.plotX0 = layout.panelX0 + 1;
        layout.plotX1 = layout.panelX1 - 1;
    }
    ChooseAxis(stats, params, options, &layout.axisLo, &layout.axisHi);
    const int plotWidth = std::max(layout.plotX1 - layout.plotX0, 0);
    const double span = layout.axisHi - layout.axisLo;
    // Labels are at most 3 characters (17 pixels): leave 24 pixels from one to the next.
    while (layout.labelStep < 16 && layout.labelStep * plotWidth < 24 * span) layout.labelStep *= 2;
    return layout;
}

void DrawHud(ImageRGBA& frame, const ExposureStatistics& stats, const ToneParameters& params,
             const HudOptions& options) {
    const HudLayout layout = LayoutHud(frame.Width(), frame.Height(), stats, params, options);
    if (!layout.HasPanel()) return;
    PanelCanvas canvas(layout);
    const float opacity = options.opacity >= 0 ? std::min(options.opacity, 1.0f) : 0.0f;  // NaN -> 0
    canvas.Fill(layout.panelX0, layout.panelY0, layout.panelX1, layout.panelY1, {0.0f, 0.0f, 0.0f, opacity});

    const bool data = HasHistogram(stats);
    const double whiteLog2 = params.WhiteLog2();
    const bool compressive = params.mode == ToneMode::Compressive;
    if (layout.HasPlot()) {
        if (data) DrawBars(canvas, layout, stats);
        DrawAxis(canvas, layout);
        if (data && layout.brackets) DrawBrackets(canvas, layout, stats);
        if (compressive) DrawMarker(canvas, layout, LWhiteLog2(params, whiteLog2), kLWhiteColour, true);
        DrawMarker(canvas, layout, whiteLog2, kWhiteColour, false);
        if (!data && layout.full) {
            const std::string label = "NO DATA";
            const font::TextSize size = font::MeasureText(label, 1);
            // In the left half, clear of the L_max marker (near the middle), when there is room.
            const int pw = layout.plotX1 - layout.plotX0;
            const int x = pw >= 3 * size.width ? (pw / 2 - size.width) / 2 : (pw - size.width) / 2;
            canvas.Text(layout.plotX0 + x, layout.plotY0 + (layout.plotY1 - layout.plotY0 - size.height) / 2, label,
                        kTextColour);
        }
    }
    if (layout.full) {
        std::string line1 = ModeName(params.mode);
        if (params.locked) line1 += " LOCKED";
        line1 += "   EXPOSURE " + Number(dmath::Log2(Positive(params.finalScale) ? params.finalScale : 1.0), 2) +
                 " EV   LMAX " + Number(whiteLog2, 2);
        std::string line2;
        if (data) {
            line2 = Positive(stats.median) ? "MEDIAN " + Number(dmath::Log2(stats.median), 1) : "MEDIAN -";
            if (Positive(stats.rangeMin) && Positive(stats.rangeMax)) {
                line2 += "   RANGE " + Number(dmath::Log2(stats.rangeMax) - dmath::Log2(stats.rangeMin), 1) + " STOPS";
            }
        }
        if (compressive) {
            if (!line2.empty()) line2 += "   ";
            line2 += "C " + Number(params.contrast, 2) + "   LWHITE " + Number(LWhiteLog2(params, whiteLog2), 1);
        }
        const int x = layout.panelX0 + 6;
        canvas.Text(x, layout.textY, line1, kTextColour);
        canvas.Text(x, layout.textY + font::kLineAdvance, line2, kLabelColour);
    }
    canvas.CompositeOnto(frame);
}

}  // namespace softcam::tonemap
