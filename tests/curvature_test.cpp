// Curvature estimate (engine/curvature.hpp; Rusinkiewicz 2004 as SPEC section 2): analytic
// shapes with known principal curvatures and directions, degenerate input, determinism.
#include "engine/curvature.hpp"

#include "engine/detail/curvature_kernels.hpp"
#include "engine/detail/transpose.hpp"
#include "shapes.hpp"

#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <numbers>
#include <vector>

namespace {

using psm::CurvatureFields;
using psm::Index;
using psm::Real;
namespace shapes = psm::shapes;

CurvatureFields curvature_of(const psm::Mesh& m) { return psm::compute_curvature(psm::view(m)); }

double dot3(double ax, double ay, double az, double bx, double by, double bz) {
  return ax * bx + ay * by + az * bz;
}

// k1 = k2 = 1/r everywhere on a fine icosphere, for radii across 4 orders of magnitude (the
// estimate is scale-covariant); normals radial; point areas add up to the sphere's area.
TEST(Curvature, SphereHasCurvatureOneOverR) {
  for (const double r : {0.01, 1.0, 250.0}) {
    const psm::Mesh m = shapes::mesh(shapes::icosphere(5, r));
    const CurvatureFields c = curvature_of(m);
    double worst = 0, area = 0, worst_normal = 1;
    for (Index i = 0; i < m.num_vertices(); ++i) {
      ASSERT_EQ(c.flags[i], 0) << "vertex " << i;
      worst = std::max({worst, std::abs(c.k1[i] * r - 1), std::abs(c.k2[i] * r - 1)});
      area += c.point_area[i];
      const double len = std::sqrt(dot3(m.x[i], m.y[i], m.z[i], m.x[i], m.y[i], m.z[i]));
      worst_normal = std::min(worst_normal, dot3(c.nx[i], c.ny[i], c.nz[i], m.x[i], m.y[i], m.z[i]) / len);
    }
    std::printf("[ sphere r=%g ] max |k r - 1| = %.5f, normal cos >= %.7f\n", r, worst, worst_normal);
    EXPECT_LT(worst, 0.02) << "r = " << r;
    EXPECT_GT(worst_normal, 0.9999) << "r = " << r;
    // Inscribed polyhedron: slightly less than 4 pi r^2.
    EXPECT_NEAR(area / (4 * std::numbers::pi * r * r), 1.0, 0.01) << "r = " << r;
  }
}

// Open cylinder: k1 = 1/r around, k2 = 0 along the axis; e1 circumferential, e2 axial. Checked on
// the middle half of the height (the boundary rows see one-sided rings).
TEST(Curvature, CylinderPrincipalCurvaturesAndDirections) {
  for (const double r : {0.5, 3.0}) {
    const int nu = 64;
    const double h = 2 * std::numbers::pi * r;  // square-ish cells: nz = nu / 2 rows over h / 2...
    const psm::Mesh m = shapes::mesh(shapes::cylinder(r, h, nu, nu));
    const CurvatureFields c = curvature_of(m);
    double worst_k1 = 0, worst_k2 = 0, worst_e1 = 1, worst_e2 = 1;
    int checked = 0;
    for (Index i = 0; i < m.num_vertices(); ++i) {
      if (m.z[i] < 0.25 * h || m.z[i] > 0.75 * h) continue;
      ++checked;
      const double len = std::hypot(double(m.x[i]), double(m.y[i]));
      const double tx = -m.y[i] / len, ty = m.x[i] / len;  // circumferential unit vector
      worst_k1 = std::max(worst_k1, std::abs(c.k1[i] * r - 1));
      worst_k2 = std::max(worst_k2, std::abs(c.k2[i] * r));
      worst_e1 = std::min(worst_e1, std::abs(dot3(c.e1x[i], c.e1y[i], c.e1z[i], tx, ty, 0)));
      worst_e2 = std::min(worst_e2, std::abs(double(c.e2z[i])));
    }
    std::printf("[ cylinder r=%g ] max |k1 r - 1| = %.5f, max |k2 r| = %.5f, |e1.t| >= %.6f, "
                "|e2.z| >= %.6f (%d vertices)\n",
                r, worst_k1, worst_k2, worst_e1, worst_e2, checked);
    ASSERT_GT(checked, 100);
    EXPECT_LT(worst_k1, 0.02);
    EXPECT_LT(worst_k2, 0.02);
    EXPECT_GT(worst_e1, 0.999);
    EXPECT_GT(worst_e2, 0.999);
  }
}

// A plane, also with its vertices moved within the plane: zero curvature, normal +z.
TEST(Curvature, PlaneIsFlat) {
  shapes::Soup s = shapes::plane(24);
  for (Index i = 0; i < s.num_vertices(); ++i) {  // in-plane jitter only (z stays 0)
    s.x[i] += Real(0.3 / 24 * shapes::hash_unit(7, 2 * i));
    s.y[i] += Real(0.3 / 24 * shapes::hash_unit(7, 2 * i + 1));
  }
  const psm::Mesh m = shapes::mesh(std::move(s));
  const CurvatureFields c = curvature_of(m);
  for (Index i = 0; i < m.num_vertices(); ++i) {
    ASSERT_EQ(c.flags[i], 0);
    EXPECT_EQ(c.k1[i], 0) << i;
    EXPECT_EQ(c.k2[i], 0) << i;
    EXPECT_NEAR(c.nz[i], 1, 1e-6) << i;
  }
}

// Torus (R, r): k1 = 1/r around the tube (direction d/dv), k2 = cos v / (R + r cos v) around the
// axis (direction d/du); negative on the inner side. Sampled over the whole (u, v) grid.
TEST(Curvature, TorusPrincipalCurvaturesAndDirections) {
  const double R = 1.0, r = 0.3;
  const int nu = 240, nv = 72;
  const psm::Mesh m = shapes::mesh(shapes::torus(R, r, nu, nv));
  const CurvatureFields c = curvature_of(m);
  double worst_k1 = 0, worst_k2 = 0, worst_e1 = 1, worst_e2 = 1;
  int checked = 0;
  for (Index idx = 0; idx < m.num_vertices(); idx += 7) {
    const int i = int(idx) / nv, j = int(idx) % nv;
    const double u = 2 * std::numbers::pi * i / nu, v = 2 * std::numbers::pi * j / nv;
    const double k2 = std::cos(v) / (R + r * std::cos(v));
    // d/dv (tube direction) and d/du (around the axis), unit.
    const double tvx = -std::sin(v) * std::cos(u), tvy = -std::sin(v) * std::sin(u),
                 tvz = std::cos(v);
    const double tux = -std::sin(u), tuy = std::cos(u);
    ASSERT_EQ(c.flags[idx], 0);
    worst_k1 = std::max(worst_k1, std::abs(c.k1[idx] * r - 1));
    worst_k2 = std::max(worst_k2, std::abs(c.k2[idx] - k2) * r);  // relative to 1/r
    worst_e1 = std::min(worst_e1, std::abs(dot3(c.e1x[idx], c.e1y[idx], c.e1z[idx], tvx, tvy, tvz)));
    worst_e2 = std::min(worst_e2, std::abs(dot3(c.e2x[idx], c.e2y[idx], c.e2z[idx], tux, tuy, 0)));
    ++checked;
  }
  std::printf("[ torus R=%g r=%g ] max |k1 r - 1| = %.5f, max |k2 - k2*| r = %.5f, |e1.dv| >= "
              "%.6f, |e2.du| >= %.6f (%d samples)\n",
              R, r, worst_k1, worst_k2, worst_e1, worst_e2, checked);
  EXPECT_LT(worst_k1, 0.02);
  EXPECT_LT(worst_k2, 0.02);
  EXPECT_GT(worst_e1, 0.999);
  EXPECT_GT(worst_e2, 0.999);
}

// The frame is orthonormal and right-handed, k1 >= k2, on a noisy shape too.
TEST(Curvature, FrameIsOrthonormalOnNoisyMesh) {
  shapes::Soup s = shapes::torus(1.0, 0.4, 64, 32);
  shapes::jitter(s, 0.01, 3);
  const psm::Mesh m = shapes::mesh(std::move(s));
  const CurvatureFields c = curvature_of(m);
  for (Index i = 0; i < m.num_vertices(); ++i) {
    ASSERT_EQ(c.flags[i], 0);
    EXPECT_GE(c.k1[i], c.k2[i]);
    const double n[3] = {c.nx[i], c.ny[i], c.nz[i]}, a[3] = {c.e1x[i], c.e1y[i], c.e1z[i]},
                 b[3] = {c.e2x[i], c.e2y[i], c.e2z[i]};
    EXPECT_NEAR(dot3(n[0], n[1], n[2], n[0], n[1], n[2]), 1, 1e-5);
    EXPECT_NEAR(dot3(a[0], a[1], a[2], a[0], a[1], a[2]), 1, 1e-5);
    EXPECT_NEAR(dot3(b[0], b[1], b[2], b[0], b[1], b[2]), 1, 1e-5);
    EXPECT_NEAR(dot3(a[0], a[1], a[2], n[0], n[1], n[2]), 0, 1e-5);
    EXPECT_NEAR(dot3(a[0], a[1], a[2], b[0], b[1], b[2]), 0, 1e-5);
    // e2 = N x e1, every component (so also e2 . N = 0)
    EXPECT_NEAR(n[1] * a[2] - n[2] * a[1], b[0], 1e-5);
    EXPECT_NEAR(n[2] * a[0] - n[0] * a[2], b[1], 1e-5);
    EXPECT_NEAR(n[0] * a[1] - n[1] * a[0], b[2], 1e-5);
    EXPECT_NEAR(dot3(b[0], b[1], b[2], n[0], n[1], n[2]), 0, 1e-5);
  }
}

// Positions are an explicit input, separate from the topology: curvature of moved positions on
// the old topology equals the curvature of a mesh built at those positions.
TEST(Curvature, PositionsAreSeparateFromTopology) {
  const psm::Mesh m = shapes::mesh(shapes::icosphere(3, 1.0));
  std::vector<Real> x(m.x.begin(), m.x.end()), y(m.y.begin(), m.y.end()),
      z(m.z.begin(), m.z.end());
  for (auto& v : x) v *= 2;
  for (auto& v : y) v *= 2;
  for (auto& v : z) v *= 2;
  CurvatureFields a;
  psm::compute_curvature(psm::view(m), x, y, z, a);
  const CurvatureFields b = curvature_of(shapes::mesh(shapes::icosphere(3, 2.0)));
  for (Index i = 0; i < m.num_vertices(); ++i) EXPECT_NEAR(a.k1[i], b.k1[i], 1e-6) << i;
  EXPECT_NEAR(a.k1[0], 0.5, 0.02);
  std::vector<Real> shorter(3);
  EXPECT_THROW(psm::compute_curvature(psm::view(m), shorter, y, z, a), psm::InvalidInput);
}

// Degenerate input: an isolated vertex (flagged, all zero), zero-area faces (they contribute
// nothing: the other vertices' fields are bitwise unchanged), duplicate faces, a bow-tie.
TEST(Curvature, DegenerateInputStaysFinite) {
  shapes::Soup s = shapes::icosphere(2, 1.0);
  const CurvatureFields clean = curvature_of(shapes::mesh(s));
  const Index n0 = s.num_vertices();
  const Index iso = s.add(5, 5, 5);  // isolated
  // A zero-area face attached to the surface: (v0, v1, v0') with v0' a copy of v0.
  const Index v0 = s.tri[0], v1 = s.tri[1];
  const Index twin = s.add(s.x[v0], s.y[v0], s.z[v0]);
  s.face(v0, v1, twin);
  // A separate collinear face.
  const Index a = s.add(2, 0, 0), b = s.add(3, 0, 0), cc = s.add(4, 0, 0);
  s.face(a, b, cc);
  const psm::Mesh m = shapes::mesh(s);
  const CurvatureFields c = curvature_of(m);
  EXPECT_EQ(c.flags[iso], psm::kCurvatureIsolated);
  EXPECT_EQ(c.k1[iso], 0);
  EXPECT_EQ(c.nx[iso], 0);
  for (const Index v : {twin, a, b, cc}) EXPECT_EQ(c.flags[v], psm::kCurvatureNoArea) << v;
  for (Index i = 0; i < n0; ++i) {
    EXPECT_EQ(c.flags[i], 0);
    EXPECT_EQ(c.k1[i], clean.k1[i]) << i;
    EXPECT_EQ(c.k2[i], clean.k2[i]) << i;
    EXPECT_EQ(c.nx[i], clean.nx[i]) << i;
    EXPECT_EQ(c.point_area[i], clean.point_area[i]) << i;
  }
  shapes::Soup d = shapes::icosphere(2, 1.0);
  d.face(d.tri[0], d.tri[1], d.tri[2]);  // duplicate face (non-manifold edges)
  const CurvatureFields cd = curvature_of(shapes::mesh(d));
  const CurvatureFields cb = curvature_of(shapes::mesh(shapes::bowtie()));
  for (const CurvatureFields* f : {&c, &cd, &cb})
    for (Index i = 0; i < f->size(); ++i)
      for (const auto* arr : {&f->k1, &f->k2, &f->nx, &f->ny, &f->nz, &f->e1x, &f->e1y, &f->e1z,
                              &f->e2x, &f->e2y, &f->e2z, &f->point_area})
        EXPECT_TRUE(std::isfinite((*arr)[i]));
  for (Index i = 0; i < cd.size(); ++i) EXPECT_EQ(cd.flags[i], 0);
  EXPECT_NEAR(cd.k1[d.tri[0]], 1.0, 0.1);  // the doubled face only re-weights the average
  EXPECT_EQ(cb.flags[0], 0);
  EXPECT_EQ(cb.k1[0], 0);  // two flat triangles
}

bool same_bytes(const psm::Buffer<Real>& a, const psm::Buffer<Real>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(Real)) == 0;
}

