// Bilateral mesh denoising (Fleishman et al. 2003): the update against a plain reference, its
// defining behaviour (moves along the normal, keeps a cube's edges where the Laplacian rounds
// them, keeps planes), and the shared conventions.
#include "engine/bilateral.hpp"

#include "engine/laplacian.hpp"

#include "baseline_test_util.hpp"
#include "shapes.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <deque>
#include <limits>
#include <set>
#include <string>
#include <vector>

namespace {

using namespace psm;
using psm::test::Out;
using psm::test::run;
namespace shapes = psm::shapes;

auto bilateral(const BilateralParams& p) {
  return [p](const MeshView& m, Span<Real> x, Span<Real> y, Span<Real> z) {
    return bilateral_smooth(m, p, x, y, z);
  };
}

Mesh noisy_sphere(int level, double amp, std::uint64_t seed = 5) {
  shapes::Soup s = shapes::icosphere(level, 1.0);
  shapes::jitter(s, amp, seed);
  return shapes::mesh(std::move(s));
}

// Area-weighted unit vertex normal, plain.
std::array<double, 3> normal_ref(const Mesh& m, Index i) {
  std::array<double, 3> n{0, 0, 0};
  for (Index p = m.vf_offsets[i]; p < m.vf_offsets[i + 1]; ++p) {
    const Index f = m.vf[p] / 3;
    const Index a = m.triangles[3 * f], b = m.triangles[3 * f + 1], c = m.triangles[3 * f + 2];
    const double u[3] = {double(m.x[b]) - m.x[a], double(m.y[b]) - m.y[a], double(m.z[b]) - m.z[a]};
    const double v[3] = {double(m.x[c]) - m.x[a], double(m.y[c]) - m.y[a], double(m.z[c]) - m.z[a]};
    n[0] += u[1] * v[2] - u[2] * v[1];
    n[1] += u[2] * v[0] - u[0] * v[2];
    n[2] += u[0] * v[1] - u[1] * v[0];
  }
  const double l = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
  for (double& c : n) c /= l;
  return n;
}

// One iteration of SPEC 4's bilateral update, written directly from the definition.
std::vector<std::array<double, 3>> bilateral_ref(const Mesh& m) {
  const Index nv = m.num_vertices();
  std::vector<std::array<double, 3>> out(nv);
  auto pos = [&](Index i) { return std::array<double, 3>{m.x[i], m.y[i], m.z[i]}; };
  auto dist = [&](Index a, Index b) {
    const auto p = pos(a), q = pos(b);
    return std::sqrt((p[0] - q[0]) * (p[0] - q[0]) + (p[1] - q[1]) * (p[1] - q[1]) +
                     (p[2] - q[2]) * (p[2] - q[2]));
  };
  for (Index i = 0; i < nv; ++i) {
    out[i] = pos(i);
    if (m.vertex_flags[i] & (psm::kFixedByBoundaryRule | kIsolated)) continue;
    double sc = std::numeric_limits<double>::infinity();
    for (Index k = m.vv_offsets[i]; k < m.vv_offsets[i + 1]; ++k)
      sc = std::min(sc, dist(i, m.vv[k]));
    // Connected part of the ball of radius 2 sc around i.
    std::set<Index> seen{i};
    std::deque<Index> queue{i};
    std::vector<Index> nb;
    while (!queue.empty()) {
      const Index u = queue.front();
      queue.pop_front();
      for (Index k = m.vv_offsets[u]; k < m.vv_offsets[u + 1]; ++k) {
        const Index j = m.vv[k];
        if (!seen.insert(j).second) continue;
        if (dist(i, j) < 2 * sc) queue.push_back(j), nb.push_back(j);
      }
    }
    const auto n = normal_ref(m, i);
    const auto p = pos(i);
    std::vector<double> h, t;
    for (Index j : nb) {
      const auto q = pos(j);
      h.push_back((q[0] - p[0]) * n[0] + (q[1] - p[1]) * n[1] + (q[2] - p[2]) * n[2]);
      t.push_back(dist(i, j));
    }
    double mean = 0, var = 0;
    for (double v : h) mean += v;
    mean /= double(h.size());
    for (double v : h) var += (v - mean) * (v - mean);
    const double ss = std::sqrt(var / double(h.size()));
    double sw = 0, swh = 0;
    for (std::size_t k = 0; k < h.size(); ++k) {
      const double w =
          std::exp(-t[k] * t[k] / (2 * sc * sc)) * std::exp(-h[k] * h[k] / (2 * ss * ss));
      sw += w, swh += w * h[k];
    }
    for (int d = 0; d < 3; ++d) out[i][d] = p[d] + n[d] * swh / sw;
  }
  return out;
}

TEST(Bilateral, MatchesReferenceFormula) {
  const Mesh m = noisy_sphere(2, 0.02);
  BilateralParams p;
  p.iterations = 1;
  const Out o = run(m, bilateral(p));
  const auto r = bilateral_ref(m);
  double d = 0;
  for (Index i = 0; i < m.num_vertices(); ++i)
    d = std::max(
        {d, std::abs(o.x[i] - r[i][0]), std::abs(o.y[i] - r[i][1]), std::abs(o.z[i] - r[i][2])});
  EXPECT_LT(d, 1e-6);
  EXPECT_GT(o.stats.max_displacement, 1e-3);
  EXPECT_EQ(o.stats.unusable, 0u);
}

TEST(Bilateral, MovesEachVertexAlongItsNormal) {
  const Mesh m = noisy_sphere(3, 0.01);
  BilateralParams p;
  p.iterations = 1;
  const Out o = run(m, bilateral(p));
  for (Index i = 0; i < m.num_vertices(); ++i) {
    const auto n = normal_ref(m, i);
    const double d[3] = {double(o.x[i]) - m.x[i], double(o.y[i]) - m.y[i], double(o.z[i]) - m.z[i]};
    const double along = d[0] * n[0] + d[1] * n[1] + d[2] * n[2];
    const double across =
        std::sqrt(std::max(0.0, d[0] * d[0] + d[1] * d[1] + d[2] * d[2] - along * along));
    EXPECT_LT(across, 1e-6 + 1e-4 * std::abs(along)) << "vertex " << i;
  }
}

TEST(Bilateral, KeepsCubeEdgesSharperThanLaplacian) {
  const Mesh clean = shapes::mesh(shapes::cube(8));
  shapes::Soup s = shapes::cube(8);
  shapes::jitter(s, 0.02, 7);  // e = 0.125: uniform noise of 0.16 e per coordinate
  const Mesh noisy = shapes::mesh(std::move(s));
  const auto in = test::cube_sharpness(clean, noisy);
  ASSERT_NEAR(in.edge_angle, 90, 3);
  // The same number of iterations of each (3, the bilateral default).
  LaplacianParams lp;
  lp.iterations = 3;
  const auto lap = test::cube_sharpness(clean, run(noisy, [&](auto v, auto x, auto y, auto z) {
                                          return laplacian_smooth(v, lp, x, y, z);
                                        }));
  BilateralParams bp;
  bp.iterations = 3;
  const auto bil = test::cube_sharpness(clean, run(noisy, bilateral(bp)));
  EXPECT_LT(bil.flat_error, 0.5 * in.flat_error) << "bilateral must remove noise on the faces";
  EXPECT_GT(bil.edge_angle, lap.edge_angle + 10) << "and keep the edges sharper than Laplacian";
  // Without the similarity weight (sigma_s huge) it is a normal-direction Gaussian filter and
  // rounds the edges much like the Laplacian.
  bp.sigma_s_rel = 1e3;
  const auto plain = test::cube_sharpness(clean, run(noisy, bilateral(bp)));
  EXPECT_GT(bil.edge_angle, plain.edge_angle + 5);
}

TEST(Bilateral, PlaneStaysPlane) {
  const auto tp = test::tilted_plane(16, 0.3);
  const Mesh m = shapes::mesh(tp.soup);
  const Out o = run(m, bilateral({}));
  EXPECT_LT(test::max_plane_distance(o, tp.normal), 1e-6);
}

TEST(Bilateral, DeterministicAcrossThreadCounts) {
  shapes::Soup s = shapes::torus(3, 1, 80, 40);
  shapes::jitter(s, 0.02, 4);
  const Mesh m = shapes::mesh(std::move(s));
  BilateralParams p;
  p.iterations = 2;
  const Out one = test::run_threads(1, m, bilateral(p));
  for (std::size_t t : {2, 8})
    EXPECT_TRUE(test::same_bits(one, test::run_threads(t, m, bilateral(p))));
  BilateralParams q = p;
  q.sigma_c_rel = 1.0;
  q.sigma_s_rel = 0.2;
  EXPECT_TRUE(test::same_bits(test::run_threads(1, m, bilateral(q)),
                              test::run_threads(2, m, bilateral(q))));
}

TEST(Bilateral, ZeroIterationsIdentityBoundaryAndPinned) {
  shapes::Soup s = shapes::cylinder(1.0, 2.0, 24, 12);
  shapes::jitter(s, 0.03, 9);
  const Mesh m = shapes::mesh(std::move(s));
  BilateralParams zero;
  zero.iterations = 0;
  EXPECT_TRUE(test::same_bits(run(m, bilateral(zero)), m));
  std::vector<std::uint8_t> pin(m.num_vertices(), 0);
  for (Index i = 0; i < m.num_vertices(); i += 5) pin[i] = 1;
  BilateralParams p;
  p.pinned = pin;
  const Out o = run(m, bilateral(p));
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
  BilateralParams f;
  f.boundary = Boundary::free;
  const Out of = run(m, bilateral(f));
  Index moved_b = 0;
  for (Index i = 0; i < m.num_vertices(); ++i)
    moved_b += (m.vertex_flags[i] & kBoundary) && of.x[i] != m.x[i];
  EXPECT_GT(moved_b, 24u);
}

TEST(Bilateral, DegenerateMeshStaysFinite) {
  const Mesh m = shapes::mesh(test::degenerate_soup());
  for (Boundary b : {Boundary::fixed, Boundary::free}) {
    BilateralParams p;
    p.boundary = b;
    const Out o = run(m, bilateral(p));
    EXPECT_TRUE(test::all_finite(o));
    const Index iso = test::kDegenerateIsolated;
    EXPECT_EQ(o.x[iso], m.x[iso]);
    EXPECT_EQ(o.z[iso], m.z[iso]);
    if (b == Boundary::free) {
      EXPECT_GT(o.stats.unusable, 0u) << "zero-area rings are kept";
    }
  }
  // All vertices coincide: e = 0, relative sigmas are 0, nothing moves.
  const Mesh flat = build_mesh({1, 1, 1}, {2, 2, 2}, {3, 3, 3}, {0, 1, 2});
  BilateralParams p;
  p.boundary = Boundary::free;
  p.sigma_c_rel = 1.0;
  EXPECT_TRUE(test::same_bits(run(flat, bilateral(p)), flat));
}

TEST(Bilateral, RejectsBadParameters) {
  const Mesh m = noisy_sphere(1, 0.01);
  std::vector<Real> x(m.num_vertices(), -7), y = x, z = x;
  auto expect = [&](const BilateralParams& p, const char* needle) {
    try {
      bilateral_smooth(view(m), p, x, y, z);
      ADD_FAILURE() << needle;
    } catch (const InvalidInput& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
    EXPECT_EQ(x[0], -7);
  };
  BilateralParams p;
  p.sigma_c_rel = 0.0;
  expect(p, "sigma_c_rel");
  p.sigma_c_rel = 8.5;  // a ball of 17 mean edges a vertex: refused (quadratic cost)
  expect(p, "sigma_c_rel must be in (0, 8], got 8.5");
  p = {};
  p.sigma_s_rel = -1.0;
  expect(p, "sigma_s_rel");
  p = {};
  p.radius_factor = 0;
  expect(p, "radius_factor");
  p = {};
  p.iterations = -2;
  expect(p, "iterations");
  std::vector<Real> shortv(2);
  EXPECT_THROW(bilateral_smooth(view(m), {}, shortv, y, z), InvalidInput);
}

}  // namespace
