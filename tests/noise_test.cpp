// Noise (SPEC section 3): distribution per direction, seeding, thread independence, scale.
#include "engine/noise.hpp"

#include <gtest/gtest.h>
#include <tbb/global_control.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <numbers>
#include <vector>

#include "shapes.hpp"

namespace {

using psm::Index;
using psm::Mesh;
using psm::NoiseDirection;
using psm::NoiseParams;
using psm::Real;
namespace shapes = psm::shapes;

struct Noisy {
  std::vector<Real> x, y, z;
  psm::NoiseStats stats;
};

Noisy noisy(const Mesh& m, const NoiseParams& p) {
  Noisy r;
  r.x.resize(m.num_vertices());
  r.y.resize(m.num_vertices());
  r.z.resize(m.num_vertices());
  r.stats = psm::add_noise(psm::view(m), p, r.x, r.y, r.z);
  return r;
}

// Area-weighted unit vertex normals, computed independently of the library.
std::vector<std::array<double, 3>> normals(const Mesh& m) {
  std::vector<std::array<double, 3>> n(m.num_vertices(), {0, 0, 0});
  for (Index f = 0; f < m.num_faces(); ++f) {
    const Index a = m.triangles[3 * f], b = m.triangles[3 * f + 1], c = m.triangles[3 * f + 2];
    const double u[3] = {double(m.x[b]) - m.x[a], double(m.y[b]) - m.y[a], double(m.z[b]) - m.z[a]};
    const double v[3] = {double(m.x[c]) - m.x[a], double(m.y[c]) - m.y[a], double(m.z[c]) - m.z[a]};
    const double w[3] = {u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2],
                         u[0] * v[1] - u[1] * v[0]};
    for (Index i : {a, b, c})
      for (int d = 0; d < 3; ++d) n[i][d] += w[d];
  }
  for (auto& v : n) {
    const double l = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
    for (double& c : v) c /= l;
  }
  return n;
}

struct Moments {
  double mean = 0, sd = 0;
};
Moments moments(const std::vector<double>& s) {
  Moments m;
  for (double v : s) m.mean += v;
  m.mean /= double(s.size());
  for (double v : s) m.sd += (v - m.mean) * (v - m.mean);
  m.sd = std::sqrt(m.sd / double(s.size() - 1));
  return m;
}

const Mesh& big_sphere() {
  static const Mesh m = shapes::mesh(shapes::icosphere(6));  // 40962 vertices
  return m;
}

TEST(Noise, NormalDirectionIsGaussianAlongTheNormalOnly) {
  const Mesh& m = big_sphere();
  NoiseParams p;
  p.level = 0.1;
  p.direction = NoiseDirection::normal;
  const Noisy r = noisy(m, p);
  const double e = psm::mean_edge_length(psm::view(m));
  EXPECT_DOUBLE_EQ(r.stats.mean_edge, e);
  EXPECT_DOUBLE_EQ(r.stats.sigma, 0.1 * e);
  EXPECT_EQ(r.stats.unchanged, 0u);
  const auto n = normals(m);
  std::vector<double> s(m.num_vertices());
  double max_tangential = 0;
  Index within_1sd = 0;
  for (Index i = 0; i < m.num_vertices(); ++i) {
    const double d[3] = {double(r.x[i]) - m.x[i], double(r.y[i]) - m.y[i], double(r.z[i]) - m.z[i]};
    s[i] = d[0] * n[i][0] + d[1] * n[i][1] + d[2] * n[i][2];
    for (int k = 0; k < 3; ++k)
      max_tangential = std::max(max_tangential, std::abs(d[k] - s[i] * n[i][k]));
    if (std::abs(s[i]) <= r.stats.sigma) ++within_1sd;
  }
  const Moments mo = moments(s);
  const double sigma = r.stats.sigma, count = double(s.size());
  EXPECT_NEAR(mo.sd, sigma, 0.03 * sigma);
  EXPECT_NEAR(mo.mean, 0.0, 4 * sigma / std::sqrt(count));
  // Only float rounding of the output (|p| ~ 1) is off the normal.
  EXPECT_LT(max_tangential, 2e-7);
  // Gaussian shape: P(|X| <= sigma) = 68.27 %.
  EXPECT_NEAR(within_1sd / count, 0.6827, 0.01);
}

