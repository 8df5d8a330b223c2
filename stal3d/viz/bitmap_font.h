#pragma once
// A 5x7 bitmap font for plot text: digits, upper-case letters (lower case is drawn upper case) and
// . - / _ % : , ( ) + = [ ] < > @ # * and space. Unknown characters are drawn as an open box.

#include <array>
#include <cstdint>
#include <string>

namespace stal3d::viz {

constexpr int kGlyphWidth = 5, kGlyphHeight = 7;
constexpr int kGlyphAdvance = 6;  // glyph plus one column of spacing

// Row r (0 = top) of character `c`: bit 4 is the leftmost column.
std::array<uint8_t, kGlyphHeight> glyph(char c);

// Width in pixels of `text` at `scale` (each font pixel drawn as scale x scale).
inline int text_width(const std::string& text, int scale) {
  return text.empty() ? 0 : (static_cast<int>(text.size()) * kGlyphAdvance - 1) * scale;
}
inline int text_height(int scale) { return kGlyphHeight * scale; }

}  // namespace stal3d::viz
