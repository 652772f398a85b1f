// A small built-in 5x7 bitmap font and the few drawing helpers that overlays need: test patterns
// (core/patterns.h) label their grids with it and the HUD reuses it. No font files, no
// antialiasing, no transcendental math: the same text gives the same pixels on every machine.
//
// Coordinates are image pixels, x to the right and y down (row 0 is the top row, as in
// ImageRGBA), so text drawn here reads correctly, not mirrored, when the image is viewed as a
// plain image.
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <string_view>

#include "core/image.h"

namespace softcam::font {

inline constexpr int kGlyphWidth = 5;   ///< font pixels per glyph, horizontally
inline constexpr int kGlyphHeight = 7;  ///< font pixels per glyph, vertically
inline constexpr int kAdvance = 6;      ///< glyph width plus one column of spacing
inline constexpr int kLineAdvance = 9;  ///< glyph height plus two rows of spacing

/// One glyph: row 0 is the top row; in each row bit (kGlyphWidth - 1 - col) is column col, i.e.
/// the most significant of the five bits is the leftmost column.
using GlyphRows = std::array<uint8_t, kGlyphHeight>;

/// A premultiplied linear RGBA colour, as stored in ImageRGBA.
using Rgba = std::array<float, 4>;

/// True when the font has a glyph of its own for c: printable ASCII from ' ' to '_' (space,
/// digits, upper-case letters, punctuation) and the lower-case letters, which are drawn as
/// upper case.
bool HasGlyph(char c);

/// The glyph drawn for c. Lower case maps to upper case; any other character without a glyph
/// (see HasGlyph) is drawn as '?'. Thread-safe (the table is constant).
const GlyphRows& Glyph(char c);

/// Size in image pixels of a text box, without background padding.
struct TextSize {
    int width = 0;
    int height = 0;
};

/// How DrawText draws.
struct TextStyle {
    int scale = 1;                     ///< image pixels per font pixel (>= 1)
    Rgba color = {1.0f, 1.0f, 1.0f, 1.0f};
    std::optional<Rgba> background;    ///< filled behind the text box (plus padding) when set
    int padding = 1;                   ///< background margin around the text, in font pixels
};

/// Size of `text` drawn at `scale`: a line of n characters is (kAdvance * n - 1) * scale wide
/// (no trailing spacing column); L lines ('\n' separates them) are
/// (kLineAdvance * L - 2) * scale high. An empty text is 0 x 0.
TextSize MeasureText(std::string_view text, int scale);

/// Draws `text` with its top-left corner at image pixel (x, y): characters run left to right,
/// lines ('\n') top to bottom. Each set font pixel becomes a scale x scale block composited
/// "over" the image with the premultiplied style.color (a plain overwrite when its alpha is 1).
/// The background, when set, is composited first over the text box grown by style.padding font
/// pixels on every side. Anything outside the image is clipped, so partly visible text is fine.
/// Throws UsageError when style.scale < 1 or style.padding < 0.
void DrawText(ImageRGBA& image, int x, int y, std::string_view text, const TextStyle& style);

/// Composites the premultiplied colour "over" the half-open rectangle [x0, x1) x [y0, y1),
/// clipped to the image; an empty or inverted rectangle draws nothing.
void FillRect(ImageRGBA& image, int x0, int y0, int x1, int y1, const Rgba& color);

}  // namespace softcam::font
