#pragma once
// A colour-bar legend: a title, a horizontal gradient of the map and the values at its ends and
// middle, drawn with the built-in font.

#include "render/colormap.hpp"
#include "render/image.hpp"

#include <string>

namespace psm::render {

struct LegendParams {
  int width = 360;      ///< pixels, >= 40 (the bar is this wide minus the space for end labels)
  int bar_height = 12;  ///< pixels, >= 1
  int text_scale = 1;   ///< font scale, >= 1
  Rgb text_color{30, 30, 30};
  Rgb background = kWhite;
};

/// A legend for `map` over [lo, hi] (lo < hi) with `title` above the bar, numbers below it in
/// 3 significant digits. Height: two text lines plus the bar and a few pixels of padding.
Image draw_legend(ColorMap map, double lo, double hi, const std::string& title,
                  const LegendParams& params = {});

}  // namespace psm::render
