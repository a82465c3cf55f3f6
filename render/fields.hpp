#pragma once
// Per-vertex scalars worth colour-mapping on a smoothed mesh, and a robust shared range for a
// set of panels.

#include "engine/mesh.hpp"
#include "engine/triangle_locator.hpp"
#include "engine/types.hpp"

#include <utility>
#include <vector>

namespace psm::render {

/// Distance of each vertex of `mesh` to the surface of the reference in `locator` (exact closest
/// points, model units). Isolated vertices get NaN. #V values. O(V log F), parallel.
std::vector<double> distance_field(const MeshView& mesh, const TriangleLocator& locator);

/// Mean curvature (k1 + k2) / 2 per vertex (compute_curvature; 1 / model units, positive where
/// convex with outward normals). Vertices without an estimate get NaN. #V values.
std::vector<double> mean_curvature_field(const MeshView& mesh);

/// A colour range shared by several fields: [0, q] for magnitudes (symmetric = false: q is the
/// `quantile` of the pooled finite values, clamped at 0 from below) or [-q, q] for signed values
/// (symmetric = true: q is the quantile of the pooled |values|). A quantile below 1 keeps a few
/// outliers from washing the map out; they are drawn in the end colour. NaNs are ignored. When
/// q is 0 or no value is finite, the range is [0, 1] (or [-1, 1]), so it is always valid.
/// quantile in (0, 1]. O(total values).
/// \throws InvalidInput if quantile is outside (0, 1].
std::pair<double, double> shared_range(const std::vector<std::vector<double>>& fields,
                                       double quantile, bool symmetric);

}  // namespace psm::render
