#pragma once
// Face winding: whether a mesh's faces are consistently oriented, and the canonical winding the
// smoothers work on. PSM's curvature (face normals, the difference of vertex normals across a
// face), the vertex normals of noise and bilateral filtering, and the robust variant's error
// estimate read the winding: a file whose faces disagree across edges (a common export defect)
// reads as noise everywhere, and one wound inward as a whole gives the robust variant another
// Monte-Carlo draw than the same surface wound outward. smooth() therefore works on the
// canonical winding (below) and gives positions back; the faces a caller writes are its own.

#include "engine/mesh.hpp"
#include "engine/types.hpp"

#include <cstdint>
#include <vector>

namespace psm {

/// Interior edges (two distinct faces, kBoundary-style counting of mesh.hpp) that both faces
/// traverse in the same direction: 0 for a consistently wound mesh. Parallel, O(V + E).
Index misoriented_edges(const MeshView& mesh);

/// The canonical winding of a mesh's faces.
struct Orientation {
  Index misoriented_edges = 0;  ///< of the input (misoriented_edges())
  Index patches = 0;            ///< face sets joined through interior edges (when misoriented)
  Index nonorientable = 0;      ///< patches with no consistent winding (a Moebius strip)
  Index flipped = 0;            ///< faces the canonical winding reverses
  std::vector<std::uint8_t> flip;  ///< #F, 1 where reversed; empty when flipped == 0
};

/// The canonical winding: a consistently wound mesh keeps its winding, reversed as a whole when
/// its signed volume about its bounding box's centre is negative (wound inward); otherwise each
/// patch of faces joined through interior edges is wound like its first face (in index order) by
/// a breadth-first walk, then reversed as a whole when its signed volume is negative. A patch
/// with no consistent winding keeps what the walk reached. Deterministic (serial walk).
Orientation canonical_orientation(const MeshView& mesh);

/// The triangles of `mesh` with the faces of o.flip reversed (corners 1 and 2 swapped).
std::vector<Index> oriented_triangles(const MeshView& mesh, const Orientation& o);

}  // namespace psm
