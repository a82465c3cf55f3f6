#pragma once
// Exact closest points on a triangle mesh: the point-triangle primitive and a query structure
// over all triangles of a mesh (a kd-tree over triangle centroids plus an exact test). Used by
// the evaluation metrics (metrics.hpp) for Ev and the Hausdorff distance.

#include <array>
#include <cstdint>
#include <limits>
#include <memory>

#include "engine/mesh.hpp"
#include "engine/types.hpp"

namespace psm {

using Point3 = std::array<double, 3>;

/// Closest point of a triangle to a query point.
struct TriangleClosest {
  Point3 point{};               ///< the closest point of the triangle (on it, incl. its edges)
  double distance_squared = 0;  ///< |p - point|^2
};

/// Exact closest point of the triangle (a, b, c) to p, in double.
/// If p projects into the triangle, the closest point is that projection; otherwise it lies on
/// the boundary and is the nearest of the three segment closest points. Degenerate triangles
/// (collinear or coincident corners) and slivers with |(b-a) x (c-a)| <= 1e-8 (longest edge)^2
/// are taken as their three edges (segments; a zero-length segment is a point), so the result is
/// always a point of the triangle's closure and never NaN for finite input. Accuracy: rounding
/// only (~1e-16 of the coordinates) for well-shaped triangles, at worst ~1e-8 longest edge for
/// slivers; exactly 0 when p is a corner. O(1).
TriangleClosest closest_point_on_triangle(const Point3& p, const Point3& a, const Point3& b,
                                          const Point3& c);

/// Closest-point queries against the triangles of a mesh.
///
/// Built once over a mesh (the positions and triangles are copied: the mesh may be destroyed
/// afterwards). A query returns the exact closest point over all triangles: the kd-tree over
/// centroids only proposes candidates, and the search radius guarantees the closest triangle is
/// among them (a triangle whose closest point is within d of p has its centroid within d + R of
/// p, R the largest centroid-to-corner distance; triangles are grouped by R so one large
/// triangle does not widen the search for all). The distance returned is therefore exactly the
/// minimum of closest_point_on_triangle over all faces, bit for bit.
///
/// Queries are const and thread-safe; results do not depend on the thread count.
class TriangleLocator {
public:
  /// The closest point of the surface to a query point.
  struct Hit {
    Point3 point{};                                             ///< closest point on the surface
    double distance = std::numeric_limits<double>::infinity();  ///< |p - point|, model units
    Index face = std::numeric_limits<Index>::max();  ///< a face attaining it (the smallest index
                                                     ///< among ties); Index(-1) if no faces
  };

  /// Indexes every face of `mesh` (zero-area faces included: they act as segments or points).
  /// O(F log F) time, about 90 bytes per face. A mesh without faces gives an empty locator whose
  /// queries return an infinite distance. \throws InvalidInput if a face has a corner whose
  /// coordinates are not all finite.
  explicit TriangleLocator(const MeshView& mesh);
  ~TriangleLocator();
  TriangleLocator(TriangleLocator&&) noexcept;
  TriangleLocator& operator=(TriangleLocator&&) noexcept;
  TriangleLocator(const TriangleLocator&) = delete;
  TriangleLocator& operator=(const TriangleLocator&) = delete;

  Index num_faces() const;

  /// Exact closest point of the surface to p. O(log F) for well-shaped meshes.
  Hit closest(const Point3& p) const;

  /// Distances of many points to the surface, in parallel: out[i] = closest({x[i], y[i], z[i]})
  /// .distance, and faces[i] its .face when `faces` is given. With vertex_flags given (the points
  /// are a mesh's vertices), points flagged kIsolated are not queried and get NaN (and face
  /// Index(-1)): they are not part of that mesh's surface.
  /// x, y, z, out: #P each; vertex_flags, faces: #P or empty.
  /// \throws InvalidInput if the sizes differ.
  void distances(Span<const Real> x, Span<const Real> y, Span<const Real> z, Span<double> out,
                 Span<const std::uint8_t> vertex_flags = {}, Span<Index> faces = {}) const;

private:
  class Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace psm