TEST(Noise, RandomDirectionIsUniformWithGaussianMagnitude) {
  // On a plane every vertex normal is +z, so noise along the normal (or along any one axis)
  // fails at once; the histograms of the direction's z component (uniform on [-1, 1] for
  // directions uniform on the sphere) and azimuth (uniform) catch laws that only look uniform to
  // moments (e.g. a normalised point of a cube: mean squares 1/3 too, by symmetry).
  const Mesh m = shapes::mesh(shapes::plane(200));  // 40401 vertices
  NoiseParams p;
  p.level = 0.2;
  p.direction = NoiseDirection::random;
  const Noisy r = noisy(m, p);
  const double sigma = r.stats.sigma;
  double sum_len2 = 0, mean[3] = {0, 0, 0}, sq[3] = {0, 0, 0};
  constexpr int kZBins = 10, kAzBins = 12;
  double zbin[kZBins] = {}, azbin[kAzBins] = {};
  const double count = m.num_vertices();
  for (Index i = 0; i < m.num_vertices(); ++i) {
    const double d[3] = {double(r.x[i]) - m.x[i], double(r.y[i]) - m.y[i], double(r.z[i]) - m.z[i]};
    const double l = std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
    sum_len2 += l * l;
    for (int k = 0; k < 3; ++k) {
      mean[k] += d[k] / count;
      if (l > 0) sq[k] += (d[k] / l) * (d[k] / l) / count;
    }
    if (l > 0) {
      zbin[std::min(kZBins - 1, int((d[2] / l + 1) / 2 * kZBins))] += 1;
      const double az = std::atan2(d[1], d[0]) + std::numbers::pi;
      azbin[std::min(kAzBins - 1, int(az / (2 * std::numbers::pi) * kAzBins))] += 1;
    }
  }
  // The signed magnitude is N(0, sigma): RMS length sigma. Each unit-direction component has
  // mean square 1/3 when directions are uniform on the sphere.
  EXPECT_NEAR(std::sqrt(sum_len2 / count), sigma, 0.03 * sigma);
  for (int k = 0; k < 3; ++k) {
    EXPECT_NEAR(mean[k], 0.0, 4 * sigma / std::sqrt(3 * count)) << k;
    EXPECT_NEAR(sq[k], 1.0 / 3.0, 0.01) << k;
  }
  // Each bin within 5 binomial standard deviations of its share (a normalised cube point is
  // off by about 20 of them at this count).
  auto check = [&](const double* bins, int nb, const char* what) {
    const double e = count / nb, sd = std::sqrt(e * (1 - 1.0 / nb));
    for (int k = 0; k < nb; ++k) EXPECT_NEAR(bins[k], e, 5 * sd) << what << " bin " << k;
  };
  check(zbin, kZBins, "z");
  check(azbin, kAzBins, "azimuth");
}

TEST(Noise, IsotropicIsIndependentPerCoordinate) {
  const Mesh& m = big_sphere();
  NoiseParams p;
  p.level = 0.3;
  p.direction = NoiseDirection::isotropic;
  const Noisy r = noisy(m, p);
  const double sigma = r.stats.sigma;
  std::vector<double> d[3];
  for (Index i = 0; i < m.num_vertices(); ++i) {
    d[0].push_back(double(r.x[i]) - m.x[i]);
    d[1].push_back(double(r.y[i]) - m.y[i]);
    d[2].push_back(double(r.z[i]) - m.z[i]);
  }
  const double count = m.num_vertices();
  for (int k = 0; k < 3; ++k) {
    const Moments mo = moments(d[k]);
    EXPECT_NEAR(mo.sd, sigma, 0.03 * sigma) << k;
    EXPECT_NEAR(mo.mean, 0.0, 4 * sigma / std::sqrt(count)) << k;
  }
  double cxy = 0, cyz = 0, cxz = 0;
  for (Index i = 0; i < m.num_vertices(); ++i)
    cxy += d[0][i] * d[1][i], cyz += d[1][i] * d[2][i], cxz += d[0][i] * d[2][i];
  EXPECT_NEAR(cxy / count / (sigma * sigma), 0.0, 0.03);
  EXPECT_NEAR(cyz / count / (sigma * sigma), 0.0, 0.03);
  EXPECT_NEAR(cxz / count / (sigma * sigma), 0.0, 0.03);
}

TEST(Noise, SeedDeterminesTheOutput) {
  const Mesh m = shapes::mesh(shapes::torus(1, 0.3, 40, 20));
  for (NoiseDirection dir :
       {NoiseDirection::normal, NoiseDirection::random, NoiseDirection::isotropic}) {
    NoiseParams p;
    p.direction = dir;
    p.seed = 42;
    const Noisy a = noisy(m, p), b = noisy(m, p);
    p.seed = 43;
    const Noisy c = noisy(m, p);
    EXPECT_EQ(a.x, b.x);
    EXPECT_EQ(a.y, b.y);
    EXPECT_EQ(a.z, b.z);
    Index differ = 0;
    for (Index i = 0; i < m.num_vertices(); ++i)
      differ += (a.x[i] != c.x[i] || a.y[i] != c.y[i] || a.z[i] != c.z[i]);
    EXPECT_EQ(differ, m.num_vertices()) << int(dir);
  }
}

