#pragma once
// Seams: boundary vertices at exactly the position of another boundary vertex, the copies an
// export makes where texture coordinates or normals differ on the two sides of an edge (an OBJ
// of a textured scan). The mesh then has a boundary along each seam, which Boundary::fixed keeps
// noisy; welding the copies for smoothing closes it. Exact equality only (the copies are the
// same numbers in the file), so no tolerance has to suit every mesh.

#include "engine/mesh.hpp"
#include "engine/types.hpp"

#include <vector>

namespace psm {

/// For every vertex, the vertex it is welded to: the smallest index among the boundary vertices
/// (kBoundary) at bitwise the same position (-0 and +0 alike), else itself (interior and
/// isolated vertices always). `copies`, when given, receives how many vertices map elsewhere.
/// Parallel sort of the boundary vertices: O(B log B), deterministic.
std::vector<Index> seam_representatives(const MeshView& mesh, Index* copies = nullptr);

/// The mesh's triangles with each corner replaced by its representative, without the triangles
/// that repeat a vertex once welded (a sliver across a seam); `kept`, when given, receives the
/// face index of each triangle returned.
std::vector<Index> welded_triangles(const MeshView& mesh, const std::vector<Index>& rep,
                                    std::vector<Index>* kept = nullptr);

}  // namespace psm
