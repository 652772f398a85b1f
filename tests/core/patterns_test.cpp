#include "core/patterns.h"

#include <doctest/doctest.h>

#include <cmath>
#include <set>
#include <string>

#include "core/bitmap_font.h"
#include "core/error.h"
#include "core/image.h"

namespace softcam {
namespace {

bool PixelIs(const ImageRGBA& image, int x, int y, const font::Rgba& c) {
    const float* p = image.Pixel(x, y);
    return p[0] == c[0] && p[1] == c[1] && p[2] == c[2] && p[3] == c[3];
}

std::string PixelString(const ImageRGBA& image, int x, int y) {
    const float* p = image.Pixel(x, y);
    return std::to_string(p[0]) + "," + std::to_string(p[1]) + "," + std::to_string(p[2]) + "," +
           std::to_string(p[3]);
}

// A texel far from every line and label of a 720x360 grid (lines every 20 px).
constexpr int kGridW = 720;
constexpr int kGridH = 360;

}  // namespace

TEST_CASE("BitmapFont draws glyphs top row first and unmirrored (used by the patterns)") {
    ImageRGBA image(font::kGlyphWidth, font::kGlyphHeight);
    font::TextStyle style;
    font::DrawText(image, 0, 0, "7", style);
    // '7': a full top bar, then a stroke down to the left.
    for (int x = 0; x < 5; ++x) CHECK(PixelIs(image, x, 0, style.color));
    CHECK(PixelIs(image, 4, 1, style.color));
    CHECK(PixelIs(image, 1, 6, style.color));
    CHECK(image.Pixel(3, 6)[3] == 0.0f);
    CHECK(image.Pixel(0, 1)[3] == 0.0f);
}

TEST_CASE("BitmapFont measures, scales, clips and maps lower case to upper case (pattern labels)") {
    CHECK(font::MeasureText("", 3).width == 0);
    CHECK(font::MeasureText("-150", 1).width == 23);
    CHECK(font::MeasureText("-150", 2).width == 46);
    CHECK(font::MeasureText("-150", 2).height == 14);
    CHECK(font::MeasureText("AB\nC", 1).height == 16);
    CHECK(font::HasGlyph('a'));
    CHECK(font::HasGlyph('Z'));
    CHECK_FALSE(font::HasGlyph('~'));
    CHECK(font::Glyph('x') == font::Glyph('X'));
    CHECK(font::Glyph('~') == font::Glyph('?'));
    // Scale 2: each font pixel is a 2x2 block.
    ImageRGBA image(12, 14);
    font::TextStyle style;
    style.scale = 2;
    font::DrawText(image, 0, 0, "1", style);
    // '1' row 0 is 0b00100: column 2 -> pixels 4, 5.
    CHECK(image.Pixel(4, 0)[3] == 1.0f);
    CHECK(image.Pixel(5, 1)[3] == 1.0f);
    CHECK(image.Pixel(3, 0)[3] == 0.0f);
    // Partly outside: clipped, no crash.
    font::DrawText(image, -7, 10, "88", style);
    font::DrawText(image, 100, 100, "8", style);
    style.scale = 0;
    CHECK_THROWS_AS(font::DrawText(image, 0, 0, "1", style), UsageError);
}

TEST_CASE("LatLongGrid pattern has the requested size and alpha 1 everywhere") {
    const ImageRGBA grid = patterns::LatLongGrid(kGridW, kGridH);
    CHECK(grid.Width() == kGridW);
    CHECK(grid.Height() == kGridH);
    for (size_t i = 0; i < grid.PixelCount(); ++i) REQUIRE(grid.Data()[4 * i + 3] == 1.0f);
    CHECK_THROWS_AS(patterns::LatLongGrid(0, 10), UsageError);
    // Small and odd sizes still work.
    CHECK(patterns::LatLongGrid(7, 3).Width() == 7);
    CHECK(patterns::LatLongGrid(4097, 2049).Height() == 2049);
}

TEST_CASE("LatLongGrid pattern puts the equator, the meridian, the seam and 10/30 degree lines in place") {
    const ImageRGBA grid = patterns::LatLongGrid(kGridW, kGridH);
    const patterns::GridMetrics m = patterns::LatLongGridMetrics(kGridW, kGridH);
    REQUIRE(m.thinLine == 1);
    REQUIRE(m.specialLine == 4);
    // Equator at y = 180 (a texel boundary): rows 178..181.
    for (int y = 178; y <= 181; ++y) CHECK(PixelIs(grid, 105, y, patterns::kGridEquator));
    CHECK_FALSE(PixelIs(grid, 105, 177, patterns::kGridEquator));
    CHECK_FALSE(PixelIs(grid, 105, 182, patterns::kGridEquator));
    // Meridian at x = 360: columns 358..361, seen well away from labels.
    for (int x = 358; x <= 361; ++x) CHECK(PixelIs(grid, x, 250, patterns::kGridMeridian));
    CHECK_FALSE(PixelIs(grid, 357, 250, patterns::kGridMeridian));
    CHECK_FALSE(PixelIs(grid, 362, 250, patterns::kGridMeridian));
    // The seam: half of it at each edge.
    for (int x : {0, 1, kGridW - 2, kGridW - 1}) {
        CAPTURE(x);
        CHECK(PixelIs(grid, x, 250, patterns::kGridSeam));
    }
    CHECK_FALSE(PixelIs(grid, 2, 250, patterns::kGridSeam));
    CHECK_FALSE(PixelIs(grid, kGridW - 3, 250, patterns::kGridSeam));
    // Longitude -130 (thin) at x = 100: column 99; -150 (thick) at x = 60: columns 59, 60.
    CHECK(PixelIs(grid, 99, 250, patterns::kGridThinLine));
    CHECK_FALSE(PixelIs(grid, 98, 250, patterns::kGridThinLine));
    CHECK_FALSE(PixelIs(grid, 100, 250, patterns::kGridThinLine));
    CHECK(PixelIs(grid, 59, 250, patterns::kGridThickLine));
    CHECK(PixelIs(grid, 60, 250, patterns::kGridThickLine));
    CHECK_FALSE(PixelIs(grid, 61, 250, patterns::kGridThickLine));
    // Latitude 10 (thin) at y = 160: row 159; latitude 30 (thick) at y = 120: rows 119, 120.
    CHECK(PixelIs(grid, 105, 159, patterns::kGridThinLine));
    CHECK_FALSE(PixelIs(grid, 105, 160, patterns::kGridThinLine));
    CHECK(PixelIs(grid, 105, 119, patterns::kGridThickLine));
    CHECK(PixelIs(grid, 105, 120, patterns::kGridThickLine));
    // Crossings: the meridian wins over the equator, the seam over everything.
    CHECK(PixelIs(grid, 359, 250, patterns::kGridMeridian));
    CHECK(PixelIs(grid, 0, 180, patterns::kGridSeam));
}

TEST_CASE("LatLongGrid pattern background shows longitude by hue and is lighter in the north") {
    const ImageRGBA grid = patterns::LatLongGrid(kGridW, kGridH);
    // x = 105 is in sector 1 (-150 .. -120): orange.
    CHECK(PixelIs(grid, 105, 90, {0.30f + 0.40f * 1.0f, 0.30f + 0.40f * 0.5f, 0.30f, 1.0f}));
    CHECK(PixelIs(grid, 105, 270, {0.04f + 0.16f * 1.0f, 0.04f + 0.16f * 0.5f, 0.04f, 1.0f}));
    // Every sector differs from its neighbours, north is lighter than south at the same longitude.
    for (int sector = 0; sector < 12; ++sector) {
        CAPTURE(sector);
        const int x = sector * 60 + 45;  // inside the sector, off the 10-degree lines
        const int xNext = ((sector + 1) % 12) * 60 + 45;
        const float* north = grid.Pixel(x, 90);
        const float* south = grid.Pixel(x, 270);
        CHECK(north[0] + north[1] + north[2] > south[0] + south[1] + south[2]);
        CHECK(PixelString(grid, x, 90) != PixelString(grid, xNext, 90));
    }
}

TEST_CASE("LatLongGrid pattern labels are where LatLongGridLabels says and read unmirrored") {
    const ImageRGBA grid = patterns::LatLongGrid(kGridW, kGridH);
    const auto labels = patterns::LatLongGridLabels(kGridW, kGridH);
    std::set<std::string> texts;
    for (const auto& label : labels) texts.insert(label.text);
    for (const char* expected : {"-180", "-150", "-120", "-90", "-60", "-30", "0", "30", "60", "90",
                                 "120", "150", "180"}) {
        CAPTURE(expected);
        CHECK(texts.count(expected) == 1);
    }
    CHECK(labels.size() == 17);  // 13 longitudes + latitudes 60, 30, -30, -60
    const int scale = patterns::LatLongGridMetrics(kGridW, kGridH).labelScale;
    for (const auto& label : labels) {
        CAPTURE(label.text);
        // Inside the image, with the background padding.
        CHECK(label.x - scale >= 0);
        CHECK(label.y - scale >= 0);
        CHECK(label.x + label.width + scale <= kGridW);
        CHECK(label.y + label.height + scale <= kGridH);
        // Every font pixel of every glyph is text where the glyph has a bit and background
        // elsewhere: the label reads as its text, left to right, top row first.
        int textPixels = 0;
        for (size_t i = 0; i < label.text.size(); ++i) {
            const font::GlyphRows& rows = font::Glyph(label.text[i]);
            for (int row = 0; row < font::kGlyphHeight; ++row) {
                for (int col = 0; col < font::kGlyphWidth; ++col) {
                    const int x = label.x + (static_cast<int>(i) * font::kAdvance + col) * scale;
                    const int y = label.y + row * scale;
                    const bool bit = (rows[static_cast<size_t>(row)] >> (font::kGlyphWidth - 1 - col)) & 1;
                    REQUIRE(PixelIs(grid, x, y, bit ? patterns::kGridLabelText
                                                    : patterns::kGridLabelBackground));
                    textPixels += bit;
                }
            }
        }
        CHECK(textPixels > 0);
    }
    // Longitude labels (listed first, -180 to 180) run left to right: longitude increases to
    // the right. -150 .. 150 share a row north of the equator; the seam's -180 and 180 share one
    // south of it.
    for (size_t i = 1; i < 13; ++i) {
        CAPTURE(labels[i].text);
        CHECK(labels[i].text == std::to_string(-180 + 30 * static_cast<int>(i)));
        CHECK(labels[i].x > labels[i - 1].x + labels[i - 1].width);
        if (i < 12) CHECK(labels[i].y == labels[1].y);
    }
    CHECK(labels[1].y + labels[1].height < kGridH / 2);
    CHECK(labels[0].y > kGridH / 2);
    CHECK(labels[12].y == labels[0].y);
    CHECK(labels[12].x + labels[12].width < kGridW - 2);  // left of the seam's right half
}

TEST_CASE("LatLongGrid pattern is deterministic") {
    const ImageRGBA a = patterns::LatLongGrid(512, 256);
    const ImageRGBA b = patterns::LatLongGrid(512, 256);
    bool same = true;
    for (size_t i = 0; i < 4 * a.PixelCount(); ++i) same = same && a.Data()[i] == b.Data()[i];
    CHECK(same);
}

TEST_CASE("Checkerboard pattern alternates two values by cell, light cell at the top left") {
    const ImageRGBA c = patterns::Checkerboard(30, 20, 8);
    CHECK(c.Width() == 30);
    CHECK(c.Height() == 20);
    const font::Rgba light = {patterns::kCheckerLight, patterns::kCheckerLight, patterns::kCheckerLight, 1.0f};
    const font::Rgba dark = {patterns::kCheckerDark, patterns::kCheckerDark, patterns::kCheckerDark, 1.0f};
    CHECK(PixelIs(c, 0, 0, light));
    CHECK(PixelIs(c, 7, 7, light));
    CHECK(PixelIs(c, 8, 0, dark));
    CHECK(PixelIs(c, 0, 8, dark));
    CHECK(PixelIs(c, 8, 8, light));
    CHECK(PixelIs(c, 29, 19, dark));  // 3 + 2: odd, a partial cell
    CHECK(PixelIs(c, 16, 0, light));
    CHECK_THROWS_AS(patterns::Checkerboard(30, 20, 0), UsageError);
    CHECK_THROWS_AS(patterns::Checkerboard(0, 20, 4), UsageError);
}

TEST_CASE("LuminanceRamp pattern follows value = min * 2^(stops * (x + 0.5) / width)") {
    SUBCASE("the column centres span stops * (W - 1) / W stops") {
        for (int width : {2, 100, 2048, 1000}) {
            for (double stops : {20.0, 6.5, 1.0}) {
                CAPTURE(width);
                CAPTURE(stops);
                const double first = patterns::LuminanceRampValue(0, width, stops, 1.0 / 1024.0);
                const double last = patterns::LuminanceRampValue(width - 1, width, stops, 1.0 / 1024.0);
                CHECK(std::fabs(std::log2(last / first) - stops * (width - 1) / width) < 1e-9);
                CHECK(std::fabs(std::log2(first * 1024.0) - stops * 0.5 / width) < 1e-12);
            }
        }
    }
    SUBCASE("the image holds those values, equal rows, strictly increasing") {
        const int width = 2000;
        const int height = 64;
        const ImageRGBA ramp = patterns::LuminanceRamp(width, height);
        CHECK(ramp.Width() == width);
        CHECK(ramp.Height() == height);
        for (int x = 0; x < width; ++x) {
            const float expected = static_cast<float>(patterns::LuminanceRampValue(
                x, width, patterns::kRampDefaultStops, patterns::kRampDefaultMinValue));
            REQUIRE(PixelIs(ramp, x, 0, {expected, expected, expected, 1.0f}));
            if (x > 0) REQUIRE(ramp.Pixel(x, 0)[0] > ramp.Pixel(x - 1, 0)[0]);
        }
        // Log2 span of the stored (float) centres: the formula, up to float rounding.
        const double span = std::log2(static_cast<double>(ramp.Pixel(width - 1, 0)[0]) /
                                      static_cast<double>(ramp.Pixel(0, 0)[0]));
        CHECK(std::fabs(span - 20.0 * (width - 1) / width) < 1e-6);
        // The top 7/8 are the clean ramp, row by row.
        for (int y = 1; y < height - height / 8; ++y) {
            for (int x = 0; x < width; ++x) REQUIRE(PixelString(ramp, x, y) == PixelString(ramp, x, 0));
        }
    }
    SUBCASE("tick marks sit at whole stops in the bottom rows only") {
        const int width = 2000;
        const int height = 64;
        const ImageRGBA ramp = patterns::LuminanceRamp(width, height);
        const int y = height - 1;
        // Stop 1 is at x = 100: 4x its ramp value there (below 1); stop 15 at x = 1500: /4.
        CHECK(ramp.Pixel(100, y)[0] == ramp.Pixel(100, 0)[0] * 4.0f);
        CHECK(ramp.Pixel(1500, y)[0] == ramp.Pixel(1500, 0)[0] * 0.25f);
        CHECK(ramp.Pixel(101, y)[0] == ramp.Pixel(101, 0)[0]);
        int ticks = 0;
        for (int x = 0; x < width; ++x) ticks += ramp.Pixel(x, y)[0] != ramp.Pixel(x, 0)[0];
        CHECK(ticks == 19);
        CHECK(ramp.Pixel(100, height - height / 8 - 1)[0] == ramp.Pixel(100, 0)[0]);
    }
    SUBCASE("bad parameters are usage errors") {
        CHECK_THROWS_AS(patterns::LuminanceRamp(100, 10, 0.0), UsageError);
        CHECK_THROWS_AS(patterns::LuminanceRamp(100, 10, std::nan("")), UsageError);
        CHECK_THROWS_AS(patterns::LuminanceRamp(100, 10, 20.0, -1.0), UsageError);
        CHECK_THROWS_AS(patterns::LuminanceRamp(100, 10, 30.0, 1.0), UsageError);  // 2^30 > 65504
        CHECK_THROWS_AS(patterns::LuminanceRamp(0, 10), UsageError);
        CHECK(patterns::LuminanceRamp(100, 4, 2.5).Height() == 4);  // no tick rows when H < 8
    }
}

}  // namespace softcam