bool same_fields(const CurvatureFields& a, const CurvatureFields& b) {
  return same_bytes(a.nx, b.nx) && same_bytes(a.ny, b.ny) && same_bytes(a.nz, b.nz) &&
         same_bytes(a.k1, b.k1) && same_bytes(a.k2, b.k2) && same_bytes(a.e1x, b.e1x) &&
         same_bytes(a.e1y, b.e1y) && same_bytes(a.e1z, b.e1z) && same_bytes(a.e2x, b.e2x) &&
         same_bytes(a.e2y, b.e2y) && same_bytes(a.e2z, b.e2z) &&
         same_bytes(a.point_area, b.point_area) && a.flags == b.flags;
}

// Bitwise identical to the serial reference and across thread counts.
TEST(Curvature, DeterministicAcrossThreadCounts) {
  shapes::Soup s = shapes::torus(1.0, 0.35, 300, 100);
  shapes::jitter(s, 0.004, 11);
  const psm::Mesh m = shapes::mesh(std::move(s));
  const psm::MeshView v = psm::view(m);
  CurvatureFields ref;
  psm::detail::compute_curvature_reference(v, m.x, m.y, m.z, ref);
  for (const std::size_t threads : {1u, 2u, 8u}) {
    tbb::global_control gc(tbb::global_control::max_allowed_parallelism, threads);
    CurvatureFields c;
    psm::compute_curvature(v, m.x, m.y, m.z, c);
    EXPECT_TRUE(same_fields(c, ref)) << threads << " threads";
  }
}

}  // namespace

