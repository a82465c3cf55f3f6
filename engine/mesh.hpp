#pragma once
// The one mesh type of psm: SoA positions, a flat triangle array and CSR adjacency built once.
//
// Layout (shapes in libigl style):
//   x, y, z         #V each            positions (float32, see types.hpp)
//   triangles       #F*3               corner c = 3f + k is corner k of face f
//   vv_offsets      #V+1               ring of i: vv[vv_offsets[i] .. vv_offsets[i+1]), sorted, unique,
//   vv              #E2 (= 2 #edges)   no self-loops. A "CSR entry" is a slot of vv: edge i -> j.
//   edge_faces      #E2                number of faces containing edge i-j (1: boundary, 2: interior,
//                                      > 2: non-manifold); a face that repeats the vertices of
//                                      another (either orientation) is not counted again
//   vf_offsets      #V+1               incident corners of i: vf[vf_offsets[i] .. vf_offsets[i+1]),
//   vf              #C (= 3 #F)        sorted; each is a corner index c (face c/3, local corner c%3)
//   vf_slots        #C*2               for incident corner c of i (at vf position p): the vv slots
//                                      of the face's next and previous corners, vf_slots[2p], [2p+1]
//   vertex_flags    #V                 bit set of VertexFlag
//
// Everything a smoothing kernel needs per vertex is a contiguous range of these arrays, so every
// kernel runs over a vertex range with no other state (one partition of a distributed mesh is a
// Mesh whose halo vertices are pinned). Built by a count / prefix sum / scatter of the corners,
// then per vertex in parallel (its sorted ring from its corners): the arrays are identical for
// any thread count.

#include "engine/buffer.hpp"
#include "engine/types.hpp"

#include <cstddef>
#include <vector>

namespace psm {

/// Per-vertex topology flags (bits of Mesh::vertex_flags).
enum VertexFlag : std::uint8_t {
  kBoundary = 1,     ///< on an edge used by exactly one face (edge_faces: duplicates once)
  kNonManifold = 2,  ///< on a non-manifold edge, or its faces form more than one fan (bow-tie)
  kIsolated = 4,     ///< used by no face
};
/// The vertices Boundary::fixed keeps: on a boundary, or where the surface around the vertex is
/// not one disk (non-manifold: a fin's edge, a bow-tie), whose ring mixes sheets that smoothing
/// would pull into each other.
constexpr std::uint8_t kFixedByBoundaryRule = kBoundary | kNonManifold;

/// Owning mesh; built once, read-only while smoothing. Arrays are Buffer<T> (a std::vector
/// without zero fill, on huge pages: buffer.hpp); copy out with `std::vector<T>(b.begin(), b.end())`.
struct Mesh {
  Buffer<Real> x, y, z;
  Buffer<Index> triangles;
  Buffer<Index> vv_offsets, vv, edge_faces;
  Buffer<Index> vf_offsets, vf, vf_slots;
  Buffer<std::uint8_t> vertex_flags;

  Index num_vertices() const { return Index(x.size()); }
  Index num_faces() const { return Index(triangles.size() / 3); }
};

/// Non-owning, read-only view of a Mesh: what algorithms take. Cheap to copy.
struct MeshView {
  Span<const Real> x, y, z;
  Span<const Index> triangles;
  Span<const Index> vv_offsets, vv, edge_faces;
  Span<const Index> vf_offsets, vf, vf_slots;
  Span<const std::uint8_t> vertex_flags;

