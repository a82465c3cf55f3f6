#pragma once
// Face winding: whether a mesh's faces are consistently oriented, and a consistent winding for
// the smoothers. PSM's curvature (face normals, the difference of vertex normals across a face)
// and the vertex normals of noise and bilateral filtering read the winding: a file whose faces
// disagree across edges (a common export defect) reads as noise there (the noisy fandisk with
// every other face reversed smoothed to Ev 0.22 e instead of 0.067 e). smooth() therefore works
// on a consistent winding and gives positions back; the faces a caller writes are its own.
// A consistently wound mesh is never changed (wound inward as a whole, it stays so: PSM reads
// only the line of each normal, though the robust variant's error estimate draws its Monte-Carlo
// probe along the normals, so its stop may fall elsewhere than for the outward file).

#include "engine/mesh.hpp"
#include "engine/types.hpp"

#include <cstdint>
#include <vector>

namespace psm {

/// Interior edges (two distinct faces, counted as edge_faces counts them: a face and its copies
/// once) that those two faces run in the same direction, plus the copies of a face (the same
/// three vertices) wound against it: 0 for a consistently wound mesh. Parallel, O(V + E).
Index misoriented_edges(const MeshView& mesh);

/// A consistent winding of a mesh's faces.
struct Orientation {
  Index misoriented_edges = 0;  ///< of the input (misoriented_edges())
  Index patches = 0;            ///< face sets joined through interior edges (when misoriented)
  Index nonorientable = 0;      ///< patches with no consistent winding (a Moebius strip)
  Index flipped = 0;            ///< faces the winding reverses
  std::vector<std::uint8_t> flip;  ///< #F, 1 where reversed; empty when flipped == 0
};

/// A mesh without misoriented edges keeps its winding (nothing flipped). Otherwise each patch of
/// faces joined through interior edges (two distinct faces; a copy of a face is no neighbour) is
/// wound by a breadth-first walk from its first face (index order), then given the winding most
/// of its faces have in the file (the fewer reversed; a tie keeps the first face's): a defect is
/// undone, and nested shells (a cavity wound into the cavity) keep their own. A patch with no
/// consistent winding gets the walk's winding the same way (where the walk closes against
/// itself is where its seam stays). A copy of a face is wound like the face it repeats. O(V + E)
/// (the walk is serial and deterministic; the neighbour table parallel).
Orientation consistent_orientation(const MeshView& mesh);

/// The triangles of `mesh` with the faces of o.flip reversed (corners 1 and 2 swapped).
std::vector<Index> oriented_triangles(const MeshView& mesh, const Orientation& o);

}  // namespace psm
