// NIM (Jones, Durand, Desbrun 2003): the filter against a brute-force reference over all faces
// (no kd-tree), its defining behaviour (feature-preserving on a cube, exact on planes), and the
// shared conventions.
#include "engine/nim.hpp"

#include "engine/laplacian.hpp"

#include "baseline_test_util.hpp"
#include "shapes.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

namespace {

using namespace psm;
using psm::test::Out;
using psm::test::run;
namespace shapes = psm::shapes;
using V3 = std::array<double, 3>;

auto nim(const NimParams& p) {
  return [p](const MeshView& m, Span<Real> x, Span<Real> y, Span<Real> z) {
    return nim_smooth(m, p, x, y, z);
  };
}

Mesh noisy_sphere(int level, double amp, std::uint64_t seed = 5) {
  shapes::Soup s = shapes::icosphere(level, 1.0);
  shapes::jitter(s, amp, seed);
  return shapes::mesh(std::move(s));
}

double dot(const V3& a, const V3& b) {
  return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}
V3 sub(const V3& a, const V3& b) {
  return {a[0] - b[0], a[1] - b[1], a[2] - b[2]};
}

// One pass of the filter, by brute force over every face, straight from the paper's equations.
std::vector<V3> nim_ref(const Mesh& m, double sf, double sg, bool mollify) {
  const Index nv = m.num_vertices(), nf = m.num_faces();
  std::vector<V3> p(nv);
  for (Index i = 0; i < nv; ++i) p[i] = {m.x[i], m.y[i], m.z[i]};
  std::vector<V3> c(nf);
  std::vector<double> a(nf);
  auto normal_of = [&](const std::vector<V3>& q, Index f) {
    const V3 u = sub(q[m.triangles[3 * f + 1]], q[m.triangles[3 * f]]);
    const V3 v = sub(q[m.triangles[3 * f + 2]], q[m.triangles[3 * f]]);
    V3 n = {u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]};
    const double l = std::sqrt(dot(n, n));
    for (double& k : n) k /= l;
    return std::make_pair(n, l / 2);
  };
  for (Index f = 0; f < nf; ++f) {
    for (int d = 0; d < 3; ++d)
      c[f][d] =
          (p[m.triangles[3 * f]][d] + p[m.triangles[3 * f + 1]][d] + p[m.triangles[3 * f + 2]][d]) /
          3;
    a[f] = normal_of(p, f).second;
  }
  // Mollification: g = 1, predictions = centroids, sigma = sf / 2, support 2 (sf / 2).
  std::vector<V3> q = p;
  if (mollify)
    for (Index i = 0; i < nv; ++i) {
      const double sm = sf / 2;
      double sw = 0;
      V3 s{0, 0, 0};
      for (Index f = 0; f < nf; ++f) {
        const V3 d = sub(c[f], p[i]);
        if (dot(d, d) >= 4 * sm * sm) continue;
        const double w = a[f] * std::exp(-dot(d, d) / (2 * sm * sm));
        sw += w;
        for (int k = 0; k < 3; ++k) s[k] += w * c[f][k];
      }
      for (int k = 0; k < 3; ++k) q[i][k] = s[k] / sw;
    }
  std::vector<V3> n(nf);
  for (Index f = 0; f < nf; ++f) n[f] = normal_of(q, f).first;
  std::vector<V3> out = p;
  for (Index i = 0; i < nv; ++i) {
    if (m.vertex_flags[i] & (psm::kFixedByBoundaryRule | kIsolated)) continue;
    double sw = 0;
    V3 s{0, 0, 0};
    for (Index f = 0; f < nf; ++f) {
      const V3 d = sub(c[f], p[i]);
      if (dot(d, d) >= 4 * sf * sf) continue;
      const double h = dot(sub(p[i], c[f]), n[f]);
      const V3 proj = {p[i][0] - h * n[f][0], p[i][1] - h * n[f][1], p[i][2] - h * n[f][2]};
      const double w =
          a[f] * std::exp(-dot(d, d) / (2 * sf * sf)) * std::exp(-h * h / (2 * sg * sg));
      sw += w;
      for (int k = 0; k < 3; ++k) s[k] += w * proj[k];
    }
    for (int k = 0; k < 3; ++k) out[i][k] = s[k] / sw;
  }
  return out;
}