namespace {

// A reused workspace gives the same bytes as fresh scratch, across meshes of other sizes (it is
// resized: the small mesh first, so a workspace that kept its first size would be overrun, which
// the sanitizer build reports) and after an earlier call has left its own data in it.
TEST(Curvature, ReusedWorkspaceGivesTheSameResult) {
  shapes::Soup s = shapes::torus(1.0, 0.35, 80, 30);
  shapes::jitter(s, 0.004, 5);
  const psm::Mesh torus = shapes::mesh(std::move(s));
  const psm::Mesh sphere = shapes::mesh(shapes::icosphere(3, 1.0));
  psm::CurvatureWorkspace ws;
  for (const psm::Mesh* m : {&sphere, &torus, &sphere, &torus}) {
    CurvatureFields fresh, reused;
    psm::compute_curvature(psm::view(*m), m->x, m->y, m->z, fresh);
    psm::compute_curvature(psm::view(*m), m->x, m->y, m->z, reused, ws);
    EXPECT_TRUE(same_fields(fresh, reused)) << m->num_vertices() << " vertices";
  }
  // Other positions on the same mesh, through the same workspace.
  std::vector<Real> x(torus.x.begin(), torus.x.end());
  for (auto& v : x) v *= 3;
  CurvatureFields fresh, reused;
  psm::compute_curvature(psm::view(torus), x, torus.y, torus.z, fresh);
  psm::compute_curvature(psm::view(torus), x, torus.y, torus.z, reused, ws);
  EXPECT_TRUE(same_fields(fresh, reused));
}

}  // namespace

