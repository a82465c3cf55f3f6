// Colour-mapped fields: distances to a reference (the quantity Ev averages, Belyaev and Ohtake
// 2003) and mean curvature from the engine's estimate (Rusinkiewicz 2004).
#include "render/fields.hpp"

#include "engine/curvature.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

namespace psm::render {

std::vector<double> distance_field(const MeshView& mesh, const TriangleLocator& locator) {
  std::vector<double> out(mesh.num_vertices());
  locator.distances(mesh.x, mesh.y, mesh.z, out, mesh.vertex_flags);
  return out;
}

std::vector<double> mean_curvature_field(const MeshView& mesh) {
  const CurvatureFields c = compute_curvature(mesh);
  std::vector<double> out(mesh.num_vertices());
  for (Index i = 0; i < mesh.num_vertices(); ++i)
    out[i] = c.flags[i] ? std::numeric_limits<double>::quiet_NaN()
                        : 0.5 * (double(c.k1[i]) + double(c.k2[i]));
  return out;
}

std::pair<double, double> shared_range(const std::vector<std::vector<double>>& fields,
                                       double quantile, bool symmetric) {
  if (!(quantile > 0 && quantile <= 1))
    throw InvalidInput("shared_range: quantile " + std::to_string(quantile) + ", expected (0, 1]");
  std::vector<double> pooled;
  for (const auto& f : fields)
    for (const double v : f)
      if (std::isfinite(v)) pooled.push_back(symmetric ? std::abs(v) : std::max(v, 0.0));
  double q = 0;
  if (!pooled.empty()) {
    // The k-th smallest value, k = ceil(quantile * n) - 1: nth_element is exact and needs no sort.
    const auto k = std::size_t(std::max(0.0, std::ceil(quantile * double(pooled.size())) - 1));
    std::nth_element(pooled.begin(), pooled.begin() + std::ptrdiff_t(k), pooled.end());
    q = pooled[k];
  }
  if (!(q > 0)) q = 1;
  return symmetric ? std::pair{-q, q} : std::pair{0.0, q};
}

}  // namespace psm::render
