#pragma once
// Area-weighted vertex normal of a mesh view, gathered over the vertex's incident corners (so a
// parallel loop over vertices needs no atomics and gives the same bits for any thread count).

#include "engine/mesh.hpp"

#include <cmath>

namespace psm::detail {

/// Sum over the incident faces of i, in their sorted order, of (b - a) x (c - a): twice the
/// area-weighted normal, not normalised (zero for an isolated vertex or a fan of zero area).
inline void vertex_normal(const MeshView& m, Index i, double n[3]) {
  n[0] = n[1] = n[2] = 0;
  for (Index p = m.vf_offsets[i]; p < m.vf_offsets[i + 1]; ++p) {
    const std::size_t f = m.vf[p] / 3;
    const Index a = m.triangles[3 * f], b = m.triangles[3 * f + 1], c = m.triangles[3 * f + 2];
    const double ux = double(m.x[b]) - m.x[a], uy = double(m.y[b]) - m.y[a],
                 uz = double(m.z[b]) - m.z[a];
    const double vx = double(m.x[c]) - m.x[a], vy = double(m.y[c]) - m.y[a],
                 vz = double(m.z[c]) - m.z[a];
    n[0] += uy * vz - uz * vy;
    n[1] += uz * vx - ux * vz;
    n[2] += ux * vy - uy * vx;
  }
}

/// vertex_normal() scaled to unit length; false (n zero) if it has no length.
inline bool unit_vertex_normal(const MeshView& m, Index i, double n[3]) {
  vertex_normal(m, i, n);
  const double len = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
  if (!(len > 0) || !std::isfinite(len)) {
    n[0] = n[1] = n[2] = 0;
    return false;
  }
  n[0] /= len, n[1] /= len, n[2] /= len;
  return true;
}

}  // namespace psm::detail
