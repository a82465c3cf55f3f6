#pragma once
// Spatial neighbour queries over a point set: a kd-tree (nanoflann, behind a PImpl so that only
// neighbors.cpp sees it) with radius search. Used by the NIM filter (nim.hpp) over face
// centroids; general enough for any "points within r of p" query.

#include "engine/types.hpp"

#include <array>
#include <memory>
#include <vector>

namespace psm {

/// A static kd-tree over points given as SoA coordinates.
///
/// The coordinates are copied at construction (the arrays may be freed afterwards). Queries are
/// const and thread-safe (each caller passes its own output vector). Results are deterministic:
/// the hit set is {i : |p_i - q|^2 < r^2} with distances in double (the tree is built serially,
/// so even a point within rounding of the sphere is decided the same way every time), returned
/// sorted by index, so sums over the hits in that order do not depend on the thread count.
class PointIndex {
 public:
  /// Builds the tree: O(N log N) time (serial), 12 bytes per point for the copy plus about 8 per
  /// point for the tree. x, y, z: #N each, finite. An empty set is valid (queries return nothing).
  /// \throws InvalidInput if the sizes differ or exceed 32-bit indices.
  PointIndex(Span<const Real> x, Span<const Real> y, Span<const Real> z);
  ~PointIndex();
  PointIndex(PointIndex&&) noexcept;
  PointIndex& operator=(PointIndex&&) noexcept;
  PointIndex(const PointIndex&) = delete;
  PointIndex& operator=(const PointIndex&) = delete;

  Index size() const;

  /// Indices of the points strictly within `radius` of `query` (|p_i - query| < radius), in
  /// increasing order, written to `out` (cleared first; its capacity is reused, so a caller that
  /// keeps one vector per thread does not allocate in steady state). radius <= 0 or NaN finds
  /// nothing. O(log N + hits) for well-spread points.
  void radius_search(const std::array<double, 3>& query, double radius,
                     std::vector<Index>& out) const;

 private:
  class Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace psm