  Index num_vertices() const { return Index(x.size()); }
  Index num_faces() const { return Index(triangles.size() / 3); }
};

MeshView view(const Mesh& mesh);

/// Builds the CSR adjacency of an indexed triangle set (the arrays are copied into the Mesh).
/// O(V + F) work, in parallel per vertex after a serial count and scatter of the corners; about
/// 4 x 4 bytes per corner and 2 x 4 per directed edge.
/// x, y, z: #V each; triangles: #F*3.
/// Faces that repeat a vertex index are rejected (they have no area and no well-defined edges);
/// zero-area faces with three distinct indices are kept (they contribute nothing to areas).
/// \throws InvalidInput naming the face or vertex: sizes differ, #F*3 or #V exceeds 32-bit
///         indices, an index is out of range, a face has fewer than 3 distinct indices,
///         a coordinate is NaN or infinite.
Mesh build_mesh(Span<const Real> x, Span<const Real> y, Span<const Real> z,
                Span<const Index> triangles);
/// Same, for braced lists and temporaries (`build_mesh({0, 1, 0}, ...)`).
inline Mesh build_mesh(const std::vector<Real>& x, const std::vector<Real>& y,
                       const std::vector<Real>& z, const std::vector<Index>& triangles) {
  return build_mesh(Span<const Real>(x), Span<const Real>(y), Span<const Real>(z),
                    Span<const Index>(triangles));
}

/// Rebuilds `mesh` with new positions but the same connectivity (no adjacency work).
/// \throws InvalidInput if the sizes differ from mesh.num_vertices() or a coordinate is non-finite.
void set_positions(Mesh& mesh, Span<const Real> x, Span<const Real> y, Span<const Real> z);

/// Axis-aligned bounding box of the vertices used by faces (all vertices if there are no faces).
struct BoundingBox {
  double min[3] = {0, 0, 0};
  double max[3] = {0, 0, 0};
  double diagonal() const;
};

/// Derived quantities (psm info). All O(V + F), parallel, deterministic.
struct MeshStats {
  Index vertices = 0, faces = 0, edges = 0;
  double mean_edge = 0;              ///< mean length over unique edges (0 when there are none)
  BoundingBox bbox;
  Index boundary_edges = 0;          ///< edges used by exactly one face
  Index boundary_loops = 0;          ///< closed walks of boundary edges (see boundary_loops())
  Index nonmanifold_edges = 0;       ///< edges used by more than two faces
  Index nonmanifold_vertices = 0;    ///< vertices flagged kNonManifold
  Index isolated_vertices = 0;       ///< vertices used by no face
  Index degenerate_faces = 0;        ///< faces of zero area (collinear or coincident corners)
  Index components = 0;              ///< connected components of faces (isolated vertices excluded)
};

/// InvalidInput naming `who` unless the view's arrays agree in size with each other, as
/// build_mesh() makes them (O(1)). Every function of the library taking a MeshView calls it
/// first (but find_slot), so a hand-assembled view fails there rather than reading past an array.
void check_view(const char* who, const MeshView& mesh);

MeshStats mesh_stats(const MeshView& mesh);

/// Mean length of the unique edges (each edge counted once), in double. 0 with no edges.
double mean_edge_length(const MeshView& mesh);

BoundingBox bounding_box(const MeshView& mesh);

/// Boundary loops as vertex sequences, each starting at its smallest vertex index, sorted by that
/// vertex. A boundary vertex with more than two boundary edges (pinched boundary) starts/ends
/// several walks; every boundary edge appears in exactly one loop.
std::vector<std::vector<Index>> boundary_loops(const MeshView& mesh);

/// Connected components of the vertex graph (faces connect their vertices): for each vertex the
/// number of its component, 0, 1, ... in the order of each component's smallest vertex index; an
/// isolated vertex is a component of its own. `count`, when given, receives the number of
/// components. O(V + E), serial.
std::vector<Index> component_labels(const MeshView& mesh, Index* count = nullptr);

/// Face indices whose area is zero (|e0 x e1| == 0 in double).
std::vector<Index> degenerate_faces(const MeshView& mesh);

/// Unit area-weighted vertex normals: for each vertex the sum over its incident faces of
/// (b - a) x (c - a), scaled to unit length (the normal psm's smoothers and noise model read),
/// into nx, ny, nz (#V each); 0, 0, 0 where it has no length (an isolated vertex, a fan of zero
/// area). Parallel, O(V + F); the same bits for any thread count.
/// \throws InvalidInput if a span's size differs from mesh.num_vertices().
void vertex_normals(const MeshView& mesh, Span<float> nx, Span<float> ny, Span<float> nz);
/// The same in double (the float version rounds these).
void vertex_normals(const MeshView& mesh, Span<double> nx, Span<double> ny, Span<double> nz);

/// The vv slot of neighbour j in the ring of i, or Index(-1). O(log deg); unchecked (i < #V,
/// a view that passes check_view()).
Index find_slot(const MeshView& mesh, Index i, Index j);

}  // namespace psm