TEST(Noise, SameBytesForAnyThreadCount) {
  const Mesh m = shapes::mesh(shapes::icosphere(5));
  for (NoiseDirection dir :
       {NoiseDirection::normal, NoiseDirection::random, NoiseDirection::isotropic}) {
    NoiseParams p;
    p.direction = dir;
    p.level = 0.5;
    std::vector<Noisy> runs;
    tbb::global_control allow(tbb::global_control::max_allowed_parallelism, 8);
    for (int threads : {1, 2, 8}) {
      tbb::task_arena arena(threads);
      arena.execute([&] { runs.push_back(noisy(m, p)); });
    }
    for (std::size_t k = 1; k < runs.size(); ++k) {
      const std::size_t bytes = m.num_vertices() * sizeof(Real);
      EXPECT_EQ(std::memcmp(runs[0].x.data(), runs[k].x.data(), bytes), 0) << int(dir) << " " << k;
      EXPECT_EQ(std::memcmp(runs[0].y.data(), runs[k].y.data(), bytes), 0) << int(dir) << " " << k;
      EXPECT_EQ(std::memcmp(runs[0].z.data(), runs[k].z.data(), bytes), 0) << int(dir) << " " << k;
    }
  }
}

TEST(Noise, LevelIsRelativeToTheMeanEdge) {
  // Scaling the mesh by s scales the noisy copy by s (same seed, same level).
  const double s = 3.75;
  shapes::Soup a = shapes::torus(1, 0.4, 30, 16);
  shapes::Soup b = a;
  for (Index i = 0; i < b.num_vertices(); ++i)
    b.x[i] *= Real(s), b.y[i] *= Real(s), b.z[i] *= Real(s);
  const Mesh ma = shapes::mesh(a), mb = shapes::mesh(b);
  for (NoiseDirection dir :
       {NoiseDirection::normal, NoiseDirection::random, NoiseDirection::isotropic}) {
    NoiseParams p;
    p.direction = dir;
    p.level = 0.25;
    const Noisy ra = noisy(ma, p), rb = noisy(mb, p);
    EXPECT_NEAR(rb.stats.sigma, s * ra.stats.sigma, 1e-6 * rb.stats.sigma);
    double worst = 0;
    for (Index i = 0; i < ma.num_vertices(); ++i) {
      worst = std::max(worst, std::abs(rb.x[i] - s * ra.x[i]));
      worst = std::max(worst, std::abs(rb.y[i] - s * ra.y[i]));
      worst = std::max(worst, std::abs(rb.z[i] - s * ra.z[i]));
    }
    EXPECT_LT(worst, 1e-5 * s) << int(dir);  // float rounding of coordinates ~ s * 1.4
  }
}

TEST(Noise, AbsoluteSigmaOverridesLevel) {
  const Mesh& m = big_sphere();
  NoiseParams p;
  p.level = 5;  // ignored
  p.sigma = 0.004;
  p.direction = NoiseDirection::isotropic;
  const Noisy r = noisy(m, p);
  EXPECT_EQ(r.stats.sigma, 0.004);
  std::vector<double> dx;
  for (Index i = 0; i < m.num_vertices(); ++i) dx.push_back(double(r.x[i]) - m.x[i]);
  EXPECT_NEAR(moments(dx).sd, 0.004, 0.03 * 0.004);
}

TEST(Noise, ZeroLevelIsTheIdentity) {
  const Mesh m = shapes::mesh(shapes::cube(3));
  NoiseParams p;
  p.level = 0;
  for (NoiseDirection dir :
       {NoiseDirection::normal, NoiseDirection::random, NoiseDirection::isotropic}) {
    p.direction = dir;
    const Noisy r = noisy(m, p);
    EXPECT_TRUE(std::equal(r.x.begin(), r.x.end(), m.x.begin()));
    EXPECT_TRUE(std::equal(r.y.begin(), r.y.end(), m.y.begin()));
    EXPECT_TRUE(std::equal(r.z.begin(), r.z.end(), m.z.begin()));
  }
}

