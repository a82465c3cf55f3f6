#pragma once
// A tiny built-in bitmap font (printable ASCII, 5x7 glyphs with 2 descender rows) for panel
// labels and legend numbers, so figures need no font library.

#include "render/image.hpp"

#include <string_view>

namespace psm::render {

/// Size of one character cell at scale 1, in pixels: 5 glyph columns plus 1 of spacing, 9 glyph
/// rows (7 above the baseline, 2 descender) plus 1 of line gap.
inline constexpr int kGlyphCellWidth = 6;
inline constexpr int kGlyphCellHeight = 10;

/// Width and height in pixels of `text` drawn at `scale` (>= 1) on one line.
int text_width(std::string_view text, int scale);
int text_height(int scale);

/// Draws `text` with its cell's top-left corner at (x, y), each font pixel a scale x scale
/// block, clipped to the image. Characters outside printable ASCII are drawn as '?'.
void draw_text(Image& image, int x, int y, std::string_view text, Rgb color, int scale = 1);

}  // namespace psm::render
