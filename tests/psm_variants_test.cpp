// Variant::robust of the PSM smoother (engine/psm.hpp, issue 8): one test per extension pinning
// its defining behaviour (data-driven lambda, back step, mollified curvature, automatic stop),
// plus determinism, scale invariance, the ablation identity (every part off is the paper's
// method), parameter checks and degenerate input. The paper variant itself is pinned by
// psm_test.cpp.
#include "engine/psm.hpp"

#include "engine/detail/median.hpp"
#include "engine/detail/psm_kernels.hpp"
#include "shapes.hpp"

#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <algorithm>
#include <bit>
#include <cstdint>
#include <cmath>
#include <cstring>
#include <limits>
#include <random>
#include <string>
#include <vector>

namespace {

using psm::Index;
using psm::Real;
using psm::SmoothParams;
namespace shapes = psm::shapes;

struct Pos {
  std::vector<Real> x, y, z;
  explicit Pos(std::size_t n = 0) : x(n), y(n), z(n) {}
  std::size_t size() const { return x.size(); }
  bool operator==(const Pos& o) const {
    auto eq = [](const std::vector<Real>& a, const std::vector<Real>& b) {
      return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(Real)) == 0;
    };
    return eq(x, o.x) && eq(y, o.y) && eq(z, o.z);
  }
};

Pos positions(const psm::Mesh& m) {
  Pos p;
  p.x.assign(m.x.begin(), m.x.end());
  p.y.assign(m.y.begin(), m.y.end());
  p.z.assign(m.z.begin(), m.z.end());
  return p;
}

Pos run(const psm::Mesh& m, const SmoothParams& prm, psm::SmoothStats* st = nullptr) {
  Pos o(m.num_vertices());
  const psm::SmoothStats s = psm::smooth(psm::view(m), prm, o.x, o.y, o.z);
  if (st) *st = s;
  return o;
}

bool all_finite(const Pos& p) {
  for (std::size_t i = 0; i < p.size(); ++i)
    if (!std::isfinite(p.x[i]) || !std::isfinite(p.y[i]) || !std::isfinite(p.z[i])) return false;
  return true;
}

SmoothParams robust(int iterations = psm::kDefaultRobustMaxIterations) {
  SmoothParams p;
  p.variant = psm::Variant::robust;
  p.iterations = iterations;
  return p;
}

// Icosphere of radius 1 with noise of amplitude `amp` along the radius (seeded).
psm::Mesh noisy_sphere(int level, double amp, std::uint64_t seed = 3) {
  shapes::Soup s = shapes::icosphere(level);
  for (Index i = 0; i < s.num_vertices(); ++i) {
    const double f = 1.0 + amp * shapes::hash_unit(seed, i);
    s.x[i] = Real(s.x[i] * f), s.y[i] = Real(s.y[i] * f), s.z[i] = Real(s.z[i] * f);
  }
  return shapes::mesh(std::move(s));
}

double mean_radius(const Pos& p) {
  double r = 0;
  for (std::size_t i = 0; i < p.size(); ++i)
    r += std::sqrt(double(p.x[i]) * p.x[i] + double(p.y[i]) * p.y[i] + double(p.z[i]) * p.z[i]);
  return r / double(p.size());
}

double radius_rms_error(const Pos& p) {  // distance to the unit sphere, RMS
  double s = 0;
  for (std::size_t i = 0; i < p.size(); ++i) {
    const double r =
        std::sqrt(double(p.x[i]) * p.x[i] + double(p.y[i]) * p.y[i] + double(p.z[i]) * p.z[i]);
    s += (r - 1) * (r - 1);
  }
  return std::sqrt(s / double(p.size()));
}

// ---- (b) back step -----------------------------------------------------------------------------

