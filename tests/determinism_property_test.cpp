// Determinism as a property (issue 5): for random meshes (jittered shapes, vertices and faces
// randomly permuted) and random parameters, build_mesh, PSM, every baseline and add_noise give
// identical bytes with 1, 2 and 8 threads. 8 threads run in an 8-slot task_arena, so they really
// interleave on a 2-core machine. Meshes have 10k-20k vertices so that the parallel loops (grains
// of 1024-4096) split into many chunks. Trials: PSM_PROPERTY_TRIALS (default 3); the seed of a
// failing trial is printed.
#include "robustness_util.hpp"

#include <gtest/gtest.h>
#include <tbb/global_control.h>
#include <tbb/task_arena.h>

#include <array>
#include <cstdlib>
#include <cstring>
#include <numeric>
#include <random>
#include <string>

namespace {

using namespace psm;
using namespace psm::robust;
using shapes::Soup;

Soup random_mesh(std::mt19937_64& rng) {
  Soup s;
  switch (rng() % 4) {
    case 0: s = shapes::icosphere(5); break;                              // 10242 vertices
    case 1: s = shapes::torus(1.0, 0.35, 150, 80); break;                 // 12000, genus 1
    case 2: s = shapes::cube(45); break;                                  // 12152, sharp edges
    default: s = shapes::plane(110, 0.15); break;                         // ~12k, open with a hole
  }
  const double e = 1.0 / std::sqrt(double(s.num_vertices()));
  shapes::jitter(s, std::uniform_real_distribution<double>(0.05, 0.5)(rng) * e, rng());
  // Random vertex order (indices of the faces follow) and random face order.
  std::vector<Index> perm(s.num_vertices());
  std::iota(perm.begin(), perm.end(), Index(0));
  std::shuffle(perm.begin(), perm.end(), rng);
  Soup p;
  p.x.resize(s.x.size()), p.y.resize(s.x.size()), p.z.resize(s.x.size());
  for (Index i = 0; i < s.num_vertices(); ++i)
    p.x[perm[i]] = s.x[i], p.y[perm[i]] = s.y[i], p.z[perm[i]] = s.z[i];
  std::vector<Index> order(s.num_faces());
  std::iota(order.begin(), order.end(), Index(0));
  std::shuffle(order.begin(), order.end(), rng);
  for (const Index f : order)
    p.face(perm[s.tri[3 * f]], perm[s.tri[3 * f + 1]], perm[s.tri[3 * f + 2]]);
  return p;
}

double log_uniform(std::mt19937_64& rng, double lo, double hi) {
  return std::exp(std::uniform_real_distribution<double>(std::log(lo), std::log(hi))(rng));
}

// Every method with parameters drawn from rng.
std::vector<Method> random_methods(std::mt19937_64& rng) {
  std::vector<Method> m;
  auto boundary = [&] { return rng() % 2 ? Boundary::free : Boundary::fixed; };
  {
    SmoothParams p;
    p.iterations = int(1 + rng() % 4);
    p.tau_rel = log_uniform(rng, 1e-2, 1e2);
    p.lambda_rel = log_uniform(rng, 1e-2, 1e2);
    p.kernel = rng() % 2 ? Kernel::paper : Kernel::heat;
    p.conductance = rng() % 2 ? Conductance::continuous : Conductance::printed;
    p.boundary = boundary();
    m.push_back({"psm", [p](const MeshView& v, Boundary, Span<Real> x, Span<Real> y,
                            Span<Real> z) { smooth(v, p, x, y, z); }});
  }
  {
    LaplacianParams p;
    p.iterations = int(1 + rng() % 5);
    p.lambda = std::uniform_real_distribution<double>(0.05, 1.0)(rng);
    p.boundary = boundary();
    m.push_back({"laplacian", [p](const MeshView& v, Boundary, Span<Real> x, Span<Real> y,
                                  Span<Real> z) { laplacian_smooth(v, p, x, y, z); }});
  }
  {
    TaubinParams p;
    p.iterations = int(1 + rng() % 5);
    p.boundary = boundary();
    m.push_back({"taubin", [p](const MeshView& v, Boundary, Span<Real> x, Span<Real> y,
                               Span<Real> z) { taubin_smooth(v, p, x, y, z); }});
  }
  {
    HcParams p;
    p.iterations = int(1 + rng() % 5);
    p.alpha = std::uniform_real_distribution<double>(0, 1)(rng);
    p.beta = std::uniform_real_distribution<double>(0, 1)(rng);
    p.boundary = boundary();
    m.push_back({"hc", [p](const MeshView& v, Boundary, Span<Real> x, Span<Real> y,
                           Span<Real> z) { hc_smooth(v, p, x, y, z); }});
  }
  {
    BilateralParams p;
    p.iterations = int(1 + rng() % 3);
    if (rng() % 2) p.sigma_c_rel = log_uniform(rng, 0.3, 2.0);
    if (rng() % 2) p.sigma_s_rel = log_uniform(rng, 0.05, 1.0);
    p.boundary = boundary();
    m.push_back({"bilateral", [p](const MeshView& v, Boundary, Span<Real> x, Span<Real> y,
                                  Span<Real> z) { bilateral_smooth(v, p, x, y, z); }});
  }
  {
    NimParams p;
    p.iterations = int(1 + rng() % 2);
    p.sigma_f_rel = log_uniform(rng, 0.5, 2.0);
    p.sigma_g_rel = log_uniform(rng, 0.2, 2.0);
    p.mollify = rng() % 2 == 0;
    p.boundary = boundary();
    m.push_back({"nim", [p](const MeshView& v, Boundary, Span<Real> x, Span<Real> y,
                            Span<Real> z) { nim_smooth(v, p, x, y, z); }});
  }
  {
    McfParams p;
    p.iterations = int(1 + rng() % 2);
    p.time_step_rel = log_uniform(rng, 1e-3, 1e-1);
    p.solver = rng() % 2 ? McfSolver::cg : McfSolver::ldlt;
    p.update_operator = rng() % 2 == 0;
    p.boundary = boundary();
    m.push_back({"mcf", [p](const MeshView& v, Boundary, Span<Real> x, Span<Real> y,
                            Span<Real> z) { mcf_smooth(v, p, x, y, z); }});
  }
  {
    NoiseParams p;
    p.level = std::uniform_real_distribution<double>(0.05, 1)(rng);
    p.seed = rng();
    p.direction = std::array{NoiseDirection::normal, NoiseDirection::random,
                             NoiseDirection::isotropic}[rng() % 3];
    m.push_back({"noise", [p](const MeshView& v, Boundary, Span<Real> x, Span<Real> y,
                              Span<Real> z) { add_noise(v, p, x, y, z); }});
  }
  return m;
}

// Runs fn with exactly `threads` threads allowed (8 in an 8-slot arena, over-subscribing).
template <class Fn>
void with_threads(int threads, Fn&& fn) {
  tbb::global_control gc(tbb::global_control::max_allowed_parallelism, std::size_t(threads));
  tbb::task_arena arena(threads);
  arena.execute(fn);
}

template <class T>
bool same_buffer(const T& a, const T& b) {
  return a.size() == b.size() &&
         (a.empty() || std::memcmp(a.data(), b.data(), a.size() * sizeof(a[0])) == 0);
}

bool same_mesh(const Mesh& a, const Mesh& b) {
  return same_buffer(a.x, b.x) && same_buffer(a.triangles, b.triangles) &&
         same_buffer(a.vv_offsets, b.vv_offsets) && same_buffer(a.vv, b.vv) &&
         same_buffer(a.edge_faces, b.edge_faces) && same_buffer(a.vf_offsets, b.vf_offsets) &&
         same_buffer(a.vf, b.vf) && same_buffer(a.vf_slots, b.vf_slots) &&
         same_buffer(a.vertex_flags, b.vertex_flags);
}

TEST(DeterminismProperty, SameBytesFor1And2And8Threads) {
  const char* env = std::getenv("PSM_PROPERTY_TRIALS");
  const int trials = env ? std::max(1, std::atoi(env)) : 3;
  const std::uint64_t base = std::getenv("PSM_PROPERTY_SEED")
                                 ? std::strtoull(std::getenv("PSM_PROPERTY_SEED"), nullptr, 10)
                                 : 20240501;  // fixed by default: CI failures reproduce
  for (int t = 0; t < trials; ++t) {
    const std::uint64_t seed = base + std::uint64_t(t);
    SCOPED_TRACE("trial seed " + std::to_string(seed) + " (PSM_PROPERTY_SEED=" +
                 std::to_string(seed) + " PSM_PROPERTY_TRIALS=1 reruns it)");
    std::mt19937_64 rng(seed);
    const Soup s = random_mesh(rng);
    const std::vector<Method> ms = random_methods(rng);

    Mesh mesh[3];
    const int counts[3] = {1, 2, 8};
    for (int k = 0; k < 3; ++k)
      with_threads(counts[k], [&] { mesh[k] = build_mesh(s.x, s.y, s.z, s.tri); });
    ASSERT_TRUE(same_mesh(mesh[0], mesh[1])) << "build_mesh, 1 vs 2 threads";
    ASSERT_TRUE(same_mesh(mesh[0], mesh[2])) << "build_mesh, 1 vs 8 threads";
    const MeshView v = view(mesh[0]);
    for (const Method& meth : ms) {
      Positions out[3];
      for (int k = 0; k < 3; ++k) {
        out[k] = Positions(mesh[0].num_vertices());
        with_threads(counts[k], [&] { meth.run(v, Boundary::fixed, out[k].x, out[k].y, out[k].z); });
      }
      EXPECT_TRUE(all_finite(out[0])) << meth.name;
      EXPECT_TRUE(same_bits(out[0], out[1])) << meth.name << ": 1 vs 2 threads differ";
      EXPECT_TRUE(same_bits(out[0], out[2])) << meth.name << ": 1 vs 8 threads differ";
      EXPECT_FALSE(same_bits(out[0], positions_of(v)))
          << meth.name << ": nothing moved (the property would hold vacuously)";
    }
  }
}

}  // namespace
