// Implicit mean-curvature flow (Desbrun et al. 1999): one step against a dense reference
// system, the sphere's analytic shrinking r(t)^2 = r0^2 - 4t, planes, Dirichlet boundaries, both
// solvers, obtuse and degenerate triangles, and the shared conventions.
#include "engine/mcf.hpp"

#include "baseline_test_util.hpp"
#include "shapes.hpp"

#include <Eigen/Dense>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#include <vector>

namespace {

using namespace psm;
using psm::test::Out;
using psm::test::run;
namespace shapes = psm::shapes;

auto mcf(const McfParams& p) {
  return [p](const MeshView& m, Span<Real> x, Span<Real> y, Span<Real> z) {
    return mcf_smooth(m, p, x, y, z);
  };
}

// One backward-Euler step (A + dt L) X' = A X on the moving vertices, assembled by a plain
// scatter over faces and solved densely. Kept: boundary and isolated vertices.
std::vector<std::array<double, 3>> mcf_ref(const Mesh& m, double dt) {
  const Index n = m.num_vertices();
  Eigen::MatrixXd W = Eigen::MatrixXd::Zero(n, n);
  Eigen::VectorXd A = Eigen::VectorXd::Zero(n);
  Eigen::MatrixXd X(n, 3);
  for (Index i = 0; i < n; ++i) X.row(i) << m.x[i], m.y[i], m.z[i];
  for (Index f = 0; f < m.num_faces(); ++f) {
    const Index t[3] = {m.triangles[3 * f], m.triangles[3 * f + 1], m.triangles[3 * f + 2]};
    for (int k = 0; k < 3; ++k) {
      const Index a = t[k], b = t[(k + 1) % 3], c = t[(k + 2) % 3];
      const Eigen::Vector3d u = X.row(b) - X.row(a), v = X.row(c) - X.row(a);
      const double cot = u.dot(v) / u.cross(v).norm();  // angle at a, opposite edge b-c
      W(b, c) += 0.5 * cot;
      W(c, b) += 0.5 * cot;
      if (k == 0) {
        const double area = 0.5 * u.cross(v).norm();
        for (Index q : t) A(q) += area / 3;
      }
    }
  }
  std::vector<Index> mov;
  std::vector<int> col(n, -1);
  for (Index i = 0; i < n; ++i)
    if (!(m.vertex_flags[i] & (psm::kFixedByBoundaryRule | kIsolated))) col[i] = int(mov.size()), mov.push_back(i);
  const Index k = Index(mov.size());
  Eigen::MatrixXd M = Eigen::MatrixXd::Zero(k, k), B(k, 3);
  for (Index r = 0; r < k; ++r) {
    const Index i = mov[r];
    M(r, r) = A(i) + dt * W.row(i).sum();
    B.row(r) = A(i) * X.row(i);
    for (Index j = 0; j < n; ++j) {
      if (j == i || W(i, j) == 0) continue;
      if (col[j] >= 0)
        M(r, col[j]) = -dt * W(i, j);
      else
        B.row(r) += dt * W(i, j) * X.row(j);
    }
  }
  const Eigen::MatrixXd S = M.ldlt().solve(B);
  std::vector<std::array<double, 3>> out(n);
  for (Index i = 0; i < n; ++i) {
    const Eigen::RowVector3d p =
        col[i] >= 0 ? Eigen::RowVector3d(S.row(col[i])) : Eigen::RowVector3d(X.row(i));
    out[i] = {p(0), p(1), p(2)};
  }
  return out;
}

double max_diff(const Out& o, const std::vector<std::array<double, 3>>& r) {
  double d = 0;
  for (std::size_t i = 0; i < r.size(); ++i)
    d = std::max(
        {d, std::abs(o.x[i] - r[i][0]), std::abs(o.y[i] - r[i][1]), std::abs(o.z[i] - r[i][2])});
  return d;
}

Mesh noisy_cylinder() {
  shapes::Soup s = shapes::cylinder(1.0, 2.0, 24, 12);
  shapes::jitter(s, 0.05, 9);  // strong enough to make obtuse triangles
  return shapes::mesh(std::move(s));
}

int count_obtuse(const Mesh& m) {
  int obtuse = 0;
  for (Index f = 0; f < m.num_faces(); ++f)
    for (int k = 0; k < 3; ++k) {
      const Index a = m.triangles[3 * f + k], b = m.triangles[3 * f + (k + 1) % 3],
                  c = m.triangles[3 * f + (k + 2) % 3];
      obtuse += (double(m.x[b]) - m.x[a]) * (double(m.x[c]) - m.x[a]) +
                    (double(m.y[b]) - m.y[a]) * (double(m.y[c]) - m.y[a]) +
                    (double(m.z[b]) - m.z[a]) * (double(m.z[c]) - m.z[a]) <
                0;
    }
  return obtuse;
}

TEST(Mcf, OneStepMatchesDenseReference) {
  const Mesh m = noisy_cylinder();
  ASSERT_GT(count_obtuse(m), 0) << "the test mesh should contain obtuse angles";
  const double e = mean_edge_length(view(m));
  for (McfSolver solver : {McfSolver::ldlt, McfSolver::cg}) {
    McfParams p;
    p.iterations = 1;
    p.time_step_rel = 0.5;  // large enough that the flow moves visibly
    p.solver = solver;
    const Out o = run(m, mcf(p));
    EXPECT_LT(max_diff(o, mcf_ref(m, 0.5 * e * e)), 2e-6);
    EXPECT_GT(o.stats.max_displacement, 0.01);
    EXPECT_EQ(o.stats.unusable, 0u);
    EXPECT_DOUBLE_EQ(o.stats.mean_edge, e);
  }
}

TEST(Mcf, SphereShrinksUniformlyAsRSquaredMinus4t) {
  Mesh m = shapes::mesh(shapes::icosphere(4, 1.0));
  const double dt = 0.005;
  McfParams p;
  p.iterations = 1;
  p.time_step = dt;
  double r_prev = test::radius_stats(m).mean, r_ie = r_prev;
  const double r0 = r_prev;
  for (int k = 1; k <= 20; ++k) {
    const Out o = run(m, mcf(p));
    const auto rs = test::radius_stats(o);
    // Backward Euler for dr/dt = -2/r: r' = r - 2 dt / r', i.e. r' = (r + sqrt(r^2 - 8 dt)) / 2.
    r_ie = (r_ie + std::sqrt(r_ie * r_ie - 8 * dt)) / 2;
    EXPECT_LT(rs.mean, r_prev) << "step " << k;
    EXPECT_LT(rs.stddev, 1e-3 * rs.mean) << "step " << k;
    EXPECT_NEAR(rs.mean, r_ie, 0.01 * r0) << "step " << k;
    r_prev = rs.mean;
    set_positions(m, o.x, o.y, o.z);
  }
  // The continuous solution at t = 0.1: r^2 = 1 - 0.4.
  EXPECT_NEAR(r_prev * r_prev, r0 * r0 - 4 * 0.1, 0.02);
}

TEST(Mcf, IteratingEqualsRepeatedSingleSteps) {
  Mesh m = shapes::mesh(shapes::icosphere(2, 1.0));
  McfParams p;
  p.iterations = 3;
  p.time_step = 0.01;
  const Out three = run(m, mcf(p));
  p.iterations = 1;
  for (int k = 0; k < 3; ++k) {
    const Out o = run(m, mcf(p));
    set_positions(m, o.x, o.y, o.z);
  }
  EXPECT_TRUE(test::same_bits(three, m));
}

TEST(Mcf, FixedOperatorAndRelativeTimeStep) {
  const Mesh m = shapes::mesh(shapes::icosphere(3, 1.0));
  const double e = mean_edge_length(view(m));
  McfParams rel;
  rel.iterations = 4;
  rel.time_step_rel = 0.3;
  McfParams abs = rel;
  abs.time_step = 0.3 * e * e;
  const Out a = run(m, mcf(rel)), b = run(m, mcf(abs));
  EXPECT_TRUE(test::same_bits(a, b));
  McfParams fixed = rel;
  fixed.update_operator = false;
  const Out c = run(m, mcf(fixed));
  EXPECT_LT(test::radius_stats(c).mean, test::radius_stats(m).mean);
  EXPECT_FALSE(test::same_bits(a, c))
      << "the operator of the input is not the operator of later steps";
  fixed.iterations = rel.iterations = 1;
  EXPECT_TRUE(test::same_bits(run(m, mcf(fixed)), run(m, mcf(rel)))) << "same first step";
}

TEST(Mcf, PlaneIsAFixedPoint) {
  // The cotangent Laplacian is exact on linear functions (linear precision), and the coordinates
  // of a planar mesh are linear on it: the flow does not move a plane at all, not even
  // tangentially, whatever the triangle shapes (here jittered, with obtuse angles; not folded).
  const auto tp = test::tilted_plane(16, 0.3);
  const Mesh m = shapes::mesh(tp.soup);
  ASSERT_GT(count_obtuse(m), 20);
  McfParams p;
  p.time_step_rel = 1.0;
  const Out o = run(m, mcf(p));
  EXPECT_LT(test::max_plane_distance(o, tp.normal), 1e-6);
  EXPECT_LT(o.stats.max_displacement, 1e-5);
  EXPECT_EQ(o.stats.unusable, 0u);
  // The uniform weights have no such precision: they would move the jittered interior.
}

TEST(Mcf, BoundaryIsDirichletByDefaultAndFreeOnRequest) {
  const Mesh m = noisy_cylinder();
  McfParams p;
  p.time_step_rel = 0.5;
  const Out o = run(m, mcf(p));
  for (Index i = 0; i < m.num_vertices(); ++i)
    if (m.vertex_flags[i] & kBoundary) {
      EXPECT_EQ(o.x[i], m.x[i]);
      EXPECT_EQ(o.y[i], m.y[i]);
      EXPECT_EQ(o.z[i], m.z[i]);
    }
  p.boundary = Boundary::free;
  const Out f = run(m, mcf(p));
  Index moved = 0;
  for (Index i = 0; i < m.num_vertices(); ++i)
    moved += (m.vertex_flags[i] & kBoundary) && f.x[i] != m.x[i];
  EXPECT_EQ(moved, 48u);
  EXPECT_TRUE(test::all_finite(f));
  std::vector<std::uint8_t> pin(m.num_vertices(), 0);
  for (Index i = 0; i < m.num_vertices(); i += 4) pin[i] = 1;
  p.pinned = pin;
  const Out q = run(m, mcf(p));
  for (Index i = 0; i < m.num_vertices(); ++i)
    if (pin[i]) {
      EXPECT_EQ(q.z[i], m.z[i]);
    }
}

TEST(Mcf, SolversAgree) {
  shapes::Soup s = shapes::torus(3, 1, 60, 30);
  shapes::jitter(s, 0.03, 2);
  const Mesh m = shapes::mesh(std::move(s));
  McfParams a;
  a.iterations = 3;
  a.time_step_rel = 0.2;
  McfParams b = a;
  b.solver = McfSolver::cg;
  const Out oa = run(m, mcf(a)), ob = run(m, mcf(b));
  double d = 0, moved = 0;
  for (Index i = 0; i < m.num_vertices(); ++i) {
    d = std::max({d, double(std::abs(oa.x[i] - ob.x[i])), double(std::abs(oa.y[i] - ob.y[i])),
                  double(std::abs(oa.z[i] - ob.z[i]))});
    moved = std::max(moved, double(std::abs(oa.z[i] - m.z[i])));
  }
  EXPECT_LT(d, 1e-5);
  EXPECT_GT(moved, 1e-3);  // the comparison is not of two copies of the input
  // CG stopped after one iteration a step: finite, and visibly short of the solution.
  McfParams c = b;
  c.cg_max_iterations = 1;
  const Out oc = run(m, mcf(c));
  double dc = 0;
  for (Index i = 0; i < m.num_vertices(); ++i) {
    ASSERT_TRUE(std::isfinite(oc.x[i]) && std::isfinite(oc.y[i]) && std::isfinite(oc.z[i]));
    dc = std::max(dc, double(std::abs(oc.x[i] - oa.x[i])));
  }
  EXPECT_GT(dc, 100 * d);
}

TEST(Mcf, DeterministicAcrossThreadCounts) {
  shapes::Soup s = shapes::torus(3, 1, 120, 90);
  shapes::jitter(s, 0.02, 4);
  const Mesh m = shapes::mesh(std::move(s));
  McfParams p;
  p.iterations = 2;
  const Out one = test::run_threads(1, m, mcf(p));
  for (std::size_t t : {2, 8}) EXPECT_TRUE(test::same_bits(one, test::run_threads(t, m, mcf(p))));
}

TEST(Mcf, ZeroIterationsIsIdentity) {
  const Mesh m = noisy_cylinder();
  McfParams p;
  p.iterations = 0;
  EXPECT_TRUE(test::same_bits(run(m, mcf(p)), m));
}

TEST(Mcf, DegenerateMeshStaysFinite) {
  const Mesh m = shapes::mesh(test::degenerate_soup());
  for (McfSolver solver : {McfSolver::ldlt, McfSolver::cg})
    for (Boundary b : {Boundary::fixed, Boundary::free}) {
      McfParams p;
      p.boundary = b;
      p.solver = solver;
      p.time_step_rel = 1.0;
      const Out o = run(m, mcf(p));
      EXPECT_TRUE(test::all_finite(o));
      const Index iso = test::kDegenerateIsolated;
      EXPECT_EQ(o.x[iso], m.x[iso]);
      EXPECT_EQ(o.z[iso], m.z[iso]);
      EXPECT_NE(o.z[0], m.z[0]) << "the fan's centre flows";
      if (b == Boundary::free) {
        EXPECT_GT(o.stats.unusable, 0u) << "zero-area rings are kept";
      }
    }
  const Mesh flat = build_mesh({1, 1, 1}, {2, 2, 2}, {3, 3, 3}, {0, 1, 2});
  McfParams p;
  p.boundary = Boundary::free;
  EXPECT_TRUE(test::same_bits(run(flat, mcf(p)), flat));
}

TEST(Mcf, RejectsBadParameters) {
  const Mesh m = shapes::mesh(shapes::icosphere(1));
  std::vector<Real> x(m.num_vertices(), -7), y = x, z = x;
  auto expect = [&](const McfParams& p, const char* needle) {
    try {
      mcf_smooth(view(m), p, x, y, z);
      ADD_FAILURE() << needle;
    } catch (const InvalidInput& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
    EXPECT_EQ(x[0], -7);
  };
  McfParams p;
  p.time_step_rel = 0;
  expect(p, "time_step_rel");
  p = {};
  p.time_step = std::numeric_limits<double>::infinity();
  expect(p, "time_step");
  p = {};
  p.cg_tolerance = 0;
  expect(p, "cg_tolerance");
  p = {};
  p.cg_max_iterations = 0;
  expect(p, "cg_max_iterations");
  p = {};
  p.solver = McfSolver(9);
  expect(p, "solver");
  p = {};
  p.iterations = -1;
  expect(p, "iterations");
}

}  // namespace