// The lambda's median (detail::lower_median_nonnegative) is element (n - 1) / 2 of the values
// >= 0, the value std::nth_element picks, for samples with negatives, NaN, -0, many equal values
// and values sharing their upper 16 bits, serial and on 1, 2 and 8 threads; -1 without samples.
// Sizes on both sides of the radix path's threshold (65536).
TEST(PsmRobust, MedianIsTheLowerMedianOfTheNonNegativeValues) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  for (const std::size_t n : {0u, 1u, 2u, 3u, 4u, 1000u, 100001u, 100002u}) {
    for (int kind = 0; kind < 3; ++kind) {
      std::vector<float> v(n);
      for (std::size_t i = 0; i < n; ++i) {
        const float r = u(rng);
        if (kind == 0) v[i] = r * 50;                          // spread
        else if (kind == 1) v[i] = 1.0f + r * 1e-4f;           // one upper digit, many lower
        else v[i] = float(int(r * 4));                         // few distinct values
        if (i % 7 == 3) v[i] = -1;                             // not sampled
        if (i % 11 == 5) v[i] = std::numeric_limits<float>::quiet_NaN();
        if (i % 13 == 6) v[i] = -0.0f;                         // counts as 0
      }
      std::vector<float> sample;
      for (const float x : v)
        if (x >= 0) sample.push_back(x);
      float want = -1;
      if (!sample.empty()) {
        const auto mid = sample.begin() + std::ptrdiff_t((sample.size() - 1) / 2);
        std::nth_element(sample.begin(), mid, sample.end());
        want = *mid == 0 ? 0.0f : *mid;
      }
      const auto bits = [](float x) { return std::bit_cast<std::uint32_t>(x); };
      EXPECT_EQ(bits(psm::detail::lower_median_nonnegative(v, false)), bits(want))
          << n << " " << kind;
      for (const std::size_t threads : {1u, 2u, 8u}) {
        tbb::global_control gc(tbb::global_control::max_allowed_parallelism, threads);
        EXPECT_EQ(bits(psm::detail::lower_median_nonnegative(v, true)), bits(want))
            << n << " " << kind << " " << threads << " threads";
      }
    }
  }
}

// The back step's purpose: a noisy sphere shrinks much less than under the paper's method or
// robust without it, and ends closer to the true sphere.
TEST(PsmRobust, BackStepShrinksASphereLess) {
  const psm::Mesh m = noisy_sphere(4, 0.02);
  SmoothParams paper;
  paper.variant = psm::Variant::paper;
  paper.iterations = 10;
  SmoothParams with = robust(10), without = robust(10);
  with.stop = without.stop = psm::StopRule::none;
  without.back_step = 0;
  const double r_paper = mean_radius(run(m, paper)), r_with = mean_radius(run(m, with)),
               r_without = mean_radius(run(m, without));
  const double e = psm::mean_edge_length(psm::view(m));
  std::printf("[ sphere ] mean radius after 10 iterations: paper %.5f, robust without back step "
              "%.5f, robust %.5f (e = %.4f)\n", r_paper, r_without, r_with, e);
  EXPECT_LT(1 - r_with, 0.5 * (1 - r_paper));
  EXPECT_LT(1 - r_with, 0.5 * (1 - r_without));
  EXPECT_LT(radius_rms_error(run(m, with)), radius_rms_error(run(m, paper)));
  EXPECT_LT(radius_rms_error(run(m, with)), 0.5 * radius_rms_error(positions(m)));
}

// ---- (a) data-driven lambda ----------------------------------------------------------------

// lambda follows the data: proportional to lambda_factor, larger for more noise (the median |k|
// of a noisier mesh is larger), independent of lambda_rel.
TEST(PsmRobust, LambdaIsEstimatedFromTheCurvatureField) {
  const psm::Mesh calm = noisy_sphere(4, 0.005), rough = noisy_sphere(4, 0.03);
  auto first_lambda = [](const psm::Mesh& m, double factor, double lambda_rel) {
    SmoothParams p = robust(1);
    p.lambda_factor = factor, p.lambda_rel = lambda_rel;
    psm::SmoothStats st;
    run(m, p, &st);
    return st.lambda;
  };
  const double a = first_lambda(rough, 1.0, 0.2);
  EXPECT_NEAR(first_lambda(rough, 2.0, 0.2), 2 * a, 1e-9 * a);
  EXPECT_EQ(first_lambda(rough, 1.0, 0.7), a);  // lambda_rel is not used
  EXPECT_GT(a, 1.4 * first_lambda(calm, 1.0, 0.2));
  // Off (factor 0): the fixed lambda_rel / e of the paper.
  const double e = psm::mean_edge_length(psm::view(rough));
  EXPECT_NEAR(first_lambda(rough, 0.0, 0.2), 0.2 / e, 1e-9 / e);
  // The clean unit sphere: every |k| is about 1, so lambda is about lambda_factor.
  EXPECT_NEAR(first_lambda(noisy_sphere(4, 0.0), 1.0, 0.2), 1.0, 0.05);
}