double max_diff(const Out& o, const std::vector<V3>& r) {
  double d = 0;
  for (std::size_t i = 0; i < r.size(); ++i)
    d = std::max(
        {d, std::abs(o.x[i] - r[i][0]), std::abs(o.y[i] - r[i][1]), std::abs(o.z[i] - r[i][2])});
  return d;
}

TEST(Nim, MatchesBruteForceReference) {
  const Mesh m = noisy_sphere(2, 0.03);
  const double e = mean_edge_length(view(m));
  for (bool moll : {true, false}) {
    NimParams p;
    p.mollify = moll;
    p.sigma_g_rel = 0.5;
    const Out o = run(m, nim(p));
    EXPECT_LT(max_diff(o, nim_ref(m, e, 0.5 * e, moll)), 2e-6) << "mollify " << moll;
    EXPECT_GT(o.stats.max_displacement, 1e-3);
    EXPECT_DOUBLE_EQ(o.stats.mean_edge, e);
  }
  // Absolute sigmas override the relative ones.
  NimParams a;
  a.sigma_f = 0.3;
  a.sigma_g = 0.1;
  EXPECT_LT(max_diff(run(m, nim(a)), nim_ref(m, 0.3, 0.1, true)), 2e-6);
}

TEST(Nim, KeepsCubeEdgesSharperThanLaplacian) {
  const Mesh clean = shapes::mesh(shapes::cube(8));
  shapes::Soup s = shapes::cube(8);
  shapes::jitter(s, 0.02, 7);  // e = 0.125: uniform noise of 0.16 e per coordinate
  const Mesh noisy = shapes::mesh(std::move(s));
  const auto in = test::cube_sharpness(clean, noisy);
  // One Laplacian step removes about as much noise from the faces as one NIM pass.
  LaplacianParams lp;
  lp.iterations = 1;
  const auto lap = test::cube_sharpness(clean, run(noisy, [&](auto v, auto x, auto y, auto z) {
                                          return laplacian_smooth(v, lp, x, y, z);
                                        }));
  ASSERT_LT(lap.flat_error, 0.5 * in.flat_error);
  // Defaults: better than that step on both counts.
  const auto def = test::cube_sharpness(clean, run(noisy, nim({})));
  EXPECT_LT(def.flat_error, lap.flat_error);
  EXPECT_GT(def.edge_angle, lap.edge_angle + 2);
  // An influence width below the offsets across an edge keeps it clearly sharper ...
  NimParams p;
  p.sigma_g_rel = 0.5;
  const auto sharp = test::cube_sharpness(clean, run(noisy, nim(p)));
  EXPECT_LT(sharp.flat_error, lap.flat_error);
  EXPECT_GT(sharp.edge_angle, lap.edge_angle + 5);
  // ... and without the influence weight (sigma_g huge) the filter is no longer robust.
  p.sigma_g_rel = 1e3;
  const auto plain = test::cube_sharpness(clean, run(noisy, nim(p)));
  EXPECT_GT(sharp.edge_angle, plain.edge_angle + 3);
}

TEST(Nim, PlaneIsAFixedPoint) {
  // Every prediction of a vertex on a plane is the vertex itself.
  const auto tp = test::tilted_plane(16, 0.3);
  const Mesh m = shapes::mesh(tp.soup);
  NimParams p;
  p.boundary = Boundary::free;
  const Out o = run(m, nim(p));
  EXPECT_LT(test::max_plane_distance(o, tp.normal), 1e-6);
  EXPECT_LT(o.stats.max_displacement, 1e-6);
}

