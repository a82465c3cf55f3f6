#pragma once
// A locality-improving vertex order. The update gathers each vertex's ring; when ring neighbours
// are far apart in memory (a shuffled or merged scan), every gather misses the cache and an
// iteration costs several times more. Sorting vertices along a Morton (Z-order) curve of their
// positions puts neighbours next to each other; smooth() does it internally when the input's
// order is poor and undoes it on output (SmoothParams::reorder).
#include "engine/mesh.hpp"
#include "engine/types.hpp"

#include <vector>

namespace psm {

/// Vertices sorted along a Morton curve of their positions (quantised to 2^21 cells per axis of
/// the bounding box; ties by index): order[n] is the old index of new vertex n. Deterministic;
/// parallel.
std::vector<Index> spatial_order(Span<const Real> x, Span<const Real> y, Span<const Real> z);

/// The fraction of ring entries (i, j) with |i - j| > window: 0 for a perfectly local order,
/// near 1 for a shuffled one. A window of 16384 vertices is about 200 kB of positions (L2).
double far_neighbour_fraction(const MeshView& mesh, Index window = 16384);

/// A mesh renumbered: new vertex n is old vertex order[n]; faces renumbered and sorted by their
/// lowest new vertex (ties by old index), each face's corners kept in their cyclic order.
struct Reordered {
  Mesh mesh;
  std::vector<Index> order;       ///< new vertex -> old vertex
  std::vector<Index> face_order;  ///< new face -> old face
};

/// \throws InvalidInput if `order` is not a permutation of the vertices.
Reordered reorder(const MeshView& mesh, std::vector<Index> order);

}  // namespace psm
