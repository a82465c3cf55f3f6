#pragma once
// Per-vertex normals, point areas, principal curvatures and principal directions of a triangle
// mesh (Rusinkiewicz 2004, as fixed in SPEC section 2), into caller-visible SoA arrays.
//
// Sign convention: the shape operator is dN/dx with the mesh's vertex normals, so with outward
// normals a convex region has positive curvature (a sphere of radius r: k1 = k2 = +1/r). k1 >= k2
// (signed); e1 is the direction of k1, e2 = N x e1, and (e1, e2, N) is orthonormal. The smoother
// uses |k| only, so the orientation of the mesh does not change its result.

#include "engine/buffer.hpp"
#include "engine/mesh.hpp"
#include "engine/types.hpp"

#include <cstdint>
#include <memory>

namespace psm {

/// Why a vertex has no curvature (bits of CurvatureFields::flags). A flagged vertex has all of
/// its fields set to 0 (normal, curvatures, directions; point_area is kept when known).
enum CurvatureFlag : std::uint8_t {
  kCurvatureIsolated = 1,   ///< used by no face
  kCurvatureNoArea = 2,     ///< its incident faces have zero total area, or the normal is 0
  kCurvatureNonFinite = 4,  ///< the estimate overflowed or is NaN (e.g. extreme coordinates)
};

/// Per-vertex curvature estimate, SoA, #V entries each (Buffer: a std::vector, see buffer.hpp).
/// Units: curvatures in 1 / (mesh length), point_area in (mesh length)^2, unit vectors.
struct CurvatureFields {
  Buffer<Real> nx, ny, nz;      ///< vertex normal (Max 1999 weights), unit or 0
  Buffer<Real> k1, k2;          ///< principal curvatures, k1 >= k2
  Buffer<Real> e1x, e1y, e1z;   ///< principal direction of k1 (unit, tangent)
  Buffer<Real> e2x, e2y, e2z;   ///< e2 = N x e1
  Buffer<Real> point_area;      ///< Voronoi point area P_i (sum of the corner areas)
  Buffer<std::uint8_t> flags;   ///< CurvatureFlag bits; 0 = valid estimate

  /// Resizes every array to n (no-op when already that size).
  void resize(Index n);
  Index size() const { return Index(k1.size()); }
};

/// Curvature at the positions x, y, z (#V each) of a mesh whose topology is `topo` (its own
/// topo.x/y/z are not read). The smoother calls this with the positions of each iteration.
/// A vertex pass, a face pass and a vertex pass, each a tbb::parallel_for in which every face or
/// vertex writes only its own slot, summing in the fixed (sorted) CSR order: the result is bitwise
/// identical for any thread count. `out` is resized to #V. O(V + F) time, 64 bytes per face and
/// 64 bytes per vertex of scratch. Float arithmetic in units of a power of two near the mean edge
/// length, so the estimate behaves alike at any coordinate scale.
/// Degenerate input: a zero-area face contributes nothing; isolated vertices and vertices whose
/// estimate is not finite are flagged (see CurvatureFlag) with zero fields.
/// \throws InvalidInput if x, y, z do not have topo.num_vertices() elements.
void compute_curvature(const MeshView& topo, Span<const Real> x, Span<const Real> y,
                       Span<const Real> z, CurvatureFields& out);

/// Scratch of compute_curvature (the vertex frames and face records: 64 bytes per vertex and 64
/// per face). Passing the same workspace to repeated calls reuses them instead of allocating and
/// faulting in fresh pages every call (measured at 1M vertices, 2 threads: 15% of a call went to
/// the kernel clearing new pages). Holds nothing between calls that affects the result; any mesh.
class CurvatureWorkspace {
public:
  CurvatureWorkspace();
  ~CurvatureWorkspace();
  CurvatureWorkspace(CurvatureWorkspace&&) noexcept;
  CurvatureWorkspace& operator=(CurvatureWorkspace&&) noexcept;
  struct Impl;
  Impl& impl() { return *impl_; }

private:
  std::unique_ptr<Impl> impl_;
};

/// compute_curvature with reused scratch: the same result, bit for bit.
void compute_curvature(const MeshView& topo, Span<const Real> x, Span<const Real> y,
                       Span<const Real> z, CurvatureFields& out, CurvatureWorkspace& ws);

/// Curvature of the mesh at its own positions (mesh.x, mesh.y, mesh.z).
CurvatureFields compute_curvature(const MeshView& mesh);

}  // namespace psm