TEST(Noise, IsolatedAndZeroNormalVerticesStay) {
  // Vertices 0-2: two coincident faces of opposite orientation (normals cancel); 3-5: a normal
  // triangle; 6: isolated.
  const Mesh m = psm::build_mesh({0, 1, 0, 2, 3, 2, 9}, {0, 0, 1, 0, 0, 1, 9},
                                 {0, 0, 0, 0, 0, 0, 9}, {0, 1, 2, 0, 2, 1, 3, 4, 5});
  NoiseParams p;
  p.sigma = 0.1;
  p.direction = NoiseDirection::normal;
  Noisy r = noisy(m, p);
  EXPECT_EQ(r.stats.unchanged, 4u);
  for (Index i : {0u, 1u, 2u, 6u}) EXPECT_EQ(r.z[i], m.z[i]) << i;
  for (Index i : {3u, 4u, 5u}) EXPECT_NE(r.z[i], m.z[i]) << i;
  p.direction = NoiseDirection::isotropic;
  r = noisy(m, p);
  EXPECT_EQ(r.stats.unchanged, 1u);
  EXPECT_EQ(r.x[6], m.x[6]);
  EXPECT_NE(r.x[0], m.x[0]);
}

// keep_boundary: the boundary (and non-manifold) vertices keep their positions, every other
// vertex gets the same noise as without it; without it they move too.
TEST(Noise, KeepBoundaryLeavesTheBoundaryClean) {
  const Mesh m = shapes::mesh(shapes::plane(20, 0.2));  // an outer and a hole boundary
  NoiseParams p;
  p.level = 0.2;
  const Noisy all = noisy(m, p);
  p.keep_boundary = true;
  const Noisy kept = noisy(m, p);
  Index boundary = 0, moved_all = 0;
  for (Index i = 0; i < m.num_vertices(); ++i) {
    const bool b = m.vertex_flags[i] & psm::kBoundary;
    boundary += b;
    if (b) {
      EXPECT_TRUE(kept.x[i] == m.x[i] && kept.y[i] == m.y[i] && kept.z[i] == m.z[i]) << i;
      moved_all += all.z[i] != m.z[i];
    } else {
      EXPECT_TRUE(kept.x[i] == all.x[i] && kept.y[i] == all.y[i] && kept.z[i] == all.z[i]) << i;
    }
  }
  EXPECT_GT(boundary, 80u);
  EXPECT_EQ(moved_all, boundary);
  EXPECT_EQ(kept.stats.unchanged, boundary);
}

TEST(Noise, RejectsBadArguments) {
  const Mesh m = shapes::mesh(shapes::cube(2));
  const Index n = m.num_vertices();
  std::vector<Real> x(n), y(n - 1), z(n);
  auto message = [&](auto&& f) {
    try {
      f();
    } catch (const psm::InvalidInput& e) {
      return std::string(e.what());
    }
    return std::string("no throw");
  };
  EXPECT_NE(message([&] { psm::add_noise(psm::view(m), {}, x, y, z); }).find("out_y has"),
            std::string::npos);
  y.resize(n);
  NoiseParams p;
  p.level = -1;
  EXPECT_NE(message([&] { psm::add_noise(psm::view(m), p, x, y, z); }).find("level"),
            std::string::npos);
  p.level = 0.1;
  p.sigma = std::nan("");
  EXPECT_NE(message([&] { psm::add_noise(psm::view(m), p, x, y, z); }).find("sigma"),
            std::string::npos);
  // A sigma that could push coordinates past the float range (a sample reaches 8.6 sigma) is
  // refused before anything is written; the largest that cannot is accepted, all finite.
  p.sigma = 1e300;
  std::fill(x.begin(), x.end(), Real(-7));
  EXPECT_NE(message([&] { psm::add_noise(psm::view(m), p, x, y, z); })
                .find("sigma 1e+300 could take coordinates (largest magnitude 0.5) out of the "
                      "float range"),
            std::string::npos)
      << message([&] { psm::add_noise(psm::view(m), p, x, y, z); });
  for (Real v : x) ASSERT_EQ(v, Real(-7));
  p.sigma = 1e37;
  p.direction = psm::NoiseDirection::isotropic;
  psm::add_noise(psm::view(m), p, x, y, z);
  for (Index i = 0; i < n; ++i)
    ASSERT_TRUE(std::isfinite(x[i]) && std::isfinite(y[i]) && std::isfinite(z[i])) << i;
  p.direction = psm::NoiseDirection::normal;
  // Writing into the input positions is refused.
  Mesh copy = m;
  EXPECT_NE(message([&] {
              psm::add_noise(psm::view(copy), {}, psm::Span<Real>(copy.x.data(), n), y, z);
            }).find("overlaps"),
            std::string::npos);
}

}  // namespace
