#pragma once
// One call from meshes to a finished figure: the same camera for every panel, an optional
// colour-mapped field with one range shared by all panels and its legend, labels above the
// panels. What `psm render` and the quality experiment call.

#include "engine/mesh.hpp"
#include "engine/types.hpp"
#include "render/camera.hpp"
#include "render/image.hpp"
#include "render/legend.hpp"
#include "render/raster.hpp"
#include "render/strip.hpp"

#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace psm::render {

enum class ColorBy {
  none,       ///< plain surface colour
  curvature,  ///< mean curvature, diverging map, range [-q, q] (q: range_quantile of |H|)
  error,      ///< distance to the reference surface, viridis, range [0, q]
};

/// Fit the camera to all meshes (their panels are then directly comparable) or to the first.
enum class FitTo { all, first };

struct FigureParams {
  CameraParams camera;  ///< per panel: camera.width x camera.height is the size of one panel
  RenderParams render;  ///< shading etc.; color_map and the range are set from `color`
  StripParams strip;
  /// width <= 0: the panels' span, at most 480 pixels.
  LegendParams legend{.width = 0, .bar_height = 14, .text_scale = 2};
  ColorBy color = ColorBy::none;
  FitTo fit = FitTo::all;
  /// Colour range in field units; default: shared_range() over all panels.
  std::optional<std::pair<double, double>> range;
  double range_quantile = 0.99;  ///< for the default range, (0, 1]
  bool show_legend = true;       ///< with a colour field
  /// With a colour field: raise render.ambient to at least 0.55 (diffuse = 1 - ambient) and turn
  /// the highlight off, so that shading does not darken colours into the low end of the map.
  bool soften_field_lighting = true;
};

struct Figure {
  Image image;
  Camera camera;                          ///< the camera every panel used
  std::pair<double, double> range{0, 1};  ///< the colour range used (when color != none)
  std::vector<RenderStats> stats;         ///< per panel
};

/// Renders each mesh into its own panel and composes the strip. A single mesh without a label
/// or legend gives just its panel (camera.width x camera.height pixels). `reference` is required
/// for ColorBy::error and must have faces; distances are to its surface (TriangleLocator).
/// labels: empty or one per mesh.
/// \throws InvalidInput for no meshes, a label count that does not match, ColorBy::error without
///         a reference, or invalid camera/render parameters or range.
Figure render_figure(const std::vector<MeshView>& meshes, const std::vector<std::string>& labels,
                     const FigureParams& params, const MeshView* reference = nullptr);

}  // namespace psm::render
