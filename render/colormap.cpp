// Colour maps as 9 stops each with linear interpolation between them. Viridis: the stops are
// samples of the published map (van der Walt and Smith, "A better default colormap for
// matplotlib", SciPy 2015; CC0) at t = k/8. Diverging: a blue-white-red ramp in the spirit of
// Moreland, "Diverging color maps for scientific visualization" (ISVC 2009), with a light but not
// pure white centre so the shading of flat regions stays visible.
#include "render/colormap.hpp"

#include <algorithm>
#include <cmath>

namespace psm::render {
namespace {

constexpr Rgb kViridis[9] = {{68, 1, 84},    {71, 45, 123},  {59, 82, 139},
                             {44, 114, 142}, {33, 145, 140}, {40, 174, 128},
                             {94, 201, 98},  {173, 220, 48}, {253, 231, 37}};

constexpr Rgb kDiverging[9] = {{33, 58, 150},   {58, 102, 190},  {118, 158, 218},
                               {185, 206, 236}, {240, 240, 240}, {243, 196, 176},
                               {226, 131, 104}, {196, 62, 50},   {140, 10, 30}};

std::uint8_t lerp(std::uint8_t a, std::uint8_t b, double f) {
  return std::uint8_t(std::lround(a + (double(b) - double(a)) * f));
}

}  // namespace

Rgb map_color(ColorMap map, double t) {
  if (std::isnan(t)) return kNoDataColor;
  const Rgb* stops = map == ColorMap::viridis ? kViridis : kDiverging;
  const double s = std::clamp(t, 0.0, 1.0) * 8.0;
  const int k = std::min(int(s), 7);
  const double f = s - k;
  const Rgb a = stops[k], b = stops[k + 1];
  return {lerp(a.r, b.r, f), lerp(a.g, b.g, f), lerp(a.b, b.b, f)};
}

bool parse_color_map(std::string_view name, ColorMap& out) {
  if (name == "viridis") {
    out = ColorMap::viridis;
    return true;
  }
  if (name == "diverging") {
    out = ColorMap::diverging;
    return true;
  }
  return false;
}

}  // namespace psm::render