// Scaling the mesh by 1000 scales the result (lambda, tau, the stop rule all follow e).
TEST(PsmRobust, ScaleInvariant) {
  const psm::Mesh m = noisy_sphere(3, 0.03);
  Pos big = positions(m);
  for (auto* c : {&big.x, &big.y, &big.z})
    for (Real& v : *c) v *= 1000;
  const psm::Mesh mb = psm::build_mesh(big.x, big.y, big.z,
                                       std::vector<Index>(m.triangles.begin(), m.triangles.end()));
  psm::SmoothStats s1, s2;
  const Pos a = run(m, robust(), &s1), b = run(mb, robust(), &s2);
  EXPECT_EQ(s1.iterations_run, s2.iterations_run);
  EXPECT_NEAR(s2.lambda * 1000, s1.lambda, 1e-4 * s1.lambda);
  for (std::size_t i = 0; i < a.size(); ++i) {
    EXPECT_NEAR(b.x[i], 1000 * a.x[i], 1e-2);
    EXPECT_NEAR(b.y[i], 1000 * a.y[i], 1e-2);
    EXPECT_NEAR(b.z[i], 1000 * a.z[i], 1e-2);
  }
}

// ---- (c) mollified curvature -----------------------------------------------------------------

// Curvature read on a mollified copy: less noise in the curvature field, so the median |k|
// (and lambda) on a noisy sphere is closer to the true curvature 1.
TEST(PsmRobust, MollifiedCurvatureIsLessNoisy) {
  const psm::Mesh m = noisy_sphere(4, 0.02);
  auto first_lambda = [&](int mollify) {
    SmoothParams p = robust(1);
    p.lambda_factor = 1, p.mollify = mollify;
    psm::SmoothStats st;
    run(m, p, &st);
    return st.lambda;
  };
  const double raw = first_lambda(0), soft = first_lambda(2);
  std::printf("[ sphere ] median |k| (true 1): raw %.3f, on the mollified copy %.3f\n", raw, soft);
  EXPECT_GT(raw, 1.3);
  EXPECT_LT(std::abs(soft - 1), std::abs(raw - 1));
}

// ---- (d) automatic stop --------------------------------------------------------------------

// StopRule::back_ratio (the rule before the risk estimate, risk_test.cpp pins that one).
TEST(PsmRobust, BackRatioStopEndsOnAPlaneAndNeverExceedsTheMaximum) {
  shapes::Soup s = shapes::plane(30);
  const psm::Mesh flat = shapes::mesh(s);
  psm::SmoothStats st;
  const auto robust = [](int n = psm::kDefaultRobustMaxIterations) {
    SmoothParams p = ::robust(n);
    p.stop = psm::StopRule::back_ratio;
    return p;
  };
  run(flat, robust(), &st);  // nothing to remove: the first iteration moves nothing
  EXPECT_EQ(st.iterations_run, 1);
  EXPECT_TRUE(st.stopped);
  for (Index i = 0; i < s.num_vertices(); ++i) s.z[i] += Real(0.01 * shapes::hash_unit(7, i));
  const psm::Mesh noisy = shapes::mesh(s);
  for (const int max : {1, 3, 40, 200}) {
    run(noisy, robust(max), &st);
    EXPECT_LE(st.iterations_run, max);
    EXPECT_EQ(st.stopped, st.iterations_run < max) << max;
  }
  run(noisy, robust(200), &st);
  EXPECT_TRUE(st.stopped);
  EXPECT_LT(st.iterations_run, 200);
  SmoothParams off = robust(7);
  off.stop_ratio = 0;  // the ratio 0 turns the rule off
  run(noisy, off, &st);
  EXPECT_EQ(st.iterations_run, 7);
  EXPECT_FALSE(st.stopped);
}

// Stopped at k: the result is that of k iterations without the rule (the stop only truncates),
// for both rules.
TEST(PsmRobust, AutoStopTruncates) {
  const psm::Mesh m = noisy_sphere(3, 0.03);
  for (const psm::StopRule rule : {psm::StopRule::risk, psm::StopRule::back_ratio}) {
    psm::SmoothStats st;
    SmoothParams p0 = robust();
    p0.stop = rule;
    p0.normal_filter_max = 0;  // the stop alone (the stage after it: normal_filter_test.cpp)
    const Pos stopped = run(m, p0, &st);
    ASSERT_TRUE(st.stopped) << int(rule);
    ASSERT_GT(st.iterations_run, 1) << int(rule);
    SmoothParams p = p0;
    p.iterations = st.iterations_run, p.stop = psm::StopRule::none;
    EXPECT_TRUE(run(m, p) == stopped) << int(rule);
  }
}