namespace {

// The vertex pass (curvature_range) runs in blocks (gather, a vectorised diagonalisation,
// flags); it gives bitwise what the plain per-vertex kernel vertex_curvature gives, converted to
// mesh units as SPEC 2.6 says: on every vertex of a noisy torus (many blocks and a partial one),
// the same torus with poisoned face records (an infinite and a NaN tensor entry: non-finite
// curvature at finite area), and a soup with isolated, zero-area, collinear and overflowing
// vertices and a vertex of 600 faces; every flag occurs. On the way, the frames and face records
// of the 4-at-a-time paths (transposes, non-temporal stores) are those of one-element ranges.
TEST(Curvature, BlockedVertexPassIsThePerVertexKernel) {
  shapes::Soup t = shapes::torus(1.0, 0.35, 120, 41);
  shapes::jitter(t, 0.004, 3);
  shapes::Soup d = shapes::icosphere(2, 1.0);
  d.add(5, 5, 5);  // isolated
  const Index twin = d.add(d.x[d.tri[0]], d.y[d.tri[0]], d.z[d.tri[0]]);
  d.face(d.tri[0], d.tri[1], twin);  // zero area
  const Index a = d.add(2, 0, 0), b = d.add(3, 0, 0), c = d.add(4, 0, 0);
  d.face(a, b, c);                                                 // collinear
  d.face(d.add(0, 0, 9), d.add(3e38f, 0, 9), d.add(0, 3e38f, 9));  // overflows
  {  // a closed fan of 600 faces: its centre's star is larger than a frames block (kCorners)
    const Index centre = d.add(20, 0, 0), first = d.add(21, 0, 0);
    Index prev = first;
    for (int k = 1; k < 600; ++k) {
      const double ang = 2 * std::numbers::pi * k / 600;
      const Index r = d.add(20 + std::cos(ang), std::sin(ang), 0.05 * std::sin(7 * ang));
      d.face(centre, prev, r);
      prev = r;
    }
    d.face(centre, prev, first);
  }
  std::vector<std::uint8_t> seen;
  for (int run = 0; run < 3; ++run) {
    const psm::Mesh m = shapes::mesh(run == 2 ? d : t);
    const psm::MeshView v = psm::view(m);
    const Index nv = m.num_vertices();
    const float sc = psm::detail::length_scale(psm::mean_edge_length(v));
    std::vector<psm::detail::VertexFrame> fr(nv);
    std::vector<psm::detail::FaceRecord> faces(m.num_faces());
    const psm::detail::Coords p{m.x.data(), m.y.data(), m.z.data()};
    std::vector<psm::detail::Point4> pk(nv);
    psm::detail::pack_range(p, 0, nv, pk.data(), false);
    psm::detail::frames_range(v, p, pk.data(), sc, 0, nv, fr.data(), false);
    {  // non-temporal stores write the same frames, in any split of the range; so does a range
       // per vertex (each record stored by itself, not 4 at a time by transposes)
      std::vector<psm::detail::VertexFrame> streamed(nv);
      for (const Index cut : {Index(1), Index(3), nv / 2 + 1, nv}) {
        std::memset(streamed.data(), 0xff, nv * sizeof(psm::detail::VertexFrame));
        psm::detail::frames_range(v, p, pk.data(), sc, 0, cut, streamed.data(), true);
        psm::detail::frames_range(v, p, pk.data(), sc, cut, nv, streamed.data(), true);
        ASSERT_EQ(std::memcmp(streamed.data(), fr.data(), nv * sizeof(fr[0])), 0) << cut;
      }
      std::memset(streamed.data(), 0xff, nv * sizeof(psm::detail::VertexFrame));
      for (Index i = 0; i < nv; ++i)
        psm::detail::frames_range(v, p, pk.data(), sc, i, i + 1, streamed.data(), false);
      ASSERT_EQ(std::memcmp(streamed.data(), fr.data(), nv * sizeof(fr[0])), 0);
    }
    psm::detail::faces_range(v, fr.data(), sc, 0, m.num_faces(), faces.data(), false);
    {  // non-temporal stores write the same records, in any split of the range; so does a range
       // per face (its corners gathered and its record stored by scalar loops, not by transposes)
      const Index nf = m.num_faces();
      std::vector<psm::detail::FaceRecord> streamed(nf);
      for (const Index cut : {Index(1), Index(3), nf / 2 + 1, nf}) {
        std::memset(streamed.data(), 0xff, nf * sizeof(psm::detail::FaceRecord));
        psm::detail::faces_range(v, fr.data(), sc, 0, cut, streamed.data(), true);
        psm::detail::faces_range(v, fr.data(), sc, cut, nf, streamed.data(), true);
        ASSERT_EQ(std::memcmp(streamed.data(), faces.data(), nf * sizeof(faces[0])), 0) << cut;
      }
      std::memset(streamed.data(), 0xff, nf * sizeof(psm::detail::FaceRecord));
      for (Index f = 0; f < nf; ++f)
        psm::detail::faces_range(v, fr.data(), sc, f, f + 1, streamed.data(), false);
      ASSERT_EQ(std::memcmp(streamed.data(), faces.data(), nf * sizeof(faces[0])), 0);
    }
    if (run == 1) {
      faces[7].corner[1][1] = std::numeric_limits<float>::infinity();
      faces[300].corner[2][3] = std::numeric_limits<float>::quiet_NaN();
    }
    CurvatureFields got;
    got.resize(nv);
    const psm::detail::CurvatureOut o{
        got.nx.data(),  got.ny.data(),  got.nz.data(),  got.k1.data(),  got.k2.data(),
        got.e1x.data(), got.e1y.data(), got.e1z.data(), got.e2x.data(), got.e2y.data(),
        got.e2z.data(), got.point_area.data(), got.flags.data()};
    psm::detail::curvature_range(v, fr.data(), faces.data(), sc, 0, nv, o);
    for (Index i = 0; i < nv; ++i) {
      psm::detail::VertexCurvature k =
          psm::detail::vertex_curvature(v, fr.data(), faces.data(), i, [](Index, const auto&) {});
      double area = double(k.area) / (double(sc) * sc);
      if (!(std::abs(area) <= 3.4e38)) {
        k = psm::detail::VertexCurvature{};
        k.flags = psm::kCurvatureNonFinite;
        area = 0;
      }
      const float want[12] = {k.n[0],  k.n[1],  k.n[2],  k.k1 * sc, k.k2 * sc, k.e1[0],
                              k.e1[1], k.e1[2], k.e2[0], k.e2[1],   k.e2[2],   float(area)};
      const float have[12] = {got.nx[i],  got.ny[i],  got.nz[i],  got.k1[i],
                              got.k2[i],  got.e1x[i], got.e1y[i], got.e1z[i],
                              got.e2x[i], got.e2y[i], got.e2z[i], got.point_area[i]};
      EXPECT_EQ(std::memcmp(want, have, sizeof want), 0) << "run " << run << " vertex " << i;
      EXPECT_EQ(got.flags[i], k.flags) << "run " << run << " vertex " << i;
      if (run == 1 && k.flags) {
        EXPECT_GT(area, 0) << i;  // non-finite curvature, finite area
      }
      seen.push_back(k.flags);
    }
  }
  for (const int f : {0, int(psm::kCurvatureIsolated), int(psm::kCurvatureNoArea),
                      int(psm::kCurvatureNonFinite)})
    EXPECT_NE(std::find(seen.begin(), seen.end(), std::uint8_t(f)), seen.end())
        << "no vertex with flags " << f;
}

// The 4 x 4 transpose of the passes' SSE paths (quad.hpp), checked directly, and the row
// subtraction and addition lane by lane.
TEST(Curvature, Transpose4IsATranspose) {
  using namespace psm::detail;
  alignas(16) float in[16], out[16];
  for (int k = 0; k < 16; ++k) in[k] = float(k) + 0.5f;
  Quad r[4] = {load_quad(in), load_quad(in + 4), load_quad(in + 8), load_quad(in + 12)};
  transpose4(r[0], r[1], r[2], r[3]);
  for (int j = 0; j < 4; ++j) store_quad(out + 4 * j, r[j], j % 2 == 1);  // both store kinds
  stream_fence(true);
  for (int j = 0; j < 4; ++j)
    for (int q = 0; q < 4; ++q) EXPECT_EQ(out[4 * j + q], in[4 * q + j]) << j << " " << q;
  store_quad(out, add_quad(load_quad(in), load_quad(in + 4)), false);
  store_quad(out + 4, sub_quad(load_quad(in), load_quad(in + 4)), false);
  for (int q = 0; q < 4; ++q) {
    EXPECT_EQ(out[q], in[q] + in[4 + q]);
    EXPECT_EQ(out[4 + q], in[q] - in[4 + q]);
  }
}

// The kernels' block loops and prefetch bounds (curvature_kernels.hpp): a loop over blocks ends
// at its end even next to the 32-bit index limit (an i += k step would wrap there and run on),
// and no entry a gather prefetches lies past the range's last entry, in either branch of the
// clamp, for ranges at, near and far from the end.
TEST(Curvature, BlockStepsAndPrefetchesStayInTheirRange) {
  using namespace psm::detail;
  constexpr Index kMax = std::numeric_limits<Index>::max();
  EXPECT_EQ(next_block(0, 100, 64), 64u);
  EXPECT_EQ(next_block(64, 100, 64), 100u);
  EXPECT_EQ(next_block(36, 100, 64), 100u);  // the block [36, 100) is the last
  for (const Index end : {Index(kMax - 1), kMax}) {
    std::vector<Index> starts;
    for (Index i = end - 200; i < end && starts.size() < 10; i = next_block(i, end, 64))
      starts.push_back(i);
    EXPECT_EQ(starts, (std::vector<Index>{end - 200, end - 136, end - 72, end - 8}));
  }
  const Index off[] = {0, 0, 5, 5, 9};
  EXPECT_EQ(last_entry(off, 0, 1), 0u);  // no entries: never read
  EXPECT_EQ(last_entry(off, 0, 2), 4u);
  EXPECT_EQ(last_entry(off, 2, 3), 5u);
  EXPECT_EQ(last_entry(off, 1, 4), 8u);
  for (const std::size_t last : {std::size_t(0), std::size_t(10), std::size_t(kPrefetchAhead),
                                 std::size_t(5000), std::size_t(kMax) - 1}) {
    // Range ends at the start, around the switch of the clamp (e = last - kPrefetchAhead), at
    // the last entry and in between.
    std::vector<std::size_t> ends;
    const auto span = [&](std::size_t lo, std::size_t hi) {
      for (std::size_t e = std::max<std::size_t>(lo, 1); e <= std::min(hi, last + 1); ++e)
        ends.push_back(e);
    };
    span(1, 50);
    if (const std::size_t sw = last > kPrefetchAhead ? last - kPrefetchAhead : 0; sw > 0)
      span(sw > 50 ? sw - 50 : 1, sw + 50);
    span(last > 50 ? last - 50 : 1, last + 1);
    for (std::size_t e = 64; e <= last; e *= 2) ends.push_back(e);
    for (const std::size_t e : ends) {
      bool fast = false;
      with_prefetch_clamp(e, last, [&](auto clamp) {
        fast = !decltype(clamp)::value;
        for (std::size_t k = e > 40 ? e - 40 : 0; k < e; ++k) {
          const std::size_t at = prefetch_entry(k, last, clamp);
          ASSERT_LE(at, last) << "entry " << k << " of a range ending at " << e;
          if (fast) {
            ASSERT_EQ(at, k + kPrefetchAhead);
          }
        }
      });
      EXPECT_EQ(fast, e + kPrefetchAhead <= last) << e << " " << last;
    }
  }
}

// The 16 x 16 transpose of the face and frame passes' wide path (transpose.hpp), checked
// directly: on a CPU without AVX-512 the passes take the 4-wide SSE path, so the curvature tests
// above do not reach it there.
TEST(Curvature, Transpose16IsATranspose) {
  using psm::detail::V16;
  V16 r[16];
  for (int j = 0; j < 16; ++j)
    for (int q = 0; q < 16; ++q) r[j][q] = float(16 * j + q);
  psm::detail::transpose16(r);
  for (int j = 0; j < 16; ++j)
    for (int q = 0; q < 16; ++q) EXPECT_EQ(r[j][q], float(16 * q + j)) << j << ", " << q;
}

}  // namespace

namespace {
// A view without its adjacency (positions and faces only) is refused, not read past its end.
TEST(Curvature, HandAssembledViewIsRefused) {
  const auto s = psm::shapes::icosphere(1);
  psm::MeshView v;
  v.x = s.x, v.y = s.y, v.z = s.z, v.triangles = s.tri;
  try {
    psm::compute_curvature(v);
    ADD_FAILURE() << "no InvalidInput";
  } catch (const psm::InvalidInput& e) {
    EXPECT_EQ(std::string(e.what()).rfind("compute_curvature: mesh view is inconsistent", 0), 0u)
        << e.what();
  }
}
}  // namespace
