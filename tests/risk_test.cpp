// The noise-level estimate (engine/noise_level.hpp) and the risk-based stop of Variant::robust
// (engine/risk.hpp, StopRule::risk): the estimate recovers a known sigma on analytic shapes and
// scales with the mesh; the risk estimate tracks the true error along the normals iterate by
// iterate; the stop returns the iterate before the first rise, near the true minimum.
#include "engine/noise.hpp"
#include "engine/noise_level.hpp"
#include "engine/psm.hpp"
#include "engine/risk.hpp"
#include "engine/detail/vertex_normal.hpp"
#include "engine/metrics.hpp"
#include "io/mesh_io.hpp"
#include "noisy_mesh.hpp"
#include "shapes.hpp"
#include "test_support.hpp"

#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <numbers>
#include <random>
#include <utility>
#include <vector>

namespace {

using psm::Index;
using psm::Real;
namespace shapes = psm::shapes;

using psm::test::Noisy;
using psm::test::noisy;

psm::SmoothParams robust(int iterations = psm::kDefaultRobustMaxIterations) {
  psm::SmoothParams p;
  p.variant = psm::Variant::robust;
  p.iterations = iterations;
  return p;
}

// ---- the noise level ---------------------------------------------------------------------------

// Within 20% of the true sigma on a plane, a sphere and a cube (measured: 1.00-1.05 on the smooth
// shapes, up to 1.15 on the cube at 0.1 e).
TEST(NoiseLevel, RecoversGaussianNoiseOnAPlaneASphereAndACube) {
  struct Case {
    const char* name;
    shapes::Soup soup;
  };
  const Case cases[] = {{"plane", shapes::plane(80)},
                        {"sphere", shapes::icosphere(5)},
                        {"cube", shapes::cube(30)}};
  for (const Case& c : cases)
    for (const double level : {0.1, 0.3}) {
      const Noisy n = noisy(c.soup, level);
      const double est = psm::estimate_noise_sigma(n.view());
      std::printf("[ %s ] sigma %.3g e: estimate / true %.3f\n", c.name, level, est / n.sigma);
      // 20%: at low noise the cube's edges and corners read as a little noise (1.14-1.15 at
      // 0.1 e, the value depending on the compiler's rounding of the noisy positions).
      EXPECT_NEAR(est / n.sigma, 1.0, 0.2) << c.name << " " << level;
    }
}

TEST(NoiseLevel, CleanShapesReadAsAlmostNoiseless) {
  EXPECT_EQ(psm::estimate_noise_sigma(psm::view(shapes::mesh(shapes::plane(20)))), 0.0);
  const psm::Mesh sphere = shapes::mesh(shapes::icosphere(5));
  const double e = psm::mean_edge_length(psm::view(sphere));
  // What the sampling does not resolve of a smooth sphere: far below any noise worth removing.
  EXPECT_LT(psm::estimate_noise_sigma(psm::view(sphere)), 0.01 * e);
}

// Clean piecewise-planar tessellations as CAD exports write them, where (nearly) every vertex is
// on a crease or a corner: a cube of 12 triangles, a cube of 4 x 4 grids, a cylinder whose caps
// are fans (every vertex on a rim but the two centres) and a bipyramid over a square outline of
// 160 vertices. Turned by a generic rotation and moved far from the origin, so that the float
// coordinates are rounded off their planes.
std::vector<std::pair<const char*, shapes::Soup>> clean_cad_shapes() {
  std::vector<std::pair<const char*, shapes::Soup>> out;
  out.emplace_back("cube of 12 triangles", shapes::cube(1, 10.0));
  out.emplace_back("cube 4 x 4", shapes::cube(4, 10.0));
  const Index nu = 64;
  shapes::Soup cyl = shapes::cylinder(10, 20, int(nu), 1);  // rims: vertices [0, nu), [nu, 2 nu)
  const Index c0 = cyl.add(0, 0, 0), c1 = cyl.add(0, 0, 20);
  for (Index i = 0; i < nu; ++i) {
    const Index j = (i + 1) % nu;
    cyl.face(c0, j, i), cyl.face(c1, nu + i, nu + j);
  }
  out.emplace_back("capped cylinder", std::move(cyl));
  shapes::Soup bi;
  for (int t = 0; t < 160; ++t) {
    const double k = t % 40, side = t / 40;
    const double xy[4][2] = {{k, 0}, {40, k}, {40 - k, 40}, {0, 40 - k}};
    bi.add(xy[int(side)][0], xy[int(side)][1], 0);
  }
  const Index top = bi.add(20, 20, 15), bottom = bi.add(20, 20, -15);
  for (Index t = 0; t < 160; ++t) bi.face(top, t, (t + 1) % 160), bi.face(bottom, (t + 1) % 160, t);
  out.emplace_back("bipyramid", std::move(bi));
  for (auto& entry : out) {
    shapes::Soup& soup = entry.second;
    const double c = std::cos(0.7), sn = std::sin(0.7), c2 = std::cos(0.3), s2 = std::sin(0.3);
    for (std::size_t i = 0; i < soup.x.size(); ++i) {
      const double x = soup.x[i], y = soup.y[i], z = soup.z[i];
      const double x1 = c * x - sn * y, y1 = sn * x + c * y;  // about z, then about x
      soup.x[i] = Real(x1 + 1000.0);
      soup.y[i] = Real(c2 * y1 - s2 * z - 300.0);
      soup.z[i] = Real(s2 * y1 + c2 * z + 20.0);
    }
  }
  return out;
}

// They read as noiseless (each of their vertices is exactly piecewise planar, to the rounding of
// the coordinates), so the default smooth stops before its first step and returns them unchanged;
// the same shapes with noise still read as noisy. (Before: 0.45 mean edges of "noise" on the
// 12-triangle cube, whose default smooth lost 81% of its volume.)
TEST(NoiseLevel, CleanPiecewisePlanarTessellationsReadAsNoiseless) {
  for (auto& [name, soup] : clean_cad_shapes()) {
    const psm::Mesh m = shapes::mesh(soup);
    const psm::MeshView v = psm::view(m);
    EXPECT_EQ(psm::estimate_noise_sigma(v), 0.0) << name;
    std::vector<Real> x(v.num_vertices()), y(x.size()), z(x.size());
    const psm::SmoothStats st = psm::smooth(v, robust(), x, y, z);  // psm smooth's defaults
    EXPECT_EQ(st.iterations_run, 0) << name;
    EXPECT_TRUE(std::equal(x.begin(), x.end(), v.x.begin()) &&
                std::equal(y.begin(), y.end(), v.y.begin()) &&
                std::equal(z.begin(), z.end(), v.z.begin()))
        << name;
    const Noisy n = noisy(soup, 0.05);
    const double est = psm::estimate_noise_sigma(n.view());
    std::printf("[ %s ] noise 0.05 e: estimate / true %.3f\n", name, est / n.sigma);
    EXPECT_GT(est, 0.5 * n.sigma) << name;
  }
}

// Not every mesh with many coplanar face pairs reads as clean: a grid of spacing 10 whose heights
// are integers (a quantised range image) with noise of one quantum still reads its noise. (The
// exact vertices are about three quarters of it: under the 90% a clean tessellation needs.)
TEST(NoiseLevel, AQuantisedNoisyGridStillReadsItsNoise) {
  shapes::Soup g = shapes::plane(60);
  double var = 0;
  for (Index i = 0; i < g.num_vertices(); ++i) {
    g.x[i] *= 600, g.y[i] *= 600;  // spacing 10, integer coordinates
    // Uniform in [-1.73, 1.73) (standard deviation 1), rounded to an integer height.
    g.z[i] = Real(std::round(std::sqrt(3.0) * shapes::hash_unit(7, i)));
    var += double(g.z[i]) * g.z[i];
  }
  const double sigma = std::sqrt(var / g.num_vertices());
  const psm::Mesh m = shapes::mesh(g);
  const double est = psm::estimate_noise_sigma(psm::view(m));
  std::printf("quantised grid: sigma %.3f, estimate %.3f\n", sigma, est);
  EXPECT_GT(est, 0.5 * sigma);
}

TEST(NoiseLevel, ScalesWithTheMeshAndIgnoresThreadCount) {
  const Noisy n = noisy(shapes::icosphere(5), 0.2);
  const double a = psm::estimate_noise_sigma(n.view());
  Noisy big = n;
  for (auto* c : {&big.x, &big.y, &big.z})
    for (Real& v : *c) v *= 1024;  // a power of two: the float positions scale exactly
  EXPECT_NEAR(psm::estimate_noise_sigma(big.view()), 1024 * a, 1e-9 * 1024 * a);
  for (const std::size_t threads : {1u, 2u, 8u}) {
    tbb::global_control gc(tbb::global_control::max_allowed_parallelism, threads);
    EXPECT_EQ(psm::estimate_noise_sigma(n.view()), a) << threads;
  }
}

// The calibration is the variance the operator gives unit noise, computed, not sampled: on a
// plane whose only deviation is Gaussian noise along its normal, the estimate is the true sigma
// up to the sampling of the median of the mesh's own second differences (which averages out over
// seeds). Measured: the mean over 8 seeds 0.996 of the true sigma, single seeds 0.978-1.015.
// (Sampled with one fixed draw of unit noise, every estimate carried that draw's error: 1.019.)
TEST(NoiseLevel, TheCalibrationIsExactOnANoisyPlane) {
  double sum = 0;
  const int seeds = 8;
  for (int seed = 1; seed <= seeds; ++seed) {
    const Noisy n = noisy(shapes::plane(100), 0.02, std::uint64_t(seed));
    const double ratio = psm::estimate_noise_sigma(n.view()) / n.sigma;
    std::printf("seed %d: estimate / true %.4f\n", seed, ratio);
    EXPECT_NEAR(ratio, 1.0, 0.05) << seed;
    sum += ratio;
  }
  EXPECT_NEAR(sum / seeds, 1.0, 0.01);
}

// The same on shapes whose normals turn (a cube's edges and corners, a coarse sphere), against
// the definition written out: the operator of noise_level.hpp applied to unit noise at each
// vertex in turn gives each vertex's coefficients, the sum of their squares its variance, and
// the calibration is the median of |t| under the mixture of those Gaussians (found here by
// bisection over every vertex's erf). Taking the normals' dot products out of the engine's
// variance moves the cube's calibration by 2.3%, the sphere's by 1.1%.
TEST(NoiseLevel, TheCalibrationIsItsDefinition) {
  for (auto soup : {shapes::cube(10), shapes::icosphere(2)}) {
    const Noisy n = noisy(soup, 0.3);
    const psm::MeshView m = n.view();
    const Index nv = m.num_vertices();
    std::vector<double> nrm(3 * std::size_t(nv), 0.0);
    std::vector<char> ok(nv);
    for (Index i = 0; i < nv; ++i)
      ok[i] = psm::detail::unit_vertex_normal(m, i, &nrm[3 * std::size_t(i)]) &&
              !(m.vertex_flags[i] & (psm::kBoundary | psm::kNonManifold | psm::kIsolated));
    const auto dot = [&](Index a, Index b) {
      const double *p = &nrm[3 * std::size_t(a)], *q = &nrm[3 * std::size_t(b)];
      return p[0] * q[0] + p[1] * q[1] + p[2] * q[2];
    };
    // The second difference over the qualifying ring of a per-vertex first difference f (NaN
    // where it is not defined).
    const auto second_difference = [&](const std::vector<double>& f) {
      std::vector<double> v(nv, NAN);
      for (Index i = 0; i < nv; ++i) {
        if (!ok[i]) continue;
        double a = 0;
        int cnt = 0;
        for (Index k = m.vv_offsets[i]; k < m.vv_offsets[i + 1]; ++k)
          if (ok[m.vv[k]]) a += f[m.vv[k]], ++cnt;
        if (cnt > 0) v[i] = f[i] - a / cnt;
      }
      return v;
    };
    // The mesh's median |s|.
    std::vector<double> f(nv, 0.0);
    for (Index i = 0; i < nv; ++i) {
      if (!ok[i]) continue;
      const Index d = m.vv_offsets[i + 1] - m.vv_offsets[i];
      double u[3] = {0, 0, 0};
      for (Index k = m.vv_offsets[i]; k < m.vv_offsets[i + 1]; ++k) {
        const Index j = m.vv[k];
        u[0] += double(m.x[j]) - m.x[i], u[1] += double(m.y[j]) - m.y[i];
        u[2] += double(m.z[j]) - m.z[i];
      }
      const double* ni = &nrm[3 * std::size_t(i)];
      f[i] = -(ni[0] * u[0] + ni[1] * u[1] + ni[2] * u[2]) / d;
    }
    std::vector<double> s;
    for (const double v : second_difference(f))
      if (!std::isnan(v)) s.push_back(std::abs(v));
    std::nth_element(s.begin(), s.begin() + std::ptrdiff_t((s.size() - 1) / 2), s.end());
    const double num = s[(s.size() - 1) / 2];
    // Each vertex's variance: unit noise at vertex k alone, for every k.
    std::vector<double> var(nv, 0.0), xi(nv, 0.0);
    for (Index k0 = 0; k0 < nv; ++k0) {
      xi.assign(nv, 0.0), xi[k0] = 1;
      for (Index i = 0; i < nv; ++i) {
        if (!ok[i]) continue;
        double sc = 0;
        for (Index k = m.vv_offsets[i]; k < m.vv_offsets[i + 1]; ++k)
          sc += xi[m.vv[k]] * dot(i, m.vv[k]);
        f[i] = xi[i] - sc / (m.vv_offsets[i + 1] - m.vv_offsets[i]);
      }
      const std::vector<double> t = second_difference(f);
      for (Index i = 0; i < nv; ++i) var[i] += std::isnan(t[i]) ? 0.0 : t[i] * t[i];
    }
    std::vector<double> sd;
    const std::vector<double> probe = second_difference(f);  // which vertices have a t
    for (Index i = 0; i < nv; ++i)
      if (!std::isnan(probe[i])) sd.push_back(std::sqrt(var[i]));
    double lo = 0, hi = 10;
    for (int it = 0; it < 100; ++it) {
      const double mid = 0.5 * (lo + hi);
      double cdf = 0;
      for (const double d : sd) cdf += std::erf(mid / (d * std::sqrt(2.0)));
      (cdf < 0.5 * double(sd.size()) ? lo : hi) = mid;
    }
    const double calibration = num / psm::estimate_noise_sigma(m);
    std::printf("%u vertices: calibration %.6f, definition %.6f\n", unsigned(nv), calibration, lo);
    EXPECT_NEAR(calibration / lo, 1.0, 1e-4);
  }
}

// A random renumbering of the vertices and of the faces, and the result brought back.
struct Renumbered {
  psm::Mesh mesh;
  std::vector<Index> perm;  // new index of vertex i
};
// Also moved and scaled: p -> scale p + shift (seed 0: the numbering kept).
Renumbered renumbered(const psm::MeshView& v, std::uint32_t seed, Real scale = 1,
                      Real shift = 0) {
  const Index nv = v.num_vertices();
  Renumbered r;
  r.perm.resize(nv);
  for (Index i = 0; i < nv; ++i) r.perm[i] = i;
  std::mt19937 rng(seed);
  if (seed != 0) std::shuffle(r.perm.begin(), r.perm.end(), rng);
  std::vector<Real> x(nv), y(nv), z(nv);
  for (Index i = 0; i < nv; ++i) {
    const Index k = r.perm[i];
    x[k] = scale * v.x[i] + shift, y[k] = scale * v.y[i] - shift, z[k] = scale * v.z[i] + shift;
  }
  std::vector<Index> faces(v.num_faces());
  for (Index f = 0; f < v.num_faces(); ++f) faces[f] = f;
  if (seed != 0) std::shuffle(faces.begin(), faces.end(), rng);
  std::vector<Index> tri;
  for (const Index f : faces)
    for (int k = 0; k < 3; ++k) tri.push_back(r.perm[v.triangles[3 * std::size_t(f) + k]]);
  r.mesh = psm::build_mesh(x, y, z, tri);
  return r;
}

// The estimate is a property of the surface, not of how its vertices are numbered: the same
// noisy mesh renumbered at random gives the same estimate (to the rounding of sums taken in
// another ring order). (Sampled calibration noise drawn per vertex index: 0.0334 against 0.0348
// on fandisk with noise 0.3 e, shuffled.)
TEST(NoiseLevel, DoesNotDependOnTheVertexOrder) {
  for (auto soup : {shapes::icosphere(4), shapes::cube(16)}) {
    const Noisy n = noisy(soup, 0.2);
    const psm::MeshView v = n.view();
    const double a = psm::estimate_noise_sigma(v);
    const double b = psm::estimate_noise_sigma(psm::view(renumbered(v, 5).mesh));
    EXPECT_GT(a, 0.5 * n.sigma);
    EXPECT_NEAR(b, a, 1e-9 * a);
  }
}

// The defaults of psm smooth (robust, its stop and its normal-filtering stage) give the same
// surface whatever the vertex and face numbering, and after moving or scaling the mesh: the same
// stop, the same number of normal iterations, positions the same to the rounding of ring sums in
// another order. The stop and the stage are chosen by the risk estimate, whose Monte-Carlo probe
// must follow the geometry (point_cells.hpp). Cases whose stop and stage are below their caps.
TEST(Risk, TheDefaultSmoothDoesNotDependOnNumberingPlaceOrScale) {
  struct Case {
    const char* name;
    shapes::Soup soup;
    double level;
    bool stage_below_cap;  // the cube's stage keeps its maximum, 32
  };
  const Case cases[] = {{"cube", shapes::cube(16), 0.5, false},
                        {"cylinder", shapes::cylinder(0.5, 1, 64, 32), 0.3, true},
                        {"torus", shapes::torus(1.0, 0.4, 96, 48), 0.2, true},
                        {"sphere", shapes::uv_sphere(64, 32), 0.3, true}};
  struct Change {
    std::uint32_t seed;
    Real scale, shift;
  };
  const Change changes[] = {{1, 1, 0}, {2, 1, 0}, {3, 1, 0},  {0, 4, 0},
                            {0, 3, 0}, {0, 1, 0.125f}, {4, 0.1f, 2}};
  for (const Case& c : cases) {
    const Noisy n = noisy(c.soup, c.level);
    const psm::MeshView v = n.view();
    const Index nv = v.num_vertices();
    const double e = psm::mean_edge_length(v);
    std::vector<Real> ax(nv), ay(nv), az(nv);
    const psm::SmoothStats a = psm::smooth(v, robust(), ax, ay, az);
    EXPECT_GT(a.iterations_run, 1) << c.name;
    EXPECT_LT(a.iterations_run, psm::kDefaultRobustMaxIterations) << c.name;
    EXPECT_GT(a.normal_iterations, 0) << c.name;
    if (c.stage_below_cap) {
      EXPECT_LT(a.normal_iterations, psm::kDefaultNormalFilterMax) << c.name;
    }
    for (const Change& g : changes) {
      const Renumbered r = renumbered(v, g.seed, g.scale, g.shift);
      std::vector<Real> bx(nv), by(nv), bz(nv);
      const psm::SmoothStats b = psm::smooth(psm::view(r.mesh), robust(), bx, by, bz);
      const std::string what = std::string(c.name) + ", renumbering " + std::to_string(g.seed) +
                               ", scale " + std::to_string(g.scale) + ", shift " +
                               std::to_string(g.shift);
      EXPECT_EQ(b.iterations_run, a.iterations_run) << what;
      EXPECT_EQ(b.normal_iterations, a.normal_iterations) << what;
      double worst = 0, sum = 0;
      for (Index i = 0; i < nv; ++i) {
        const Index k = r.perm[i];
        const double d = std::max({std::abs((double(bx[k]) - g.shift) / g.scale - ax[i]),
                                   std::abs((double(by[k]) + g.shift) / g.scale - ay[i]),
                                   std::abs((double(bz[k]) - g.shift) / g.scale - az[i])});
        worst = std::max(worst, d), sum += d;
      }
      // Rounding (of ring sums in another order; of the moved coordinates, 2 against edges of
      // 0.007 in the last change), except where it tips a vertex across the printed conductance's
      // step (|k| at lambda, eq. 15): measured 0.0011 e at one vertex of the torus.
      EXPECT_LT(worst, 0.01 * e) << what;
      EXPECT_LT(sum / nv, (g.shift > 1 ? 1e-3 : 1e-5) * e) << what;
      std::printf("[ %s ] stop %d / %d, normal iterations %d / %d, worst %.2g e, mean %.2g e\n",
                  what.c_str(), a.iterations_run, b.iterations_run, a.normal_iterations,
                  b.normal_iterations, worst / e, sum / nv / e);
    }
  }
}

// A grid whose vertices are about 90% exactly planar, at the clean-tessellation rule's threshold
// (a 60 x 60 grid of integer coordinates, 9% of its interior vertices moved along z): the rule
// judges a sample, which must not depend on the numbering, nor on moving or scaling the mesh
// (sampled every k-th in index order, 15 of these 30 copies read 0 and the others the noise).
TEST(NoiseLevel, ThePlanarityRuleDoesNotDependOnNumberingPlaceOrScale) {
  shapes::Soup s = shapes::plane(60);
  for (Index i = 0; i < s.num_vertices(); ++i) {
    s.x[i] = std::round(60 * s.x[i]), s.y[i] = std::round(60 * s.y[i]);
    const bool interior = s.x[i] > 0 && s.x[i] < 60 && s.y[i] > 0 && s.y[i] < 60;
    if (interior && shapes::hash_unit(7, i) > 0.82) s.z[i] = Real(0.3 * shapes::hash_unit(8, i));
  }
  const psm::Mesh m = shapes::mesh(s);
  const double a = psm::estimate_noise_sigma(psm::view(m));
  int zero = 0, nonzero = 0;
  for (const std::uint32_t seed : {1u, 2u, 3u, 4u, 5u, 6u, 7u, 8u, 9u, 0u}) {
    for (const Real scale : {Real(1), Real(4), Real(3)}) {
      const Renumbered r = renumbered(psm::view(m), seed, scale, seed == 0 ? 0.125f : 0.0f);
      const double b = psm::estimate_noise_sigma(psm::view(r.mesh)) / scale;
      EXPECT_EQ(b == 0, a == 0) << "renumbering " << seed << ", scale " << scale;
      EXPECT_NEAR(b, a, 1e-6 * a) << "renumbering " << seed << ", scale " << scale;
      (b == 0 ? zero : nonzero) += 1;
    }
  }
  std::printf("estimate %.4g; %d of the changed copies read 0, %d their noise\n", a, zero, nonzero);
}

// Two hubs of 400,000 faces each over one rim (every vertex interior, each rim vertex next to
// both hubs): the calibration does not walk a hub's ring for each of its neighbours (that was
// quadratic: 2.5 s for hubs of 20,000 faces; here it would pass the test's time limit).
TEST(NoiseLevel, HubsOfManyFacesCostLinearTime) {
  const Index rim = 400000;
  shapes::Soup bicone;
  for (Index k = 0; k < rim; ++k) {
    const double a = 2 * std::numbers::pi * double(k) / rim;
    bicone.add(std::cos(a), std::sin(a), 0.002 * shapes::hash_unit(3, k));
  }
  const Index top = bicone.add(0, 0, 1), bottom = bicone.add(0, 0, -1);
  for (Index k = 0; k < rim; ++k)
    bicone.face(k, (k + 1) % rim, top), bicone.face((k + 1) % rim, k, bottom);
  const psm::Mesh m = shapes::mesh(bicone);
  const double est = psm::estimate_noise_sigma(psm::view(m));
  EXPECT_TRUE(std::isfinite(est) && est > 0) << est;
}

TEST(NoiseLevel, DegenerateInputs) {
  psm::Mesh none = shapes::mesh(shapes::bowtie());  // only boundary / non-manifold vertices
  EXPECT_EQ(psm::estimate_noise_sigma(psm::view(none)), 0.0);
  Noisy n = noisy(shapes::icosphere(4), 0.2);
  n.x[5] = NAN;  // a non-finite vertex is skipped, not propagated
  const double s = psm::estimate_noise_sigma(n.view());
  EXPECT_TRUE(std::isfinite(s));
  EXPECT_NEAR(s / n.sigma, 1.0, 0.2);
}

// ---- the risk estimate ---------------------------------------------------------------------------

// True mean squared error along the input normals: what R_k estimates.
double true_risk(const Noisy& n, const std::vector<Real>& x, const std::vector<Real>& y,
                 const std::vector<Real>& z) {
  const psm::MeshView in = n.view();
  double s = 0;
  for (Index i = 0; i < in.num_vertices(); ++i) {
    double nv[3];
    psm::detail::unit_vertex_normal(in, i, nv);
    const double d = nv[0] * (double(x[i]) - n.clean.x[i]) + nv[1] * (double(y[i]) - n.clean.y[i]) +
                     nv[2] * (double(z[i]) - n.clean.z[i]);
    s += d * d;
  }
  return s / double(in.num_vertices());
}

// Iterate by iterate, on a sphere and a cube at two noise levels: R_k (which never sees the
// clean mesh) stays within 0.2 sigma^2 of the true error T_k (the normals are read on the noisy
// input, so they see a little less of the noise than the true normals: a near-constant offset),
// falls where T_k falls, and its minimum is an iterate whose true error is within 10% of the
// best. R_0 = sigma^2.
TEST(Risk, TracksTheTrueErrorIterateByIterate) {
  for (const bool cube : {false, true})
    for (const double level : {0.1, 0.4}) {
      const Noisy n = noisy(cube ? shapes::cube(30) : shapes::icosphere(5), level);
      const char* name = cube ? "cube" : "sphere";
      const psm::MeshView in = n.view();
      const double s2 = n.sigma * n.sigma;
      psm::RiskTracker risk(in, n.sigma);
      EXPECT_DOUBLE_EQ(risk.initial_risk(), s2);
      const psm::StepParams sp =
          psm::resolve_step_params(robust(), psm::mean_edge_length(in));
      psm::StepWorkspace ws;
      std::vector<Real> ax = n.x, ay = n.y, az = n.z, bx(ax.size()), by(ax.size()), bz(ax.size());
      std::vector<double> r{risk.initial_risk()}, t{true_risk(n, n.x, n.y, n.z)};
      for (int k = 1; k <= 30; ++k) {
        psm::psm_step(in, sp, {}, ax, ay, az, bx, by, bz, ws);
        r.push_back(risk.advance(ws, sp.back_step, bx, by, bz));
        t.push_back(true_risk(n, bx, by, bz));
        EXPECT_NEAR(r[k], t[k], 0.2 * s2) << name << " level " << level << " iteration " << k;
        if (std::abs(t[k] - t[k - 1]) > 0.02 * s2) {
          EXPECT_EQ(r[k] < r[k - 1], t[k] < t[k - 1]) << name << " " << level << " " << k;
        }
        std::swap(ax, bx), std::swap(ay, by), std::swap(az, bz);
      }
      const auto kr = std::min_element(r.begin() + 1, r.end()) - r.begin();
      const double best = *std::min_element(t.begin() + 1, t.end());
      std::printf("[ %s %.1f e ] risk minimum at %d: true error %.3f sigma^2 (best %.3f)\n", name,
                  level, int(kr), t[kr] / s2, best / s2);
      EXPECT_LE(t[kr], 1.1 * best) << name << " " << level;
    }
}

// The stop: the first iterate whose risk rose is not taken; the one returned is within 10% of
// the best true error over 40 iterations. On the sphere the error has a minimum inside the 40
// (the shape erodes after it); on the cube the flat faces keep improving, so the rule must not
// stop early there. The stop alone: without the normal-filtering stage that follows it by
// default (which would improve on any stop).
TEST(Risk, StopEndsNearTheTrueMinimum) {
  for (const bool cube : {false, true}) {
    const Noisy n = noisy(cube ? shapes::cube(24) : shapes::icosphere(4), 0.3);
    const psm::MeshView in = n.view();
    psm::SmoothStats st;
    std::vector<Real> ox(n.x.size()), oy(ox.size()), oz(ox.size());
    psm::SmoothParams stop = robust();
    stop.normal_filter_max = 0;
    st = psm::smooth(in, stop, ox, oy, oz);
    EXPECT_EQ(st.normal_iterations, 0);
    if (!cube) {
      EXPECT_TRUE(st.stopped);
    }
    EXPECT_GT(st.noise_sigma, 0.8 * n.sigma);
    const double got = true_risk(n, ox, oy, oz);
    double best = true_risk(n, n.x, n.y, n.z);
    int best_k = 0;
    for (int k = 1; k <= 40; ++k) {
      psm::SmoothParams p = robust(k);
      p.stop = psm::StopRule::none;
      psm::smooth(in, p, ox, oy, oz);
      const double t = true_risk(n, ox, oy, oz);
      if (t < best) best = t, best_k = k;
    }
    std::printf("[ %s 0.3 e ] stopped at %d (true error %.4g), best %d (%.4g)\n",
                cube ? "cube" : "sphere", st.iterations_run, got, best_k, best);
    EXPECT_LE(got, 1.1 * best);
    if (cube) {
      EXPECT_GE(st.iterations_run, 0.8 * best_k);  // not stopped early
    }
  }
}

// The returned iterate is iterate k of a run without a stop (bytes), and the iterate after it
// has a larger risk than it, every earlier one a smaller or equal one than its predecessor.
TEST(Risk, StopReturnsTheIterateBeforeTheFirstRise) {
  const Noisy n = noisy(shapes::icosphere(4), 0.2);
  const psm::MeshView in = n.view();
  std::vector<Real> ox(n.x.size()), oy(ox.size()), oz(ox.size());
  psm::SmoothParams stop_only = robust();
  stop_only.normal_filter_max = 0;  // the stop alone (the stage after it: normal_filter_test.cpp)
  const psm::SmoothStats st = psm::smooth(in, stop_only, ox, oy, oz);
  ASSERT_TRUE(st.stopped);
  const int k = st.iterations_run;
  ASSERT_GT(k, 0);
  psm::SmoothParams p = robust(k);
  p.stop = psm::StopRule::none;
  std::vector<Real> px(ox.size()), py(ox.size()), pz(ox.size());
  psm::smooth(in, p, px, py, pz);
  EXPECT_TRUE(px == ox && py == oy && pz == oz);
  psm::RiskTracker risk(in, st.noise_sigma);
  const psm::StepParams sp = psm::resolve_step_params(p, psm::mean_edge_length(in));
  psm::StepWorkspace ws;
  std::vector<Real> ax = n.x, ay = n.y, az = n.z, bx(ax.size()), by(ax.size()), bz(ax.size());
  double last = risk.initial_risk();
  for (int j = 1; j <= k + 1; ++j) {
    psm::psm_step(in, sp, {}, ax, ay, az, bx, by, bz, ws);
    const double r = risk.advance(ws, sp.back_step, bx, by, bz);
    if (j <= k) {
      EXPECT_LE(r, last) << j;
    } else {
      EXPECT_GT(r, last);
    }
    last = r;
    std::swap(ax, bx), std::swap(ay, by), std::swap(az, bz);
  }
  // With a maximum below k the maximum ends it, not the rule.
  psm::SmoothParams shorter = robust(k - 1 > 0 ? k - 1 : 1);
  const psm::SmoothStats s2 = psm::smooth(in, shorter, px, py, pz);
  EXPECT_EQ(s2.iterations_run, shorter.iterations);
}

TEST(Risk, KnownSigmaOverridesTheEstimateAndZeroKeepsTheInput) {
  const Noisy n = noisy(shapes::icosphere(4), 0.2);
  std::vector<Real> ox(n.x.size()), oy(ox.size()), oz(ox.size());
  psm::SmoothParams p = robust();
  p.noise_sigma = 0.5 * n.sigma;
  const psm::SmoothStats half = psm::smooth(n.view(), p, ox, oy, oz);
  EXPECT_EQ(half.noise_sigma, 0.5 * n.sigma);
  p.noise_sigma.reset();
  const psm::SmoothStats est = psm::smooth(n.view(), p, ox, oy, oz);
  EXPECT_LT(half.iterations_run, est.iterations_run);  // less noise to remove: earlier
  p.noise_sigma = 0.0;  // a clean input: any smoothing only adds error
  const psm::SmoothStats zero = psm::smooth(n.view(), p, ox, oy, oz);
  EXPECT_EQ(zero.iterations_run, 0);
  EXPECT_TRUE(zero.stopped);
  EXPECT_TRUE(ox == n.x && oy == n.y && oz == n.z);
}

// Both refuse a view whose arrays do not fit together (the shared check of the smoothers).
TEST(NoiseLevel, InconsistentViewIsAClearError) {
  const Noisy n = noisy(shapes::icosphere(2), 0.2);
  psm::MeshView v = n.view();
  v.vertex_flags = v.vertex_flags.subspan(1);
  EXPECT_THROW(psm::estimate_noise_sigma(v), psm::InvalidInput);
  EXPECT_THROW(psm::RiskTracker(v, n.sigma), psm::InvalidInput);
}

TEST(Risk, RejectsBadArguments) {
  const Noisy n = noisy(shapes::icosphere(2), 0.2);
  EXPECT_THROW(psm::RiskTracker(n.view(), -1.0), psm::InvalidInput);
  EXPECT_THROW(psm::RiskTracker(n.view(), NAN), psm::InvalidInput);
  psm::RiskTracker risk(n.view(), n.sigma);
  psm::StepWorkspace ws;
  std::vector<Real> ox(n.x.size()), oy(ox.size()), oz(ox.size());
  EXPECT_THROW(risk.advance(ws, 0.9, ox, oy, oz), psm::InvalidInput);  // no step yet
  psm::SmoothParams paper;  // Variant::paper keeps no weights for the tracker
  const psm::StepParams sp = psm::resolve_step_params(paper, psm::mean_edge_length(n.view()));
  psm::psm_step(n.view(), sp, {}, n.x, n.y, n.z, ox, oy, oz, ws);
  EXPECT_THROW(risk.advance(ws, 0.9, ox, oy, oz), psm::InvalidInput);
  std::vector<Real> shorter(3);
  EXPECT_THROW(risk.advance(ws, 0.9, shorter, shorter, shorter), psm::InvalidInput);
}

// undo_last() takes the probe back to J_{k-1} p: after k + 1 advances and an undo, bitwise the
// probe of a tracker that advanced k times (and the risk of iterate k with it); not that of k + 1.
TEST(Risk, UndoTakesTheProbeBackOneIteration) {
  const Noisy n = noisy(shapes::icosphere(3), 0.3);
  const psm::MeshView in = n.view();
  const psm::StepParams sp = psm::resolve_step_params(robust(), psm::mean_edge_length(in));
  psm::RiskTracker a(in, n.sigma), b(in, n.sigma);
  psm::StepWorkspace ws;
  std::vector<Real> px(in.x.begin(), in.x.end()), py(in.y.begin(), in.y.end()),
      pz(in.z.begin(), in.z.end()), qx(px.size()), qy(px.size()), qz(px.size());
  const int k = 4;
  std::vector<Real> kx, ky, kz;  // iterate k
  for (int it = 0; it <= k; ++it) {
    psm::psm_step(in, sp, {}, px, py, pz, qx, qy, qz, ws);
    a.advance(ws, sp.back_step, qx, qy, qz);
    if (it < k) b.advance(ws, sp.back_step, qx, qy, qz);
    if (it == k - 1) kx = qx, ky = qy, kz = qz;
    std::swap(px, qx), std::swap(py, qy), std::swap(pz, qz);
  }
  ASSERT_EQ(a.probe().size(), b.probe().size());
  EXPECT_FALSE(std::equal(a.probe().begin(), a.probe().end(), b.probe().begin()));
  a.undo_last();
  EXPECT_TRUE(std::equal(a.probe().begin(), a.probe().end(), b.probe().begin()));
  EXPECT_EQ(a.risk(kx, ky, kz, a.probe()), b.risk(kx, ky, kz, b.probe()));
}

// The noisy mesh with `count` isolated vertices appended (away from it).
psm::Mesh with_isolated_vertices(const Noisy& n, int count) {
  std::vector<Real> x = n.x, y = n.y, z = n.z;
  for (int i = 0; i < count; ++i)
    x.push_back(5.0f + 0.001f * float(i)), y.push_back(5.0f), z.push_back(5.0f);
  const std::vector<Index> tri(n.clean.triangles.begin(), n.clean.triangles.end());
  return psm::build_mesh(x, y, z, tri);
}

// release_scratch() between steps changes no estimate: a tracker that frees its working memory
// after every advance() returns the same risks, bit for bit, as one that keeps it; undo_last()
// has nothing to take back after a release, and works again after the next advance().
TEST(Risk, ReleasingTheScratchChangesNoEstimate) {
  const Noisy n = noisy(shapes::icosphere(4), 0.3);
  // The sphere (the tracker borrows the workspace) and with isolated vertices (it cannot).
  const psm::Mesh sparse = with_isolated_vertices(n, 10000);
  psm::MeshView sparse_view = psm::view(sparse);
  for (const psm::MeshView& in : {n.view(), sparse_view}) {
    const psm::StepParams sp = psm::resolve_step_params(robust(), psm::mean_edge_length(in));
    psm::RiskTracker kept(in, n.sigma), released(in, n.sigma);
    psm::StepWorkspace ws;
    std::vector<Real> ax(in.x.begin(), in.x.end()), ay(in.y.begin(), in.y.end()),
        az(in.z.begin(), in.z.end()), bx(ax.size()), by(ax.size()), bz(ax.size());
    for (int k = 0; k < 6; ++k) {
      psm::psm_step(in, sp, {}, ax, ay, az, bx, by, bz, ws);
      const double a = kept.advance(ws, sp.back_step, bx, by, bz);
      const double b = released.advance(ws, sp.back_step, bx, by, bz);
      EXPECT_EQ(a, b) << "iteration " << k;
      released.release_scratch();
      EXPECT_THROW(released.undo_last(), psm::InvalidInput);
      ASSERT_EQ(kept.probe().size(), released.probe().size());
      EXPECT_TRUE(std::equal(kept.probe().begin(), kept.probe().end(), released.probe().begin()));
      EXPECT_EQ(kept.risk(bx, by, bz, kept.probe()), released.risk(bx, by, bz, released.probe()));
      std::swap(ax, bx), std::swap(ay, by), std::swap(az, bz);
    }
    psm::psm_step(in, sp, {}, ax, ay, az, bx, by, bz, ws);
    released.advance(ws, sp.back_step, bx, by, bz);
    EXPECT_NO_THROW(released.undo_last());
  }
}

// The step's forward result and the tracker's packed arrays live in the workspace's face records
// when those have room (about half as many faces as vertices), else in buffers of their own. A
// sphere with 10000 isolated vertices appended has too few faces for either; its smooth must
// match the sphere's alone, vertex for vertex and bit for bit (isolated vertices add nothing to
// any sum), and so must the iterations the risk stop and the normal stage chose.
TEST(Risk, TheTrackerWithoutTheWorkspacesRoomGivesTheSameRun) {
  const Noisy n = noisy(shapes::icosphere(4), 0.3);
  const Index nv = n.clean.num_vertices();
  const psm::Mesh big = with_isolated_vertices(n, 10000);
  const std::vector<Real> x(big.x.begin(), big.x.end());
  // Too small for the forward result (28 bytes a vertex) and for the tracker's (32).
  ASSERT_LT(std::size_t(big.num_faces()) * 64, std::size_t(big.num_vertices()) * 28);
  std::vector<Real> ax(nv), ay(nv), az(nv), bx(x.size()), by(x.size()), bz(x.size());
  const psm::SmoothStats a = psm::smooth(n.view(), robust(), ax, ay, az);
  const psm::SmoothStats b = psm::smooth(psm::view(big), robust(), bx, by, bz);
  EXPECT_EQ(a.iterations_run, b.iterations_run);
  EXPECT_EQ(a.normal_iterations, b.normal_iterations);
  EXPECT_TRUE(a.stopped);
  for (Index i = 0; i < nv; ++i) {
    ASSERT_EQ(ax[i], bx[i]) << i;
    ASSERT_EQ(ay[i], by[i]) << i;
    ASSERT_EQ(az[i], bz[i]) << i;
  }
  for (std::size_t i = nv; i < x.size(); ++i) ASSERT_EQ(bx[i], x[i]);  // isolated: kept
}

// ---- real meshes ---------------------------------------------------------------------------

// A CAD part and a scan from ../shared/data with the protocol's noise: the default robust
// smoother (risk stop) ends within 5% of its own best normal error and Ev over 40 iterations
// (which needs the clean mesh to find), and beats the back-step ratio rule where that rule
// stopped far from the minimum (bunny_small at 0.1 e: docs/QUALITY.md).
TEST(RiskRealData, StopIsNearTheOracleOnACadPartAndAScan) {
  PSM_REQUIRE_DATA();
  struct Case {
    const char* mesh;
    double level;
  };
  for (const Case c : {Case{"fandisk", 0.3}, Case{"bunny_small", 0.1}}) {
    const Noisy n = psm::test::noisy_data_mesh(c.mesh, c.level);
    const std::size_t nv = n.clean.num_vertices();
    const psm::Evaluator eval(psm::view(n.clean));
    std::vector<Real> ox(nv), oy(nv), oz(nv);
    const auto measure = [&](const psm::SmoothParams& p, psm::SmoothStats* st = nullptr) {
      const psm::SmoothStats s = psm::smooth(n.view(), p, ox, oy, oz);
      if (st) *st = s;
      psm::MeshView v = psm::view(n.clean);
      v.x = ox, v.y = oy, v.z = oz;
      return eval.evaluate(v, {.two_sided_hausdorff = false,
                               .hausdorff_sampling = psm::HausdorffSampling::vertices});
    };
    psm::SmoothStats st;
    psm::SmoothParams stop_only = robust();
    stop_only.normal_filter_max = 0;  // the stop alone; the stage: normal_filter_test.cpp
    const psm::QualityReport got = measure(stop_only, &st);
    double best_ne = 1e9, best_ev = 1e9;
    for (int k = 1; k <= psm::kDefaultRobustMaxIterations; ++k) {
      psm::SmoothParams p = robust(k);
      p.stop = psm::StopRule::none;
      const psm::QualityReport r = measure(p);
      best_ne = std::min(best_ne, r.normal_error_deg), best_ev = std::min(best_ev, r.ev_rel);
    }
    psm::SmoothParams ratio = robust();
    ratio.stop = psm::StopRule::back_ratio;
    psm::SmoothStats sr;
    const psm::QualityReport old = measure(ratio, &sr);
    std::printf("[ %s %.1f e ] risk stop at %d: %.2f deg / %.4f e; best %.2f / %.4f; ratio rule "
                "at %d: %.2f / %.4f\n", c.mesh, c.level, st.iterations_run, got.normal_error_deg,
                got.ev_rel, best_ne, best_ev, sr.iterations_run, old.normal_error_deg, old.ev_rel);
    EXPECT_LE(got.normal_error_deg, 1.05 * best_ne) << c.mesh;
    EXPECT_LE(got.ev_rel, 1.05 * best_ev) << c.mesh;
    EXPECT_LT(got.normal_error_deg, old.normal_error_deg) << c.mesh;
  }
}

}  // namespace