// ---- determinism, composition, identity with the paper ------------------------------------------

TEST(PsmRobust, ThreadCountIndependent) {
  shapes::Soup s = shapes::torus(1.0, 0.35, 240, 120);  // 28800 vertices: many TBB chunks
  shapes::jitter(s, 0.004, 31);
  const psm::Mesh m = shapes::mesh(std::move(s));
  for (const int mollify : {0, 1}) {
    SmoothParams p = robust(4);
    p.mollify = mollify;
    Pos ref(m.num_vertices());
    psm::detail::smooth_reference(psm::view(m), p, ref.x, ref.y, ref.z);
    for (const std::size_t threads : {1u, 2u, 8u}) {
      tbb::global_control gc(tbb::global_control::max_allowed_parallelism, threads);
      EXPECT_TRUE(run(m, p) == ref) << threads << " threads, mollify " << mollify;
    }
    EXPECT_FALSE(ref == positions(m));
  }
}

TEST(PsmRobust, StepComposesToSmooth) {
  const psm::Mesh m = noisy_sphere(3, 0.03);
  SmoothParams p = robust(3);
  p.stop = psm::StopRule::none;
  const Pos want = run(m, p);
  const psm::StepParams sp = psm::resolve_step_params(p, psm::mean_edge_length(psm::view(m)));
  psm::StepWorkspace ws;
  Pos a = positions(m), b(a.size());
  for (int k = 0; k < 3; ++k) {
    const psm::StepStats st = psm::psm_step(psm::view(m), sp, {}, a.x, a.y, a.z, b.x, b.y, b.z, ws);
    EXPECT_GT(st.lambda, 0);
    EXPECT_GT(st.mean_displacement, 0);
    std::swap(a, b);
  }
  EXPECT_TRUE(a == want);
}

// Every extension off (fixed lambda, no back step, no mollify, no stop): the paper's method, to
// float rounding (the robust kernels are plain loops, the paper's are vectorised: same formulas).
TEST(PsmRobust, AllPartsOffIsThePaperMethod) {
  const psm::Mesh m = noisy_sphere(4, 0.02);
  SmoothParams paper;
  paper.variant = psm::Variant::paper;
  paper.iterations = 5;
  SmoothParams off = robust(5);
  off.lambda_factor = 0, off.back_step = 0, off.mollify = 0, off.stop = psm::StopRule::none;
  const Pos a = run(m, paper), b = run(m, off);
  const double e = psm::mean_edge_length(psm::view(m));
  double worst = 0;
  for (std::size_t i = 0; i < a.size(); ++i)
    worst = std::max({worst, double(std::abs(a.x[i] - b.x[i])), double(std::abs(a.y[i] - b.y[i])),
                      double(std::abs(a.z[i] - b.z[i]))});
  EXPECT_LT(worst, 1e-4 * e);
  // ring_weights reports the robust forward weights: they still sum to 1.
  const psm::RingWeights w = psm::ring_weights(psm::view(m), robust());
  for (Index i = 0; i < m.num_vertices(); ++i) {
    double s = w.self[i];
    for (Index k = m.vv_offsets[i]; k < m.vv_offsets[i + 1]; ++k) s += w.neighbor[k];
    EXPECT_NEAR(s, 1.0, 1e-5);
  }
}

