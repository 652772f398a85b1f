#include "core/bitmap_font.h"

#include <algorithm>
#include <cstdint>
#include <string>

#include "core/error.h"

namespace softcam::font {

namespace {

struct GlyphEntry {
    char c;
    GlyphRows rows;
};

// The classic 5x7 character-LCD shapes. Each row reads as it looks: 0b10000 is the leftmost
// column, so a glyph's table entry is its picture, top row first.
constexpr GlyphEntry kGlyphTable[] = {
    {' ', {0b00000, 0b00000, 0b00000, 0b00000, 0b00000, 0b00000, 0b00000}},
    {'!', {0b00100, 0b00100, 0b00100, 0b00100, 0b00100, 0b00000, 0b00100}},
    {'"', {0b01010, 0b01010, 0b01010, 0b00000, 0b00000, 0b00000, 0b00000}},
    {'#', {0b01010, 0b01010, 0b11111, 0b01010, 0b11111, 0b01010, 0b01010}},
    {'$', {0b00100, 0b01111, 0b10100, 0b01110, 0b00101, 0b11110, 0b00100}},
    {'%', {0b11000, 0b11001, 0b00010, 0b00100, 0b01000, 0b10011, 0b00011}},
    {'&', {0b01100, 0b10010, 0b10100, 0b01000, 0b10101, 0b10010, 0b01101}},
    {'\'', {0b00100, 0b00100, 0b01000, 0b00000, 0b00000, 0b00000, 0b00000}},
    {'(', {0b00010, 0b00100, 0b01000, 0b01000, 0b01000, 0b00100, 0b00010}},
    {')', {0b01000, 0b00100, 0b00010, 0b00010, 0b00010, 0b00100, 0b01000}},
    {'*', {0b00000, 0b00100, 0b10101, 0b01110, 0b10101, 0b00100, 0b00000}},
    {'+', {0b00000, 0b00100, 0b00100, 0b11111, 0b00100, 0b00100, 0b00000}},
    {',', {0b00000, 0b00000, 0b00000, 0b00000, 0b01100, 0b00100, 0b01000}},
    {'-', {0b00000, 0b00000, 0b00000, 0b11111, 0b00000, 0b00000, 0b00000}},
    {'.', {0b00000, 0b00000, 0b00000, 0b00000, 0b00000, 0b01100, 0b01100}},
    {'/', {0b00000, 0b00001, 0b00010, 0b00100, 0b01000, 0b10000, 0b00000}},
    {'0', {0b01110, 0b10001, 0b10011, 0b10101, 0b11001, 0b10001, 0b01110}},
    {'1', {0b00100, 0b01100, 0b00100, 0b00100, 0b00100, 0b00100, 0b01110}},
    {'2', {0b01110, 0b10001, 0b00001, 0b00010, 0b00100, 0b01000, 0b11111}},
    {'3', {0b11111, 0b00010, 0b00100, 0b00010, 0b00001, 0b10001, 0b01110}},
    {'4', {0b00010, 0b00110, 0b01010, 0b10010, 0b11111, 0b00010, 0b00010}},
    {'5', {0b11111, 0b10000, 0b11110, 0b00001, 0b00001, 0b10001, 0b01110}},
    {'6', {0b00110, 0b01000, 0b10000, 0b11110, 0b10001, 0b10001, 0b01110}},
    {'7', {0b11111, 0b00001, 0b00010, 0b00100, 0b01000, 0b01000, 0b01000}},
    {'8', {0b01110, 0b10001, 0b10001, 0b01110, 0b10001, 0b10001, 0b01110}},
    {'9', {0b01110, 0b10001, 0b10001, 0b01111, 0b00001, 0b00010, 0b01100}},
    {':', {0b00000, 0b01100, 0b01100, 0b00000, 0b01100, 0b01100, 0b00000}},
    {';', {0b00000, 0b01100, 0b01100, 0b00000, 0b01100, 0b00100, 0b01000}},
    {'<', {0b00010, 0b00100, 0b01000, 0b10000, 0b01000, 0b00100, 0b00010}},
    {'=', {0b00000, 0b00000, 0b11111, 0b00000, 0b11111, 0b00000, 0b00000}},
    {'>', {0b01000, 0b00100, 0b00010, 0b00001, 0b00010, 0b00100, 0b01000}},
    {'?', {0b01110, 0b10001, 0b00001, 0b00010, 0b00100, 0b00000, 0b00100}},
    {'@', {0b01110, 0b10001, 0b00001, 0b01101, 0b10101, 0b10101, 0b01110}},
    {'A', {0b01110, 0b10001, 0b10001, 0b10001, 0b11111, 0b10001, 0b10001}},
    {'B', {0b11110, 0b10001, 0b10001, 0b11110, 0b10001, 0b10001, 0b11110}},
    {'C', {0b01110, 0b10001, 0b10000, 0b10000, 0b10000, 0b10001, 0b01110}},
    {'D', {0b11100, 0b10010, 0b10001, 0b10001, 0b10001, 0b10010, 0b11100}},
    {'E', {0b11111, 0b10000, 0b10000, 0b11110, 0b10000, 0b10000, 0b11111}},
    {'F', {0b11111, 0b10000, 0b10000, 0b11110, 0b10000, 0b10000, 0b10000}},
    {'G', {0b01110, 0b10001, 0b10000, 0b10111, 0b10001, 0b10001, 0b01111}},
    {'H', {0b10001, 0b10001, 0b10001, 0b11111, 0b10001, 0b10001, 0b10001}},
    {'I', {0b01110, 0b00100, 0b00100, 0b00100, 0b00100, 0b00100, 0b01110}},
    {'J', {0b00111, 0b00010, 0b00010, 0b00010, 0b00010, 0b10010, 0b01100}},
    {'K', {0b10001, 0b10010, 0b10100, 0b11000, 0b10100, 0b10010, 0b10001}},
    {'L', {0b10000, 0b10000, 0b10000, 0b10000, 0b10000, 0b10000, 0b11111}},
    {'M', {0b10001, 0b11011, 0b10101, 0b10101, 0b10001, 0b10001, 0b10001}},
    {'N', {0b10001, 0b10001, 0b11001, 0b10101, 0b10011, 0b10001, 0b10001}},
    {'O', {0b01110, 0b10001, 0b10001, 0b10001, 0b10001, 0b10001, 0b01110}},
    {'P', {0b11110, 0b10001, 0b10001, 0b11110, 0b10000, 0b10000, 0b10000}},
    {'Q', {0b01110, 0b10001, 0b10001, 0b10001, 0b10101, 0b10010, 0b01101}},
    {'R', {0b11110, 0b10001, 0b10001, 0b11110, 0b10100, 0b10010, 0b10001}},
    {'S', {0b01111, 0b10000, 0b10000, 0b01110, 0b00001, 0b00001, 0b11110}},
    {'T', {0b11111, 0b00100, 0b00100, 0b00100, 0b00100, 0b00100, 0b00100}},
    {'U', {0b10001, 0b10001, 0b10001, 0b10001, 0b10001, 0b10001, 0b01110}},
    {'V', {0b10001, 0b10001, 0b10001, 0b10001, 0b10001, 0b01010, 0b00100}},
    {'W', {0b10001, 0b10001, 0b10001, 0b10101, 0b10101, 0b10101, 0b01010}},
    {'X', {0b10001, 0b10001, 0b01010, 0b00100, 0b01010, 0b10001, 0b10001}},
    {'Y', {0b10001, 0b10001, 0b10001, 0b01010, 0b00100, 0b00100, 0b00100}},
    {'Z', {0b11111, 0b00001, 0b00010, 0b00100, 0b01000, 0b10000, 0b11111}},
    {'[', {0b01110, 0b01000, 0b01000, 0b01000, 0b01000, 0b01000, 0b01110}},
    {'\\', {0b00000, 0b10000, 0b01000, 0b00100, 0b00010, 0b00001, 0b00000}},
    {']', {0b01110, 0b00010, 0b00010, 0b00010, 0b00010, 0b00010, 0b01110}},
    {'^', {0b00100, 0b01010, 0b10001, 0b00000, 0b00000, 0b00000, 0b00000}},
    {'_', {0b00000, 0b00000, 0b00000, 0b00000, 0b00000, 0b00000, 0b11111}},
};

constexpr int kFirstChar = ' ';
constexpr int kLastChar = '_';
constexpr int kGlyphCount = kLastChar - kFirstChar + 1;

// The table above is written in ASCII order with no gaps, so a glyph is found by subtraction;
// this proves it at compile time.
constexpr bool TableIsContiguous() {
    if (static_cast<int>(std::size(kGlyphTable)) != kGlyphCount) return false;
    for (int i = 0; i < kGlyphCount; ++i) {
        if (kGlyphTable[i].c != static_cast<char>(kFirstChar + i)) return false;
    }
    return true;
}
static_assert(TableIsContiguous(), "kGlyphTable must list ' '..'_' in ASCII order");

int GlyphIndex(char c) {
    int code = static_cast<unsigned char>(c);
    if (code >= 'a' && code <= 'z') code -= 'a' - 'A';
    if (code < kFirstChar || code > kLastChar) code = '?';
    return code - kFirstChar;
}

// "Over" with premultiplied colours: dst = src + dst * (1 - srcAlpha). With srcAlpha == 1 this
// is an exact overwrite, which the patterns rely on for exact pixel values.
void CompositeOver(float* dst, const Rgba& src) {
    const float keep = 1.0f - src[3];
    for (int c = 0; c < 4; ++c) dst[c] = src[c] + dst[c] * keep;
}

}  // namespace

bool HasGlyph(char c) {
    const int code = static_cast<unsigned char>(c);
    return (code >= kFirstChar && code <= kLastChar) || (code >= 'a' && code <= 'z');
}

const GlyphRows& Glyph(char c) { return kGlyphTable[GlyphIndex(c)].rows; }

TextSize MeasureText(std::string_view text, int scale) {
    if (text.empty()) return {};
    int lines = 1;
    int longest = 0;
    int current = 0;
    for (char c : text) {
        if (c == '\n') {
            ++lines;
            current = 0;
        } else {
            longest = std::max(longest, ++current);
        }
    }
    TextSize size;
    size.width = longest > 0 ? (kAdvance * longest - 1) * scale : 0;
    size.height = (kLineAdvance * lines - 2) * scale;
    return size;
}

void FillRect(ImageRGBA& image, int x0, int y0, int x1, int y1, const Rgba& color) {
    x0 = std::max(x0, 0);
    y0 = std::max(y0, 0);
    x1 = std::min(x1, image.Width());
    y1 = std::min(y1, image.Height());
    for (int y = y0; y < y1; ++y) {
        for (int x = x0; x < x1; ++x) CompositeOver(image.Pixel(x, y), color);
    }
}

void DrawText(ImageRGBA& image, int x, int y, std::string_view text, const TextStyle& style) {
    if (style.scale < 1) {
        throw UsageError("text scale " + std::to_string(style.scale) + " must be at least 1");
    }
    if (style.padding < 0) {
        throw UsageError("text padding " + std::to_string(style.padding) + " must not be negative");
    }
    const int s = style.scale;
    if (style.background) {
        const TextSize size = MeasureText(text, s);
        const int pad = style.padding * s;
        FillRect(image, x - pad, y - pad, x + size.width + pad, y + size.height + pad,
                 *style.background);
    }
    int penX = x;
    int penY = y;
    for (char c : text) {
        if (c == '\n') {
            penX = x;
            penY += kLineAdvance * s;
            continue;
        }
        const GlyphRows& rows = Glyph(c);
        for (int row = 0; row < kGlyphHeight; ++row) {
            for (int col = 0; col < kGlyphWidth; ++col) {
                if (((rows[row] >> (kGlyphWidth - 1 - col)) & 1) == 0) continue;
                const int bx = penX + col * s;
                const int by = penY + row * s;
                FillRect(image, bx, by, bx + s, by + s, style.color);
            }
        }
        penX += kAdvance * s;
    }
}

}  // namespace softcam::font