TEST(Nim, DeterministicAcrossThreadCounts) {
  shapes::Soup s = shapes::torus(3, 1, 80, 40);
  shapes::jitter(s, 0.02, 4);
  const Mesh m = shapes::mesh(std::move(s));
  NimParams p;
  p.iterations = 2;
  const Out one = test::run_threads(1, m, nim(p));
  for (std::size_t t : {2, 8}) EXPECT_TRUE(test::same_bits(one, test::run_threads(t, m, nim(p))));
}

TEST(Nim, ZeroIterationsIdentityBoundaryAndPinned) {
  shapes::Soup s = shapes::cylinder(1.0, 2.0, 24, 12);
  shapes::jitter(s, 0.03, 9);
  const Mesh m = shapes::mesh(std::move(s));
  NimParams zero;
  zero.iterations = 0;
  EXPECT_TRUE(test::same_bits(run(m, nim(zero)), m));
  std::vector<std::uint8_t> pin(m.num_vertices(), 0);
  for (Index i = 0; i < m.num_vertices(); i += 5) pin[i] = 1;
  NimParams p;
  p.pinned = pin;
  const Out o = run(m, nim(p));
  Index moved = 0;
  for (Index i = 0; i < m.num_vertices(); ++i) {
    if (pin[i] || (m.vertex_flags[i] & kBoundary)) {
      EXPECT_EQ(o.x[i], m.x[i]);
      EXPECT_EQ(o.y[i], m.y[i]);
      EXPECT_EQ(o.z[i], m.z[i]);
    } else {
      moved += o.x[i] != m.x[i];
    }
  }
  EXPECT_GT(moved, 100u);
  Index fixed = 0;
  for (Index i = 0; i < m.num_vertices(); ++i) fixed += pin[i] || (m.vertex_flags[i] & kBoundary);
  EXPECT_EQ(o.stats.fixed_vertices, fixed);
}

TEST(Nim, DegenerateMeshStaysFinite) {
  const Mesh m = shapes::mesh(test::degenerate_soup());
  for (Boundary b : {Boundary::fixed, Boundary::free})
    for (bool moll : {true, false}) {
      NimParams p;
      p.boundary = b;
      p.mollify = moll;
      const Out o = run(m, nim(p));
      EXPECT_TRUE(test::all_finite(o));
      const Index iso = test::kDegenerateIsolated;
      EXPECT_EQ(o.x[iso], m.x[iso]);
      EXPECT_EQ(o.z[iso], m.z[iso]);
    }
  const Mesh flat = build_mesh({1, 1, 1}, {2, 2, 2}, {3, 3, 3}, {0, 1, 2});
  NimParams p;
  p.boundary = Boundary::free;
  EXPECT_TRUE(test::same_bits(run(flat, nim(p)), flat));
}

TEST(Nim, RejectsBadParameters) {
  const Mesh m = noisy_sphere(1, 0.01);
  std::vector<Real> x(m.num_vertices(), -7), y = x, z = x;
  auto expect = [&](const NimParams& p, const char* needle) {
    try {
      nim_smooth(view(m), p, x, y, z);
      ADD_FAILURE() << needle;
    } catch (const InvalidInput& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
    EXPECT_EQ(x[0], -7);
  };
  NimParams p;
  p.sigma_f_rel = 0;
  expect(p, "sigma_f_rel");
  p.sigma_f_rel = 9;
  expect(p, "sigma_f_rel must be in (0, 8], got 9");
  p = {};
  p.sigma_f = 9 * mean_edge_length(view(m));
  expect(p, "mean edge lengths; at most 8");
  p.sigma_f = 7.9 * mean_edge_length(view(m));  // accepted
  std::vector<Real> ox(x.size()), oy(x.size()), oz(x.size());
  EXPECT_NO_THROW(nim_smooth(view(m), p, ox, oy, oz));
  p = {};
  p.sigma_g_rel = std::nan("");
  expect(p, "sigma_g_rel");
  p = {};
  p.sigma_f = -1.0;
  expect(p, "sigma_f");
  p = {};
  p.support = 9;
  expect(p, "support");
  p = {};
  p.iterations = -1;
  expect(p, "iterations");
}

}  // namespace
