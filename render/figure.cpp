// Figure assembly: fields first (so the shared range is known), then one camera, then the panels.
#include "render/figure.hpp"

#include "engine/triangle_locator.hpp"
#include "render/fields.hpp"

#include <algorithm>
#include <cmath>
#include <memory>

namespace psm::render {

Figure render_figure(const std::vector<MeshView>& meshes, const std::vector<std::string>& labels,
                     const FigureParams& params, const MeshView* reference) {
  if (meshes.empty()) throw InvalidInput("render_figure: no meshes");
  if (!labels.empty() && labels.size() != meshes.size())
    throw InvalidInput("render_figure: " + std::to_string(labels.size()) + " labels for " +
                       std::to_string(meshes.size()) + " meshes");
  if (params.color == ColorBy::error && (!reference || reference->num_faces() == 0))
    throw InvalidInput("render_figure: colouring by error needs a reference mesh with faces");
  validate(params.camera);
  validate(params.render);
  if (params.range && !(std::isfinite(params.range->first) && std::isfinite(params.range->second) &&
                        params.range->first < params.range->second))
    throw InvalidInput("render_figure: colour range [" + std::to_string(params.range->first) +
                       ", " + std::to_string(params.range->second) +
                       "], expected finite values with min < max");

  std::vector<std::vector<double>> fields;
  if (params.color == ColorBy::error) {
    const TriangleLocator locator(*reference);
    for (const MeshView& m : meshes) fields.push_back(distance_field(m, locator));
  } else if (params.color == ColorBy::curvature) {
    for (const MeshView& m : meshes) fields.push_back(mean_curvature_field(m));
  }

  Figure fig;
  RenderParams rp = params.render;
  std::string title;
  if (params.color != ColorBy::none) {
    const bool signed_field = params.color == ColorBy::curvature;
    fig.range =
        params.range ? *params.range : shared_range(fields, params.range_quantile, signed_field);
    rp.color_map = signed_field ? ColorMap::diverging : ColorMap::viridis;
    rp.range_min = fig.range.first;
    rp.range_max = fig.range.second;
    if (params.soften_field_lighting) {
      rp.ambient = std::max(rp.ambient, 0.55);
      rp.diffuse = 1 - rp.ambient;
      rp.specular = 0;
    }
    title = signed_field ? "mean curvature (k1+k2)/2" : "distance to reference";
  }

  fig.camera = params.fit == FitTo::first ? fit_camera(meshes.front(), params.camera)
                                          : fit_camera(Span<const MeshView>(meshes), params.camera);
  std::vector<Image> panels;
  for (std::size_t k = 0; k < meshes.size(); ++k) {
    RenderStats s;
    panels.push_back(
        render_mesh(meshes[k], fig.camera, rp,
                    fields.empty() ? Span<const double>() : Span<const double>(fields[k]), &s));
    fig.stats.push_back(s);
  }

  Image legend;
  if (params.color != ColorBy::none && params.show_legend) {
    LegendParams lp = params.legend;
    if (lp.width <= 0) {
      // The panels' span (between the outer gaps), so the legend never widens the strip.
      const int n = int(meshes.size());
      const int span = n * params.camera.width + (n - 1) * std::max(params.strip.gap, 0);
      lp.width = std::min(span, 480);
    }
    legend = draw_legend(rp.color_map, rp.range_min, rp.range_max, title, lp);
  }
  const bool labelled =
      std::any_of(labels.begin(), labels.end(), [](const std::string& l) { return !l.empty(); });
  // A lone unlabelled panel is the picture itself: exactly camera.width x camera.height.
  fig.image = panels.size() == 1 && !labelled && legend.empty()
                  ? std::move(panels.front())
                  : compose_strip(panels, labels, legend, params.strip);
  return fig;
}

}  // namespace psm::render
