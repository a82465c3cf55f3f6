// Umbrella smoothers (uniform Laplacian, Taubin lambda/mu, HC): the formulas against a plain
// reference, their defining behaviour on spheres and planes, and the shared conventions
// (determinism, identity, boundary, pinned, degenerate input, validation, cancellation).
#include "engine/laplacian.hpp"

#include "baseline_test_util.hpp"
#include "shapes.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

namespace {

using namespace psm;
using psm::test::Out;
using psm::test::run;
namespace shapes = psm::shapes;

Mesh noisy_sphere(int level, double amp, std::uint64_t seed = 5) {
  shapes::Soup s = shapes::icosphere(level, 1.0);
  shapes::jitter(s, amp, seed);
  return shapes::mesh(std::move(s));
}

auto laplacian(const LaplacianParams& p) {
  return [p](const MeshView& m, Span<Real> x, Span<Real> y, Span<Real> z) {
    return laplacian_smooth(m, p, x, y, z);
  };
}
auto taubin(const TaubinParams& p) {
  return [p](const MeshView& m, Span<Real> x, Span<Real> y, Span<Real> z) {
    return taubin_smooth(m, p, x, y, z);
  };
}
auto hc(const HcParams& p) {
  return [p](const MeshView& m, Span<Real> x, Span<Real> y, Span<Real> z) {
    return hc_smooth(m, p, x, y, z);
  };
}

// ---- plain double-precision references of the three update rules (SPEC 4) ------------------

using P3 = std::vector<std::array<double, 3>>;

P3 positions(const Mesh& m) {
  P3 p(m.num_vertices());
  for (Index i = 0; i < m.num_vertices(); ++i) p[i] = {m.x[i], m.y[i], m.z[i]};
  return p;
}

bool kept(const Mesh& m, Index i, bool fixed_boundary) {
  return (m.vertex_flags[i] & kIsolated) || (fixed_boundary && (m.vertex_flags[i] & psm::kFixedByBoundaryRule));
}

std::array<double, 3> ring_mean(const Mesh& m, const P3& q, Index i) {
  std::array<double, 3> s{0, 0, 0};
  const Index b = m.vv_offsets[i], e = m.vv_offsets[i + 1];
  for (Index k = b; k < e; ++k)
    for (int d = 0; d < 3; ++d) s[d] += q[m.vv[k]][d];
  for (int d = 0; d < 3; ++d) s[d] /= double(e - b);
  return s;
}

P3 umbrella_ref(const Mesh& m, P3 q, double step, bool fixed_boundary) {
  P3 o = q;
  for (Index i = 0; i < m.num_vertices(); ++i) {
    if (kept(m, i, fixed_boundary)) continue;
    const auto c = ring_mean(m, q, i);
    for (int d = 0; d < 3; ++d) o[i][d] = q[i][d] + step * (c[d] - q[i][d]);
  }
  return o;
}

P3 hc_ref(const Mesh& m, const P3& orig, const P3& q, double a, double bw) {
  const Index n = m.num_vertices();
  P3 p = q, b(n, {0, 0, 0}), o = q;
  for (Index i = 0; i < n; ++i) {
    if (kept(m, i, true)) continue;
    p[i] = ring_mean(m, q, i);
    for (int d = 0; d < 3; ++d) b[i][d] = p[i][d] - (a * orig[i][d] + (1 - a) * q[i][d]);
  }
  for (Index i = 0; i < n; ++i) {
    if (kept(m, i, true)) continue;
    const auto mb = ring_mean(m, b, i);
    for (int d = 0; d < 3; ++d) o[i][d] = p[i][d] - (bw * b[i][d] + (1 - bw) * mb[d]);
  }
  return o;
}

double max_diff(const Out& o, const P3& r) {
  double d = 0;
  for (std::size_t i = 0; i < r.size(); ++i)
    d = std::max(
        {d, std::abs(o.x[i] - r[i][0]), std::abs(o.y[i] - r[i][1]), std::abs(o.z[i] - r[i][2])});
  return d;
}

// An open mesh with boundary, interior and noise: a jittered cylinder.
Mesh noisy_cylinder() {
  shapes::Soup s = shapes::cylinder(1.0, 2.0, 24, 12);
  shapes::jitter(s, 0.03, 9);
  return shapes::mesh(std::move(s));
}

TEST(Laplacian, MatchesReferenceFormula) {
  const Mesh m = noisy_cylinder();
  LaplacianParams p;
  p.iterations = 3;
  p.lambda = 0.7;
  P3 r = positions(m);
  for (int k = 0; k < 3; ++k) r = umbrella_ref(m, r, 0.7, true);
  EXPECT_LT(max_diff(run(m, laplacian(p)), r), 2e-6);
  p.boundary = Boundary::free;
  r = positions(m);
  for (int k = 0; k < 3; ++k) r = umbrella_ref(m, r, 0.7, false);
  EXPECT_LT(max_diff(run(m, laplacian(p)), r), 2e-6);
}

TEST(Taubin, MatchesReferenceFormula) {
  const Mesh m = noisy_cylinder();
  TaubinParams p;
  p.iterations = 3;
  P3 r = positions(m);
  for (int k = 0; k < 3; ++k) r = umbrella_ref(m, umbrella_ref(m, r, 0.5, true), -0.53, true);
  EXPECT_LT(max_diff(run(m, taubin(p)), r), 2e-6);
}

TEST(Hc, MatchesReferenceFormula) {
  const Mesh m = noisy_cylinder();
  HcParams p;
  p.iterations = 3;
  p.alpha = 0.2;
  p.beta = 0.6;
  const P3 o = positions(m);
  P3 r = o;
  for (int k = 0; k < 3; ++k) r = hc_ref(m, o, r, 0.2, 0.6);
  EXPECT_LT(max_diff(run(m, hc(p)), r), 2e-6);
}

TEST(Laplacian, ShrinksSphereWhereTaubinBarelyDoes) {
  const Mesh m = shapes::mesh(shapes::icosphere(3, 1.0));
  LaplacianParams lp;
  lp.iterations = 20;
  TaubinParams tp;
  tp.iterations = 20;
  const double r_lap = test::radius_stats(run(m, laplacian(lp))).mean;
  const double r_tau = test::radius_stats(run(m, taubin(tp))).mean;
  const double r0 = test::radius_stats(m).mean;
  EXPECT_LT(r_lap, r0 - 0.02) << "uniform Laplacian must shrink the sphere";
  EXPECT_LT(std::abs(r_tau - r0), 0.1 * (r0 - r_lap)) << "Taubin must barely shrink it";
}

TEST(Laplacian, EveryMethodDenoisesASphere) {
  const Mesh m = noisy_sphere(3, 0.02);
  const double s0 = test::radius_stats(m).stddev;
  LaplacianParams lp;
  TaubinParams tp;
  HcParams hp;
  EXPECT_LT(test::radius_stats(run(m, laplacian(lp))).stddev, 0.35 * s0);
  EXPECT_LT(test::radius_stats(run(m, taubin(tp))).stddev, 0.5 * s0);
  EXPECT_LT(test::radius_stats(run(m, hc(hp))).stddev, 0.5 * s0);
}

TEST(Hc, KeepsVolumeBetterThanLaplacian) {
  const Mesh m = noisy_sphere(3, 0.02);
  const double v0 = test::volume(m);
  LaplacianParams lp;
  HcParams hp;
  lp.iterations = hp.iterations = 20;
  const double dv_lap = std::abs(test::volume(m, run(m, laplacian(lp))) - v0) / v0;
  const double dv_hc = std::abs(test::volume(m, run(m, hc(hp))) - v0) / v0;
  EXPECT_GT(dv_lap, 0.03);
  EXPECT_LT(dv_hc, 0.25 * dv_lap);
}

TEST(Laplacian, PlaneStaysPlaneForEveryMethod) {
  const auto tp = test::tilted_plane(16, 0.3);
  const Mesh m = shapes::mesh(tp.soup);
  LaplacianParams lp;
  TaubinParams ta;
  HcParams hp;
  for (const Out& o : {run(m, laplacian(lp)), run(m, taubin(ta)), run(m, hc(hp))}) {
    EXPECT_LT(test::max_plane_distance(o, tp.normal), 1e-6);
    EXPECT_FALSE(test::same_bits(o, m)) << "interior vertices should move within the plane";
  }
}

TEST(Laplacian, DeterministicAcrossThreadCounts) {
  shapes::Soup s = shapes::torus(3, 1, 120, 90);  // 10800 vertices: several chunks
  shapes::jitter(s, 0.02, 4);
  const Mesh m = shapes::mesh(std::move(s));
  LaplacianParams lp;
  TaubinParams tp;
  HcParams hp;
  for (std::size_t t : {2, 8}) {
    EXPECT_TRUE(test::same_bits(test::run_threads(1, m, laplacian(lp)),
                                test::run_threads(t, m, laplacian(lp))));
    EXPECT_TRUE(
        test::same_bits(test::run_threads(1, m, taubin(tp)), test::run_threads(t, m, taubin(tp))));
    EXPECT_TRUE(test::same_bits(test::run_threads(1, m, hc(hp)), test::run_threads(t, m, hc(hp))));
  }
}

TEST(Laplacian, ZeroIterationsIsIdentity) {
  const Mesh m = noisy_cylinder();
  LaplacianParams lp;
  TaubinParams tp;
  HcParams hp;
  lp.iterations = tp.iterations = hp.iterations = 0;
  for (const Out& o : {run(m, laplacian(lp)), run(m, taubin(tp)), run(m, hc(hp))}) {
    EXPECT_TRUE(test::same_bits(o, m));
    EXPECT_EQ(o.stats.iterations_run, 0);
    EXPECT_EQ(o.stats.max_displacement, 0);
  }
}

TEST(Laplacian, BoundaryFixedByDefaultAndFreeOnRequest) {
  const Mesh m = noisy_cylinder();
  LaplacianParams lp;
  TaubinParams tp;
  HcParams hp;
  for (const Out& o : {run(m, laplacian(lp)), run(m, taubin(tp)), run(m, hc(hp))}) {
    Index moved_interior = 0;
    for (Index i = 0; i < m.num_vertices(); ++i) {
      if (m.vertex_flags[i] & kBoundary) {
        EXPECT_EQ(o.x[i], m.x[i]);
        EXPECT_EQ(o.y[i], m.y[i]);
        EXPECT_EQ(o.z[i], m.z[i]);
      } else {
        moved_interior += o.x[i] != m.x[i];
      }
    }
    EXPECT_GT(moved_interior, 0u);
    EXPECT_EQ(o.stats.fixed_vertices, 48u);  // two rings of 24
  }
  lp.boundary = Boundary::free;
  const Out o = run(m, laplacian(lp));
  Index moved_boundary = 0;
  for (Index i = 0; i < m.num_vertices(); ++i)
    moved_boundary += (m.vertex_flags[i] & kBoundary) && o.z[i] != m.z[i];
  EXPECT_GT(moved_boundary, 40u);
  EXPECT_EQ(o.stats.fixed_vertices, 0u);
}

TEST(Laplacian, PinnedVerticesKeepTheirPositions) {
  const Mesh m = noisy_sphere(2, 0.03);
  std::vector<std::uint8_t> pin(m.num_vertices(), 0);
  for (Index i = 0; i < m.num_vertices(); i += 3) pin[i] = 1;
  LaplacianParams lp;
  TaubinParams tp;
  HcParams hp;
  lp.pinned = tp.pinned = hp.pinned = pin;
  for (const Out& o : {run(m, laplacian(lp)), run(m, taubin(tp)), run(m, hc(hp))}) {
    for (Index i = 0; i < m.num_vertices(); ++i) {
      if (pin[i]) {
        EXPECT_EQ(o.x[i], m.x[i]);
        EXPECT_EQ(o.z[i], m.z[i]);
      } else {
        EXPECT_NE(o.x[i], m.x[i]);
      }
    }
    EXPECT_EQ(o.stats.fixed_vertices, Index((m.num_vertices() + 2) / 3));
  }
}

TEST(Laplacian, DegenerateMeshStaysFinite) {
  const Mesh m = shapes::mesh(test::degenerate_soup());
  for (Boundary b : {Boundary::fixed, Boundary::free}) {
    LaplacianParams lp;
    TaubinParams tp;
    HcParams hp;
    lp.boundary = tp.boundary = hp.boundary = b;
    for (const Out& o : {run(m, laplacian(lp)), run(m, taubin(tp)), run(m, hc(hp))}) {
      EXPECT_TRUE(test::all_finite(o));
      const Index iso = test::kDegenerateIsolated;
      EXPECT_EQ(o.x[iso], m.x[iso]);
      EXPECT_EQ(o.y[iso], m.y[iso]);
      EXPECT_EQ(o.z[iso], m.z[iso]);
      EXPECT_NE(o.z[0], m.z[0]) << "the fan's centre is smoothed";
    }
  }
  // A mesh without faces is copied.
  const Mesh pts = build_mesh({0, 1}, {0, 0}, {0, 2}, {});
  EXPECT_TRUE(test::same_bits(run(pts, laplacian({})), pts));
  EXPECT_TRUE(test::same_bits(run(pts, hc({})), pts));
}

template <class Fn>
void expect_invalid(const Mesh& m, Fn fn, const std::string& needle) {
  std::vector<Real> x(m.num_vertices(), -7), y = x, z = x;
  try {
    fn(view(m), Span<Real>(x), Span<Real>(y), Span<Real>(z));
    ADD_FAILURE() << "expected InvalidInput naming " << needle;
  } catch (const InvalidInput& e) {
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
  }
  for (Real v : x) ASSERT_EQ(v, -7) << "output written before validation finished";
}

TEST(Laplacian, RejectsBadParameters) {
  const Mesh m = noisy_sphere(1, 0.01);
  auto lap = [](double l) {
    LaplacianParams p;
    p.lambda = l;
    return laplacian(p);
  };
  expect_invalid(m, lap(0), "lambda");
  expect_invalid(m, lap(1.5), "lambda");
  // The values in their shortest form (not six fixed decimals: 1e30 is not 31 digits).
  expect_invalid(m, lap(1e30), "lambda must be in (0, 1], got 1e+30");
  expect_invalid(m, lap(std::nan("")), "lambda");
  LaplacianParams it;
  it.iterations = -1;
  expect_invalid(m, laplacian(it), "iterations");
  auto tau = [](double l, double mu) {
    TaubinParams p;
    p.lambda = l;
    p.mu = mu;
    return taubin(p);
  };
  expect_invalid(m, tau(0.5, 0.1), "mu");
  expect_invalid(m, tau(0.5, -0.4), "-mu");  // lambda >= -mu: no pass band
  expect_invalid(m, tau(-0.5, -0.53), "lambda");
  auto hcp = [](double a, double b) {
    HcParams p;
    p.alpha = a;
    p.beta = b;
    return hc(p);
  };
  expect_invalid(m, hcp(-0.1, 0.5), "alpha");
  expect_invalid(m, hcp(0.1, 1.5), "beta");
  std::vector<std::uint8_t> pin(3, 1);
  LaplacianParams pp;
  pp.pinned = pin;
  expect_invalid(m, laplacian(pp), "pinned");
  LaplacianParams bp;
  bp.boundary = Boundary(7);
  expect_invalid(m, laplacian(bp), "boundary");
}

TEST(Laplacian, RejectsBadOutputs) {
  const Mesh m = noisy_sphere(1, 0.01);
  std::vector<Real> x(m.num_vertices()), y(x), z(x), shortv(3);
  EXPECT_THROW(laplacian_smooth(view(m), {}, shortv, y, z), InvalidInput);
  try {
    laplacian_smooth(view(m), {}, x, shortv, z);
    ADD_FAILURE();
  } catch (const InvalidInput& e) {
    EXPECT_NE(std::string(e.what()).find("out_y"), std::string::npos) << e.what();
  }
  // Output aliasing the input.
  Span<Real> in_x(const_cast<Real*>(m.x.data()), m.x.size());
  EXPECT_THROW(laplacian_smooth(view(m), {}, in_x, y, z), InvalidInput);
  EXPECT_THROW(laplacian_smooth(view(m), {}, x, x, z), InvalidInput);
  // Inconsistent view.
  MeshView v = view(m);
  v.y = v.y.subspan(1);
  EXPECT_THROW(laplacian_smooth(v, {}, x, y, z), InvalidInput);
}

TEST(Laplacian, CancelLeavesLastCompletedIterationAndProgressCounts) {
  const Mesh m = noisy_sphere(2, 0.03);
  LaplacianParams two;
  two.iterations = 2;
  const Out expect2 = run(m, laplacian(two));
  for (int n : {5, 6}) {  // both parities of the double buffering
    LaplacianParams p;
    p.iterations = n;
    int polls = 0, reported = 0;
    p.cancel = [&] { return ++polls > 2; };
    p.progress = [&](int k, double secs) {
      EXPECT_EQ(k, reported + 1);
      EXPECT_GE(secs, 0);
      reported = k;
    };
    std::vector<Real> x(m.num_vertices()), y(x), z(x);
    EXPECT_THROW(laplacian_smooth(view(m), p, x, y, z), Cancelled);
    EXPECT_EQ(reported, 2);
    EXPECT_TRUE(test::same_bits(x, expect2.x) && test::same_bits(y, expect2.y) &&
                test::same_bits(z, expect2.z));
  }
}

TEST(Laplacian, StatsReportDisplacement) {
  const Mesh m = noisy_sphere(2, 0.03);
  const Out o = run(m, laplacian({}));
  double d = 0;
  for (Index i = 0; i < m.num_vertices(); ++i)
    d = std::max(
        d, std::hypot(double(o.x[i]) - m.x[i], double(o.y[i]) - m.y[i], double(o.z[i]) - m.z[i]));
  EXPECT_DOUBLE_EQ(o.stats.max_displacement, d);
  EXPECT_EQ(o.stats.iterations_run, kDefaultLaplacianIterations);
  EXPECT_EQ(o.stats.unusable, 0u);
  EXPECT_EQ(o.stats.mean_edge, 0);
}

}  // namespace
