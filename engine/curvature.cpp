// Curvature tensor of a triangle mesh as two gathers per pass type, parallel and deterministic.
//
// Based on:
//   S. Rusinkiewicz, "Estimating Curvatures and Their Derivatives on Triangle Meshes", 3DPVT 2004
//     (per-face second fundamental form fitted to the normal differences along the edges, rotated
//     into each vertex frame and averaged with Voronoi corner weights);
//   N. Max, "Weights for Computing Vertex Normals from Facet Normals", JGT 4(2), 1999;
//   M. Meyer, M. Desbrun, P. Schroeder, A. Barr, "Discrete Differential-Geometry Operators for
//     Triangulated 2-Manifolds", VisMath 2002 (mixed Voronoi areas).
// Implemented from the formulas of SPEC section 2 (no code taken from other implementations).
//
// Passes, each a tbb::parallel_for in which an element writes only its own slot:
//   0. vertices: the positions packed (x, y, z, 1) for the gather of pass 1;
//   1. vertices: normal and tangent frame (SPEC 2.1, 2.3), gathered over the incident corners;
//   2. faces:    area, corner areas, second fundamental form, and its rotation into each corner
//                vertex's frame weighted by the corner area (SPEC 2.2, 2.4, 2.5);
//   3. vertices: sum over the incident corners, diagonalisation (SPEC 2.5, 2.6).
// No atomics, no scatter, fixed summation order: bitwise identical for any thread count.
#include "engine/curvature.hpp"

#include "engine/detail/curvature_kernels.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <string>

namespace psm {
namespace {

constexpr Index kGrain = 2048;  // elements per task: amortises scheduling, keeps both cores busy

template <class F>
void for_range(bool parallel, Index n, F&& f) {
  if (!parallel) {
    f(Index(0), n);
    return;
  }
  tbb::parallel_for(tbb::blocked_range<Index>(0, n, kGrain),
                    [&](const tbb::blocked_range<Index>& r) { f(r.begin(), r.end()); });
}

}  // namespace

struct CurvatureWorkspace::Impl {
  Buffer<Point4> packed;
  Buffer<detail::VertexFrame> frames;
  Buffer<detail::FaceRecord> faces;
};
CurvatureWorkspace::CurvatureWorkspace() : impl_(std::make_unique<Impl>()) {}
CurvatureWorkspace::~CurvatureWorkspace() = default;
CurvatureWorkspace::CurvatureWorkspace(CurvatureWorkspace&&) noexcept = default;
CurvatureWorkspace& CurvatureWorkspace::operator=(CurvatureWorkspace&&) noexcept = default;

namespace {

void run(const MeshView& topo, Span<const Real> x, Span<const Real> y, Span<const Real> z,
         CurvatureFields& out, CurvatureWorkspace& ws, bool parallel) {
  check_view("compute_curvature", topo);
  const Index nv = topo.num_vertices(), nf = topo.num_faces();
  if (x.size() != nv || y.size() != nv || z.size() != nv)
    throw InvalidInput("compute_curvature: x, y, z have " + std::to_string(x.size()) + ", " +
                       std::to_string(y.size()) + ", " + std::to_string(z.size()) +
                       " elements; the mesh has " + std::to_string(nv) + " vertices");
  out.resize(nv);
  // The kernels work in units of a power of two near the mean edge length (curvature_kernels.hpp).
  MeshView at = topo;
  at.x = x, at.y = y, at.z = z;
  const float s = detail::length_scale(mean_edge_length(at));
  const detail::Coords p{x.data(), y.data(), z.data()};
  CurvatureWorkspace::Impl& w = ws.impl();
  if (w.frames.size() != nv) w.frames = Buffer<detail::VertexFrame>(nv);
  if (w.faces.size() != nf) w.faces = Buffer<detail::FaceRecord>(nf);
  Buffer<detail::FaceRecord>& faces = w.faces;
  const bool stream = detail::stream_curvature_records(nv, nf);
  detail::FramesOut fo = w.frames.data();
  const detail::Frames fr = w.frames.data();
  if (w.packed.size() != nv) w.packed = Buffer<Point4>(nv);
  Point4* pk = w.packed.data();
  for_range(parallel, nv, [&](Index b, Index e) { detail::pack_range(p, b, e, pk, false); });
  for_range(parallel, nv,
            [&](Index b, Index e) { detail::frames_range(topo, p, pk, s, b, e, fo, stream); });
  for_range(parallel, nf, [&](Index b, Index e) {
    detail::faces_range(topo, fr, s, b, e, faces.data(), stream);
  });
  const detail::CurvatureOut o{out.nx.data(),  out.ny.data(),  out.nz.data(),  out.k1.data(),
                               out.k2.data(),  out.e1x.data(), out.e1y.data(), out.e1z.data(),
                               out.e2x.data(), out.e2y.data(), out.e2z.data(), out.point_area.data(),
                               out.flags.data()};
  for_range(parallel, nv, [&](Index b, Index e) {
    detail::curvature_range(topo, fr, faces.data(), s, b, e, o);
  });
}

}  // namespace

void CurvatureFields::resize(Index n) {
  for (auto* v : {&nx, &ny, &nz, &k1, &k2, &e1x, &e1y, &e1z, &e2x, &e2y, &e2z, &point_area})
    v->resize(n);
  flags.resize(n);
}

void compute_curvature(const MeshView& topo, Span<const Real> x, Span<const Real> y,
                       Span<const Real> z, CurvatureFields& out) {
  CurvatureWorkspace ws;
  run(topo, x, y, z, out, ws, true);
}

void compute_curvature(const MeshView& topo, Span<const Real> x, Span<const Real> y,
                       Span<const Real> z, CurvatureFields& out, CurvatureWorkspace& ws) {
  run(topo, x, y, z, out, ws, true);
}

CurvatureFields compute_curvature(const MeshView& mesh) {
  CurvatureFields out;
  CurvatureWorkspace ws;
  run(mesh, mesh.x, mesh.y, mesh.z, out, ws, true);
  return out;
}

namespace detail {
void compute_curvature_reference(const MeshView& topo, Span<const Real> x, Span<const Real> y,
                                 Span<const Real> z, CurvatureFields& out) {
  CurvatureWorkspace ws;
  run(topo, x, y, z, out, ws, false);
}
}  // namespace detail

}  // namespace psm
