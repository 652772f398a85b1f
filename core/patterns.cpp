#include "core/patterns.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <sstream>
#include <string>

#include "core/error.h"
#include "core/math.h"

namespace softcam::patterns {

namespace {

void RequireSize(const char* pattern, int width, int height) {
    if (width < 1 || height < 1) {
        throw UsageError(std::string(pattern) + " size " + std::to_string(width) + "x" +
                         std::to_string(height) + " must be at least 1x1");
    }
}

void SetPixel(ImageRGBA& image, int x, int y, const font::Rgba& c) {
    float* p = image.Pixel(x, y);
    for (int i = 0; i < 4; ++i) p[i] = c[i];
}

// Line classes in increasing priority: where lines cross, the higher class wins.
enum LineClass : int { kNoLine = 0, kThin, kThick, kEquator, kMeridian, kSeam };

// True when texel `index` (centre index + 0.5) lies within half of `lineWidth` of a line at
// `degreesFromStart` degrees from the axis start, on an axis of `size` texels spanning
// `spanDegrees`. The line's position is degreesFromStart * size / spanDegrees texels; everything
// is scaled by 2 * spanDegrees so that the test is exact integer arithmetic:
//     position - w/2 <= index + 0.5 < position + w/2.
bool OnLine(int64_t index, int64_t degreesFromStart, int64_t size, int64_t spanDegrees,
            int64_t lineWidth) {
    const int64_t centre = spanDegrees * (2 * index + 1);
    const int64_t position = 2 * degreesFromStart * size;
    return position - spanDegrees * lineWidth <= centre && centre < position + spanDegrees * lineWidth;
}

// Per-column (longitude) and per-row (latitude) line classes of a grid.
std::vector<int> ColumnClasses(int width, const GridMetrics& m) {
    std::vector<int> classes(static_cast<size_t>(width), kNoLine);
    for (int lon = -180; lon <= 180; lon += 10) {
        int cls = lon % 30 == 0 ? kThick : kThin;
        int lineWidth = lon % 30 == 0 ? m.thickLine : m.thinLine;
        if (lon == 0) {
            cls = kMeridian;
            lineWidth = m.specialLine;
        } else if (lon == -180 || lon == 180) {
            cls = kSeam;
            lineWidth = m.specialLine;
        }
        for (int u = 0; u < width; ++u) {
            if (OnLine(u, lon + 180, width, 360, lineWidth)) {
                classes[static_cast<size_t>(u)] = std::max(classes[static_cast<size_t>(u)], cls);
            }
        }
    }
    return classes;
}

std::vector<int> RowClasses(int height, const GridMetrics& m) {
    std::vector<int> classes(static_cast<size_t>(height), kNoLine);
    // The poles are points, not lines: only -80 .. 80.
    for (int lat = -80; lat <= 80; lat += 10) {
        int cls = lat % 30 == 0 ? kThick : kThin;
        int lineWidth = lat % 30 == 0 ? m.thickLine : m.thinLine;
        if (lat == 0) {
            cls = kEquator;
            lineWidth = m.specialLine;
        }
        for (int v = 0; v < height; ++v) {
            if (OnLine(v, 90 - lat, height, 180, lineWidth)) {
                classes[static_cast<size_t>(v)] = std::max(classes[static_cast<size_t>(v)], cls);
            }
        }
    }
    return classes;
}

// First and one-past-last texel of the line at `degreesFromStart` (empty range: first == last).
struct Span {
    int first = 0;
    int last = 0;
};
Span LineSpan(int size, int degreesFromStart, int spanDegrees, int lineWidth) {
    Span s{size, size};
    for (int i = 0; i < size; ++i) {
        if (OnLine(i, degreesFromStart, size, spanDegrees, lineWidth)) {
            if (s.first == size) s.first = i;
            s.last = i + 1;
        }
    }
    if (s.first == size) {
        // A line too thin to cover any texel centre (cannot happen with widths >= 1, but keep
        // the labels well defined): place it at its position.
        const int p = static_cast<int>(int64_t{degreesFromStart} * size / spanDegrees);
        s = {std::min(p, size - 1), std::min(p, size - 1)};
    }
    return s;
}

// Background hue of a 30° sector, in {0, 0.5, 1}: hue 30k° for sector k.
constexpr std::array<std::array<float, 3>, 12> kSectorHue = {{
    {1.0f, 0.0f, 0.0f},  // -180: red
    {1.0f, 0.5f, 0.0f},  // -150: orange
    {1.0f, 1.0f, 0.0f},  // -120: yellow
    {0.5f, 1.0f, 0.0f},  //  -90
    {0.0f, 1.0f, 0.0f},  //  -60: green
    {0.0f, 1.0f, 0.5f},  //  -30
    {0.0f, 1.0f, 1.0f},  //    0: cyan
    {0.0f, 0.5f, 1.0f},  //   30
    {0.0f, 0.0f, 1.0f},  //   60: blue
    {0.5f, 0.0f, 1.0f},  //   90
    {1.0f, 0.0f, 1.0f},  //  120: magenta
    {1.0f, 0.0f, 0.5f},  //  150
}};

font::Rgba Background(int sector, bool north) {
    const auto& hue = kSectorHue[static_cast<size_t>(sector)];
    const float base = north ? 0.30f : 0.04f;
    const float gain = north ? 0.40f : 0.16f;
    return {base + gain * hue[0], base + gain * hue[1], base + gain * hue[2], 1.0f};
}

font::Rgba LineColour(int cls) {
    switch (cls) {
        case kThin: return kGridThinLine;
        case kThick: return kGridThickLine;
        case kEquator: return kGridEquator;
        case kMeridian: return kGridMeridian;
        default: return kGridSeam;
    }
}

}  // namespace

GridMetrics LatLongGridMetrics(int width, int height) {
    (void)height;
    GridMetrics m;
    m.thinLine = std::max(1, width / 2048);
    m.thickLine = 2 * m.thinLine;
    // Even widths keep the special lines symmetric about their position, which for the equator,
    // the meridian and the seam falls on a texel boundary whenever the size is even.
    m.specialLine = 4 * m.thinLine;
    m.labelScale = std::max(1, width / 512);
    m.labelGap = 2 * m.labelScale;
    return m;
}

std::vector<GridLabel> LatLongGridLabels(int width, int height) {
    RequireSize("grid", width, height);
    const GridMetrics m = LatLongGridMetrics(width, height);
    const Span equator = LineSpan(height, 90, 180, m.specialLine);
    const Span meridian = LineSpan(width, 180, 360, m.specialLine);
    std::vector<GridLabel> labels;
    auto add = [&](std::string text, int x, int y) {
        const font::TextSize size = font::MeasureText(text, m.labelScale);
        labels.push_back({std::move(text), x, y, size.width, size.height});
    };
    const int textHeight = font::MeasureText("0", m.labelScale).height;
    // Longitude labels ride just north of the equator, clear of the padding of their box; the
    // two seam labels go just south of it, so that "180" at the right edge cannot run into "150"
    // and the seam reads as one line with two names.
    const int northY = equator.first - m.labelGap - m.labelScale - textHeight;
    const int southY = equator.last + m.labelGap + m.labelScale;
    for (int lon = -180; lon <= 180; lon += 30) {
        const std::string text = std::to_string(lon);
        if (lon == 180) {
            // The +180 side of the seam is the right edge: put its label to the left of it.
            const Span seam = LineSpan(width, 360, 360, m.specialLine);
            const int w = font::MeasureText(text, m.labelScale).width;
            add(text, seam.first - m.labelGap - m.labelScale - w, southY);
            continue;
        }
        const int lineWidth = lon == -180 || lon == 0 ? m.specialLine : m.thickLine;
        const Span line = LineSpan(width, lon + 180, 360, lineWidth);
        add(text, line.last + m.labelGap + m.labelScale, lon == -180 ? southY : northY);
    }
    // Latitude labels along the 0° meridian, just north of their line.
    for (int lat : {60, 30, -30, -60}) {
        const Span line = LineSpan(height, 90 - lat, 180, m.thickLine);
        add(std::to_string(lat), meridian.last + m.labelGap + m.labelScale,
            line.first - m.labelGap - m.labelScale - textHeight);
    }
    return labels;
}

ImageRGBA LatLongGrid(int width, int height) {
    RequireSize("grid", width, height);
    const GridMetrics m = LatLongGridMetrics(width, height);
    const std::vector<int> columns = ColumnClasses(width, m);
    const std::vector<int> rows = RowClasses(height, m);
    ImageRGBA image(width, height);
    for (int v = 0; v < height; ++v) {
        // Texel centre above the equator: v + 0.5 < H / 2.
        const bool north = 2 * int64_t{v} + 1 < int64_t{height};
        for (int u = 0; u < width; ++u) {
            const int cls = std::max(columns[static_cast<size_t>(u)], rows[static_cast<size_t>(v)]);
            if (cls != kNoLine) {
                SetPixel(image, u, v, LineColour(cls));
                continue;
            }
            // Sector of the texel centre: floor((u + 0.5) * 12 / W), exactly.
            const int sector = static_cast<int>((2 * int64_t{u} + 1) * 12 / (2 * int64_t{width}));
            SetPixel(image, u, v, Background(sector, north));
        }
    }
    font::TextStyle style;
    style.scale = m.labelScale;
    style.color = kGridLabelText;
    style.background = kGridLabelBackground;
    style.padding = 1;
    for (const GridLabel& label : LatLongGridLabels(width, height)) {
        font::DrawText(image, label.x, label.y, label.text, style);
    }
    return image;
}

ImageRGBA Checkerboard(int width, int height, int cellSize) {
    RequireSize("checker", width, height);
    if (cellSize < 1) {
        throw UsageError("checker cell size " + std::to_string(cellSize) + " must be at least 1");
    }
    ImageRGBA image(width, height);
    for (int y = 0; y < height; ++y) {
        for (int x = 0; x < width; ++x) {
            const float value = (x / cellSize + y / cellSize) % 2 == 0 ? kCheckerLight : kCheckerDark;
            SetPixel(image, x, y, {value, value, value, 1.0f});
        }
    }
    return image;
}

double LuminanceRampValue(int x, int width, double stops, double minValue) {
    return minValue * dmath::Exp2(stops * (x + 0.5) / width);
}

ImageRGBA LuminanceRamp(int width, int height, double stops, double minValue) {
    RequireSize("ramp", width, height);
    if (!(stops > 0.0) || !std::isfinite(stops)) {
        throw UsageError("ramp stops " + std::to_string(stops) + " must be positive and finite");
    }
    if (!(minValue > 0.0) || !std::isfinite(minValue)) {
        throw UsageError("ramp minimum value " + std::to_string(minValue) +
                         " must be positive and finite");
    }
    constexpr double kHalfMax = 65504.0;
    // minValue * 2^stops > 65504  <=>  stops > log2(65504 / minValue); compare without libm by
    // evaluating the brightest edge with dmath (only an input check, not a pixel).
    if (stops > 64.0 || minValue * dmath::Exp2(stops) > kHalfMax) {
        throw UsageError("ramp minimum value * 2^stops exceeds 65504");
    }
    std::vector<float> rowValues(static_cast<size_t>(width));
    for (int x = 0; x < width; ++x) {
        rowValues[static_cast<size_t>(x)] =
            static_cast<float>(LuminanceRampValue(x, width, stops, minValue));
    }
    ImageRGBA image(width, height);
    for (int y = 0; y < height; ++y) {
        for (int x = 0; x < width; ++x) {
            const float v = rowValues[static_cast<size_t>(x)];
            SetPixel(image, x, y, {v, v, v, 1.0f});
        }
    }
    const int tickRows = height / 8;
    const int lastStop = static_cast<int>(std::ceil(stops)) - 1;
    for (int n = 1; n <= lastStop; ++n) {
        // The column containing x = n * W / stops (IEEE division and floor are exact ops).
        const int u = std::min(width - 1, static_cast<int>(std::floor(n * double(width) / stops)));
        const float v = rowValues[static_cast<size_t>(u)];
        const float tick = v < 1.0f ? v * 4.0f : v * 0.25f;
        for (int y = height - tickRows; y < height; ++y) SetPixel(image, u, y, {tick, tick, tick, 1.0f});
    }
    return image;
}

namespace {

constexpr int64_t kMicro = 1000000;
constexpr int64_t kLineSpacings[] = {30 * kMicro, 10 * kMicro, kMicro, kMicro / 10, kMicro / 100, kMicro / 1000,
                                     kMicro / 10000};
constexpr float kLineShade[] = {0.02f, 0.1f, 0.3f, 0.5f, 0.65f, 0.8f, 0.9f};

/// The finest-first index of the coarsest line class crossing texel `i` of an axis of `size`
/// texels spanning `span` micro-degrees, or -1: a line at every multiple of the spacing S from the
/// axis start lies in texel i when [i span / size, (i + 1) span / size) holds a multiple of S.
int LineClass(int64_t i, int64_t size, int64_t span) {
    for (int c = 0; c < int(std::size(kLineSpacings)); ++c) {
        const int64_t step = kLineSpacings[c] * size;  // S, in units of 1/size micro-degree
        if (kLineSpacings[c] * size < 8 * span) return -1;  // closer than 8 texels: finer ones too
        const int64_t a = i * span, b = (i + 1) * span;
        if ((a + step - 1) / step != (b + step - 1) / step) return c;
    }
    return -1;
}

}  // namespace

void PanoramaTexel(int64_t width, int64_t height, int64_t x, int64_t y, float rgba[4]) {
    const int64_t lonSpan = 360 * kMicro, latSpan = 180 * kMicro;
    // The texel centre in micro-degrees: longitude from -180 at x = 0, latitude from +90 at y = 0.
    const int64_t lon = (2 * x + 1) * lonSpan / (2 * width) - 180 * kMicro;
    const int64_t lat = 90 * kMicro - (2 * y + 1) * latSpan / (2 * height);
    const int sector = int(std::clamp<int64_t>((lon + 180 * kMicro) / (30 * kMicro), 0, 11));
    const font::Rgba bg = Background(sector, lat > 0);
    float r = bg[0], g = bg[1], b = bg[2];
    // Distances to the sun and the shadow in degrees, longitude scaled by the cosine of the
    // feature's latitude (constants: no libm per texel).
    auto inside = [&](int64_t lon0, int64_t lat0, double cosLat, int64_t radius) {
        const double dx = double(lon - lon0) * cosLat, dy = double(lat - lat0);
        return dx * dx + dy * dy <= double(radius) * double(radius);
    };
    if (inside(40 * kMicro, 25 * kMicro, 0.9063077870366499, 2 * kMicro)) {
        r = 64.0f, g = 60.8f, b = 54.4f;
    } else if (inside(-100 * kMicro, -20 * kMicro, 0.9396926207859083, 12 * kMicro)) {
        r *= 1.0f / 32, g *= 1.0f / 32, b *= 1.0f / 32;
    }
    const int cx = LineClass(x, width, lonSpan), cy = LineClass(y, height, latSpan);
    const int line = cx < 0 ? cy : (cy < 0 ? cx : std::min(cx, cy));
    if (line >= 0) r *= kLineShade[line], g *= kLineShade[line], b *= kLineShade[line];
    rgba[0] = r, rgba[1] = g, rgba[2] = b, rgba[3] = 1.0f;
}

std::optional<ProceduralSize> ParseProceduralInput(const std::string& input) {
    if (input.rfind(kProceduralPrefix, 0) != 0) return std::nullopt;
    const std::string size = input.substr(std::char_traits<char>::length(kProceduralPrefix));
    ProceduralSize result;
    char x = 0, rest = 0;
    std::istringstream in(size);
    if (!(in >> result.width >> x >> result.height) || x != 'x' || (in >> rest) || result.width < 1 ||
        result.height < 1 || result.width > kMaxProceduralSide || result.height > kMaxProceduralSide) {
        throw UsageError(input + ": a procedural input is procedural:WIDTHxHEIGHT, each side 1 to " +
                         std::to_string(kMaxProceduralSide) + " texels (e.g. procedural:65536x32768)");
    }
    return result;
}

}  // namespace softcam::patterns
