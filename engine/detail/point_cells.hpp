#pragma once
// Keys of points that follow the geometry: they do not depend on how the vertices are numbered,
// nor on moving the mesh or scaling it. A point's cell is floor((p - lo) / h), lo the lower
// corner of the bounding box of the mesh's used vertices and h = e / 16 (e the mean edge length),
// hashed with a seed. The risk estimate draws its probe's signs with them (risk.cpp), the noise
// estimate its planarity sample (noise_level.cpp).
//
// Scaling by a power of two keeps every cell exactly (p - lo, e and 16 / e all scale exactly);
// a translation or another scale keeps it but for a vertex that rounding puts on the other side
// of a cell's wall (the rounding of a coordinate, about 6e-8 of it, against a sixteenth of an
// edge: for a coordinate 1000 edges from the origin, about one chance in a thousand). Points in
// one cell (closer than e / 16: duplicates, seam copies, near-degenerate faces) share a key. A
// rotation gives other cells.

#include "engine/detail/random.hpp"
#include "engine/mesh.hpp"

#include <bit>
#include <cmath>
#include <cstdint>

namespace psm::detail {

class PointCells {
public:
  /// O(V + E), parallel (the bounding box and the mean edge length of `m`).
  explicit PointCells(const MeshView& m) {
    const BoundingBox b = bounding_box(m);
    for (int d = 0; d < 3; ++d) lo_[d] = std::isfinite(b.min[d]) ? b.min[d] : 0.0;
    const double e = mean_edge_length(m);
    inv_h_ = e > 0 && std::isfinite(16.0 / e) ? 16.0 / e : 0.0;
  }

  /// A 64-bit word of the cell of (x, y, z) (finite) for `seed`; without a length scale (no edge
  /// of positive length) the word of the coordinates' bits (point_word).
  std::uint64_t word(std::uint64_t seed, float x, float y, float z) const {
    if (inv_h_ == 0) return point_word(seed, x, y, z);
    auto cell = [&](float v, int d) {  // an integer-valued double; + 0.0 makes -0 +0
      return std::bit_cast<std::uint64_t>(std::floor((double(v) - lo_[d]) * inv_h_) + 0.0);
    };
    std::uint64_t h = mix64(seed + kGamma);
    h = mix64(h ^ cell(x, 0));
    h = mix64(h ^ (cell(y, 1) + kGamma));
    return mix64(h ^ (cell(z, 2) + 2 * kGamma));
  }

private:
  double lo_[3] = {0, 0, 0};
  double inv_h_ = 0;
};

}  // namespace psm::detail
