// The exposure HUD (paper §3.3, Figure 9; ALGORITHMS §4.6): the frame's smoothed view histogram
// with its modes under red brackets and L_max, the luminance mapped to display white, as a green
// marker. `--hud` burns it into the output; the viewer shows it over the frame.
//
// Drawn on the tone stage's output (display-linear, 1.0 = display white, premultiplied, still in
// the scene's primaries), before the display transform: call ApplyTone, then DrawHud, then
// EncodeForDisplay with exposureScale 1. The colours are therefore display-linear values in the
// working primaries: neutral greys stay neutral, the red, green and orange are saturated enough to
// read as such on any display the transform clips to.
//
// What the panel shows, top to bottom:
//  - two text lines: the mode ("FIXED", "AUTO", "COMPRESSIVE", plus "LOCKED"), the exposure
//    EV = log2 finalScale and L_max as log2 luminance; then from the statistics the median (log2),
//    the context range in stops (log2 rangeMax/rangeMin) and, in compressive mode, the contrast c
//    and L_white (log2, scene units);
//  - the smoothed histogram (ExposureStatistics::smoothed) as grey bars over log2 luminance,
//    normalised to the highest column in the window, on a grey baseline;
//  - a red bracket under the bars for each mode, from lowLog2 to highLog2 (inset by one pixel at
//    each end so that neighbouring modes, which share a boundary, stay apart), with end ticks;
//  - tick marks every stop (taller on the labelled ones) and labels in EV (log2 luminance),
//    every 1, 2, 4, 8 or 16 stops, whichever is the first to leave room between them.
// A green vertical marker with a bar across its top stands at L_max (log2 1/finalScale, what
// ToneParameters::WhiteLog2 returns); in compressive mode a dashed orange marker stands at L_white
// in scene units (log2 lWhite + L_max). Empty statistics (stats.empty, or no smoothed histogram)
// draw the panel, the axis, the L_max marker (near the middle) and "NO DATA", centred vertically
// and centred in the left half of the plot when the plot is at least three labels wide (else in
// the whole plot).
//
// The axis: the window covers the support of the smoothed histogram (bins above 2^-20 of its
// peak), the modes and L_max (and L_white), with half a stop to spare, widened to whole stops;
// windows under 8 stops grow to 8 about their middle, windows over 24 stops shrink to 24 about
// the midpoint m between the median and L_max (from floor(m - 12 + 0.5): both stay in view when
// they are at most 22 stops apart); the window is then moved inside [-32, 32].
// HudOptions::spanStops > 0 fixes the span s instead (rounded to whole stops, 1..64), from
// floor(m - s / 2 + 0.5). Empty statistics: m is L_max. Column c of the plot covers
// [axisLo + c * span / plotWidth, axisLo + (c + 1) * span / plotWidth); a bar is the largest
// smoothed bin that overlaps its column.
//
// Everything is integer and double arithmetic (+ - * /, floor) and dmath::Log2: the same frame
// and statistics give the same bits on every machine. Nothing outside the panel is written; the
// panel is clamped to the frame (a 1x1 frame gets a 1x1 panel), and parts that do not fit are
// left out: below 64x64 pixels there is no text, no ticks and no labels, below 12 pixels high
// no brackets either.
#pragma once

#include "core/image.h"
#include "tonemap/exposure.h"
#include "tonemap/statistics.h"

namespace softcam::tonemap {

/// Which corner of the frame HudOptions::x and y measure from.
enum class HudCorner { TopLeft, TopRight, BottomLeft, BottomRight };

struct HudOptions {
    /// The panel's offset in pixels from `corner` (to the inside of the frame). The paper's
    /// figure puts it at the bottom left.
    int x = 16, y = 16;
    HudCorner corner = HudCorner::TopLeft;
    /// Panel size in pixels; clamped to the frame, and then the panel is moved inside it.
    int width = 384, height = 128;
    /// The panel's black background is composited "over" the frame with this alpha (0..1).
    float opacity = 0.75f;
    /// The x axis span in stops; 0 picks it from the data (see the header comment).
    double spanStops = 0;
};

/// Where everything goes, in frame pixels; rectangles are half-open [x0, x1) x [y0, y1). Exposed
/// so that tests and the viewer (hit testing, a tooltip) agree with what DrawHud draws.
struct HudLayout {
    int panelX0 = 0, panelY0 = 0, panelX1 = 0, panelY1 = 0;
    int plotX0 = 0, plotY0 = 0, plotX1 = 0, plotY1 = 0;  ///< the bars; the baseline is row plotY1
    bool full = false;    ///< the panel has room for the text lines, the ticks and the labels
    bool brackets = false;  ///< the panel has room for the mode brackets
    int textY = 0;        ///< top row of the first of the two text lines (full layouts)
    int bracketY0 = 0;    ///< the mode brackets: end ticks from bracketY0, the line at bracketY0 + 3
    int tickY0 = 0;       ///< ticks: 2 rows from tickY0, 4 on labelled stops (full layouts)
    int labelY = 0;       ///< top row of the EV labels (full layouts)
    double axisLo = 0, axisHi = 0;  ///< log2 luminance at plotX0 and at plotX1
    int labelStep = 1;    ///< stops between labels

    bool HasPanel() const { return panelX1 > panelX0 && panelY1 > panelY0; }
    bool HasPlot() const { return plotX1 > plotX0 && plotY1 > plotY0; }
    /// The plot column of a log2 luminance, clamped into [plotX0, plotX1 - 1]:
    /// plotX0 + floor((v - axisLo) * plotWidth / (axisHi - axisLo)).
    int Column(double log2Luminance) const;
};

/// The layout DrawHud uses for a frame of this size.
HudLayout LayoutHud(int frameWidth, int frameHeight, const ExposureStatistics& stats,
                    const ToneParameters& params, const HudOptions& options = {});

/// Draws the HUD on a display-linear frame (see the header comment). Writes only inside the
/// panel; drawn marks are opaque (alpha 1), the background keeps the frame's pixels times
/// (1 - opacity). Single-threaded; the panel is small.
void DrawHud(ImageRGBA& frame, const ExposureStatistics& stats, const ToneParameters& params,
             const HudOptions& options = {});

}  // namespace softcam::tonemap