TEST_CASE("PanoramaTexel: sectors, hemispheres, the sun, the shadow, and lines only where 8 texels apart") {
    float p[4];
    // 3600 x 1800: 10 texels a degree. Texel (1855, 649) is longitude 5.55, latitude 25.05:
    // the cyan sector (0..30), north, no line (lines every 1 degree: columns 1800, 1810, ...).
    softcam::patterns::PanoramaTexel(3600, 1800, 1855, 649, p);
    const softcam::font::Rgba north = {0.30f, 0.30f + 0.40f, 0.30f + 0.40f, 1.0f};
    CHECK(p[0] == north[0]);
    CHECK(p[1] == north[1]);
    CHECK(p[2] == north[2]);
    CHECK(p[3] == 1.0f);
    // Column 1810 holds the line at longitude 1 (a 1-degree line: 10 texels apart, drawn).
    softcam::patterns::PanoramaTexel(3600, 1800, 1810, 649, p);
    CHECK(p[1] == north[1] * 0.3f);
    // Column 1800 holds the 0 meridian (30-degree class), darker.
    softcam::patterns::PanoramaTexel(3600, 1800, 1800, 649, p);
    CHECK(p[1] == north[1] * 0.02f);
    // 0.1-degree lines are 1 texel apart here: not drawn. At 36000 x 18000 (10 texels apart) they are.
    softcam::patterns::PanoramaTexel(3600, 1800, 1801, 649, p);
    CHECK(p[1] == north[1]);
    softcam::patterns::PanoramaTexel(36000, 18000, 18010, 6495, p);  // column 18010: longitude 0.1
    CHECK(p[1] != north[1]);
    // The sun at (40, 25) and the shadow at (-100, -20), of the south's dark background.
    softcam::patterns::PanoramaTexel(3600, 1800, 2200 + 3, 650 + 3, p);
    CHECK(p[0] == 64.0f);
    softcam::patterns::PanoramaTexel(3600, 1800, 800 + 3, 1100 + 3, p);
    const softcam::font::Rgba southYellow = {0.04f + 0.16f, 0.04f + 0.16f, 0.04f, 1.0f};  // sector -120..-90
    CHECK(p[0] == southYellow[0] / 32);
    CHECK(p[2] == southYellow[2] / 32);
    // The same bits at any level size up to 2^24, and no texel of a huge level is out of range.
    softcam::patterns::PanoramaTexel(int64_t(1) << 24, int64_t(1) << 23, (int64_t(1) << 24) - 1, (int64_t(1) << 23) - 1, p);
    CHECK(p[3] == 1.0f);
    CHECK(std::isfinite(p[0]));
}
