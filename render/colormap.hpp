#pragma once
// Colour maps for a per-vertex scalar: a perceptually uniform sequential map for magnitudes
// (errors) and a blue-white-red diverging map for signed values (curvature).

#include "render/image.hpp"

#include <string_view>

namespace psm::render {

enum class ColorMap {
  viridis,  ///< sequential, dark blue -> green -> yellow (van der Walt and Smith, matplotlib 2015)
  diverging,  ///< blue -> near-white at 0.5 -> red; put the value 0 at the middle of the range
};

/// Drawn where the scalar is NaN (no data: isolated vertices, failed estimates).
inline constexpr Rgb kNoDataColor{150, 150, 150};

/// The colour of t in [0, 1] (clamped; NaN gives kNoDataColor). Piecewise-linear between
/// 9 stops per map, so it is exact at t = k / 8. O(1).
Rgb map_color(ColorMap map, double t);

/// Sets `out` from "viridis" or "diverging"; returns false (out unchanged) for any other name.
bool parse_color_map(std::string_view name, ColorMap& out);

}  // namespace psm::render