// Rings larger than the update's slot block (512): the robust step stores its normalised weights
// piece by piece. A double cone whose two apexes have 700 neighbours: with every extension off,
// the stored weights are those the paper variant computes with its own scalar loop
// (ring_weights), to float rounding, and they sum to 1.
TEST(PsmRobust, WeightsOfRingsLargerThanABlock) {
  shapes::Soup s;
  const int n = 700;
  const Index top = s.add(0, 0, 0.3), bottom = s.add(0, 0, -0.3);
  for (int k = 0; k < n; ++k) {
    const double a = 2 * 3.14159265358979 * k / n;
    s.add(std::cos(a), std::sin(a), 0.02 * shapes::hash_unit(5, Index(k)));
  }
  for (int k = 0; k < n; ++k) {
    const Index a = Index(2 + k), b = Index(2 + (k + 1) % n);
    s.face(top, a, b);
    s.face(bottom, b, a);
  }
  const psm::Mesh m = shapes::mesh(std::move(s));
  ASSERT_GT(m.vv_offsets[top + 1] - m.vv_offsets[top], Index(512));
  SmoothParams off = robust(1);
  off.lambda_factor = 0, off.back_step = 0, off.mollify = 0, off.stop = psm::StopRule::none;
  SmoothParams paper;
  paper.variant = psm::Variant::paper;
  const psm::RingWeights wr = psm::ring_weights(psm::view(m), off),
                         wp = psm::ring_weights(psm::view(m), paper);
  for (const Index v : {top, bottom}) {
    double sum = wr.self[v];
    EXPECT_NEAR(wr.self[v], wp.self[v], 1e-5 * wp.self[v]);
    for (Index k = m.vv_offsets[v]; k < m.vv_offsets[v + 1]; ++k) {
      sum += wr.neighbor[k];
      EXPECT_NEAR(wr.neighbor[k], wp.neighbor[k], 1e-5 * wp.neighbor[k] + 1e-9) << v << " " << k;
    }
    EXPECT_NEAR(sum, 1.0, 1e-5);
  }
}

// ---- parameters, degenerate input ------------------------------------------------------------

TEST(PsmRobust, InvalidParametersThrow) {
  const psm::Mesh m = noisy_sphere(2, 0.01);
  auto bad = [&](auto edit, const char* word) {
    SmoothParams p = robust(2);
    edit(p);
    Pos o(m.num_vertices());
    try {
      psm::smooth(psm::view(m), p, o.x, o.y, o.z);
      ADD_FAILURE() << "no throw for " << word;
    } catch (const psm::InvalidInput& e) {
      EXPECT_NE(std::string(e.what()).find(word), std::string::npos) << e.what();
    }
  };
  bad([](SmoothParams& p) { p.back_step = 1.0; }, "back_step");
  bad([](SmoothParams& p) { p.back_step = -0.1; }, "back_step");
  bad([](SmoothParams& p) { p.lambda_factor = -1; }, "lambda_factor");
  bad([](SmoothParams& p) { p.lambda_factor = NAN; }, "lambda_factor");
  bad([](SmoothParams& p) { p.mollify = 11; }, "mollify");
  bad([](SmoothParams& p) { p.stop_ratio = -1; }, "stop_ratio");
  bad([](SmoothParams& p) { p.stop_ratio = 1.5; }, "stop_ratio");
  bad([](SmoothParams& p) { p.noise_sigma = -1e-3; }, "noise_sigma");
  bad([](SmoothParams& p) { p.noise_sigma = INFINITY; }, "noise_sigma");
  bad([](SmoothParams& p) { p.stop = psm::StopRule(7); }, "stop rule");
  bad([](SmoothParams& p) { p.kernel = psm::Kernel::paper; }, "kernel");
}

TEST(PsmRobust, DegenerateInputStaysFinite) {
  // Coincident vertices, zero-area faces, a bow-tie, an open plane with free boundary, pins.
  std::vector<psm::Mesh> meshes;
  {
    shapes::Soup s = shapes::icosphere(2);
    for (Index i = 0; i < 10; ++i) s.x[i] = s.y[i] = s.z[i] = 0;  // collapsed vertices
    meshes.push_back(shapes::mesh(std::move(s)));
  }
  meshes.push_back(shapes::mesh(shapes::bowtie()));
  {
    shapes::Soup s = shapes::plane(8);
    for (Index i = 0; i < s.num_vertices(); ++i) s.z[i] = 0, s.x[i] = s.x[i] * 1e-30f;
    meshes.push_back(shapes::mesh(std::move(s)));  // sliver faces
  }
  meshes.push_back(shapes::mesh(shapes::plane(8)));
  for (const psm::Mesh& m : meshes)
    for (const psm::Boundary b : {psm::Boundary::fixed, psm::Boundary::free})
      for (const int mollify : {0, 2}) {
        SmoothParams p = robust(6);
        p.boundary = b, p.mollify = mollify;
        EXPECT_TRUE(all_finite(run(m, p)));
        std::vector<std::uint8_t> pins(m.num_vertices(), 1);
        p.pinned = pins;
        EXPECT_TRUE(run(m, p) == positions(m));  // everything pinned: nothing moves
      }
}

}  // namespace
