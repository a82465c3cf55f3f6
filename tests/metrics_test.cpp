// Evaluation metrics (SPEC section 3): point-triangle distance, the closest-point structure,
// Ev, normal error, Hausdorff, volume, displacement; against brute force and hand-computed cases.
#include "engine/metrics.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <tbb/global_control.h>
#include <tbb/task_arena.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <numbers>
#include <string>
#include <vector>

#include "engine/noise.hpp"
#include "engine/triangle_locator.hpp"
#include "io/mesh_io.hpp"
#include "shapes.hpp"
#include "test_support.hpp"

namespace {

using psm::Index;
using psm::Mesh;
using psm::Point3;
using psm::Real;
namespace shapes = psm::shapes;

double dist2(const Point3& a, const Point3& b) {
  return (a[0] - b[0]) * (a[0] - b[0]) + (a[1] - b[1]) * (a[1] - b[1]) +
         (a[2] - b[2]) * (a[2] - b[2]);
}

Point3 vertex(const Mesh& m, Index i) {
  return {m.x[i], m.y[i], m.z[i]};
}

// Brute force over every face with the library's exact primitive: the oracle for the locator.
struct Brute {
  double distance = std::numeric_limits<double>::infinity();
  Index face = Index(-1);
};
Brute brute_closest(const Mesh& m, const Point3& p) {
  double best = std::numeric_limits<double>::infinity();
  Brute r;
  for (Index f = 0; f < m.num_faces(); ++f) {
    const double d2 = psm::closest_point_on_triangle(p, vertex(m, m.triangles[3 * f]),
                                                     vertex(m, m.triangles[3 * f + 1]),
                                                     vertex(m, m.triangles[3 * f + 2]))
                          .distance_squared;
    if (d2 < best) best = d2, r.face = f;
  }
  r.distance = std::sqrt(best);
  return r;
}

Point3 random_point(std::uint64_t seed, std::uint64_t i, double scale) {
  return {scale * shapes::hash_unit(seed, 3 * i), scale * shapes::hash_unit(seed, 3 * i + 1),
          scale * shapes::hash_unit(seed, 3 * i + 2)};
}

// ---------------------------------------------------------------------------------------------
// Point-triangle

TEST(PointTriangle, HandComputedCases) {
  const Point3 a{0, 0, 0}, b{1, 0, 0}, c{0, 1, 0};
  struct Case {
    Point3 p, q;
  };
  const Case cases[] = {
      {{0.2, 0.2, 1.0}, {0.2, 0.2, 0}},    // above the interior
      {{0.2, 0.3, -2.0}, {0.2, 0.3, 0}},   // below the interior
      {{-1, -1, 0.5}, {0, 0, 0}},          // beyond vertex a
      {{2, -0.5, 0}, {1, 0, 0}},           // beyond vertex b
      {{-0.5, 3, 1}, {0, 1, 0}},           // beyond vertex c
      {{0.5, -1, 0}, {0.5, 0, 0}},         // beyond edge ab
      {{-2, 0.25, 3}, {0, 0.25, 0}},       // beyond edge ca
      {{1, 1, 0}, {0.5, 0.5, 0}},          // beyond edge bc
      {{0.25, 0.25, 0}, {0.25, 0.25, 0}},  // on the triangle
  };
  for (const Case& k : cases) {
    const psm::TriangleClosest r = psm::closest_point_on_triangle(k.p, a, b, c);
    EXPECT_NEAR(r.distance_squared, dist2(k.p, k.q), 1e-15) << k.p[0] << " " << k.p[1];
    for (int d = 0; d < 3; ++d) EXPECT_NEAR(r.point[d], k.q[d], 1e-15);
  }
}

TEST(PointTriangle, DegenerateTriangles) {
  // Collinear with c beyond b: the triangle is the segment a..c.
  auto r = psm::closest_point_on_triangle({1.5, 1, 0}, {0, 0, 0}, {1, 0, 0}, {2, 0, 0});
  EXPECT_DOUBLE_EQ(r.distance_squared, 1.0);
  EXPECT_DOUBLE_EQ(r.point[0], 1.5);
  r = psm::closest_point_on_triangle({3, 1, 0}, {0, 0, 0}, {1, 0, 0}, {2, 0, 0});
  EXPECT_DOUBLE_EQ(r.distance_squared, 2.0);
  // Two coincident corners: a segment.
  r = psm::closest_point_on_triangle({0.5, 2, 0}, {0, 0, 0}, {0, 0, 0}, {1, 0, 0});
  EXPECT_DOUBLE_EQ(r.distance_squared, 4.0);
  // All three coincident: a point.
  r = psm::closest_point_on_triangle({1, 2, 3}, {1, 1, 1}, {1, 1, 1}, {1, 1, 1});
  EXPECT_DOUBLE_EQ(r.distance_squared, 5.0);
  EXPECT_EQ(r.point, (Point3{1, 1, 1}));
}

// Is q on triangle (a, b, c)? For a proper triangle: in its plane with barycentrics >= 0; for a
// degenerate one: on one of its edges. Written independently of the library.
bool on_triangle(const Point3& q, const Point3& a, const Point3& b, const Point3& c, double tol) {
  auto sub = [](const Point3& u, const Point3& v) {
    return Point3{u[0] - v[0], u[1] - v[1], u[2] - v[2]};
  };
  auto dot = [](const Point3& u, const Point3& v) {
    return u[0] * v[0] + u[1] * v[1] + u[2] * v[2];
  };
  auto on_segment = [&](const Point3& u, const Point3& v) {
    const Point3 d = sub(v, u), w = sub(q, u);
    const double dd = dot(d, d);
    const double t = dd > 0 ? std::clamp(dot(w, d) / dd, 0.0, 1.0) : 0.0;
    const Point3 s{u[0] + t * d[0], u[1] + t * d[1], u[2] + t * d[2]};
    return dist2(q, s) <= tol * tol;
  };
  if (on_segment(a, b) || on_segment(b, c) || on_segment(c, a)) return true;
  // Solve q - a = s (b - a) + t (c - a) in least squares, by Gram-Schmidt (not the normal
  // equations, whose squared condition number would swamp slivers).
  const Point3 u = sub(b, a), v = sub(c, a), w = sub(q, a);
  const double uu = dot(u, u);
  if (!(uu > 0)) return false;
  const double k = dot(v, u) / uu;
  const Point3 vp{v[0] - k * u[0], v[1] - k * u[1], v[2] - k * u[2]};  // v without its u part
  const double vv = dot(vp, vp);
  if (!(vv > 0)) return false;
  const double t = dot(w, vp) / vv, s = dot(w, u) / uu - t * k;
  const Point3 back{a[0] + s * u[0] + t * v[0], a[1] + s * u[1] + t * v[1],
                    a[2] + s * u[2] + t * v[2]};
  const double eps = 1e-6;  // barycentric slack: tiny in distance even across a sliver's width
  return s >= -eps && t >= -eps && s + t <= 1 + eps && dist2(back, q) <= tol * tol;
}

TEST(PointTriangle, MatchesDenseSamplingOnRandomCases) {
  int degenerate = 0;
  for (std::uint64_t k = 0; k < 300; ++k) {
    Point3 a = random_point(11, 4 * k, 1), b = random_point(11, 4 * k + 1, 1),
           c = random_point(11, 4 * k + 2, 1);
    switch (k % 6) {
      case 1: {  // collinear, c anywhere on the line (also beyond a or b)
        const double t = 2 * shapes::hash_unit(12, k);
        c = {a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1]), a[2] + t * (b[2] - a[2])};
        ++degenerate;
        break;
      }
      case 2:
        b = a, ++degenerate;
        break;  // two coincident corners
      case 3:
        b = a, c = a, ++degenerate;
        break;   // a point
      case 4: {  // a sliver: c a hair off the line ab (1e-17: collinear up to rounding), so thin
                 // that the cross product's rounding matters
        const double off = std::array<double, 3>{1e-7, 1e-13, 1e-17}[(k / 6) % 3];
        c = {0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1]) + off, 0.5 * (a[2] + b[2])};
        break;
      }
      default:
        break;
    }
    const double scale = (k % 3 == 0) ? 0.3 : (k % 3 == 1 ? 2.0 : 10.0);  // near and far
    Point3 p = random_point(13, k, scale);
    if (k % 6 == 4 && (k / 6) % 2 == 1) {  // right above the sliver, inside its strip
      const Point3 ab{b[0] - a[0], b[1] - a[1], b[2] - a[2]};
      Point3 n{-ab[2], 0, ab[0]};  // ab x (0, 1, 0)
      const double l = std::sqrt(n[0] * n[0] + n[2] * n[2]);
      for (int d = 0; d < 3; ++d) p[d] = 0.4 * a[d] + 0.3 * b[d] + 0.3 * c[d] + 0.5 * n[d] / l;
    }
    const psm::TriangleClosest r = psm::closest_point_on_triangle(p, a, b, c);
    const double lmax = std::sqrt(std::max({dist2(a, b), dist2(b, c), dist2(c, a)}));
    // Documented accuracy: rounding only, but up to ~1e-8 longest edge on slivers.
    const double tol = (k % 6 == 4) ? 1e-8 * lmax : 1e-12;
    // The point returned is on the triangle and at the distance returned ...
    EXPECT_TRUE(on_triangle(r.point, a, b, c, tol)) << "case " << k;
    EXPECT_NEAR(dist2(p, r.point), r.distance_squared, 1e-12 * (1 + r.distance_squared)) << k;
    // ... and no sample of the triangle is closer; the best sample is within the grid spacing.
    const int n = 150;
    double best = std::numeric_limits<double>::infinity();
    for (int i = 0; i <= n; ++i)
      for (int j = 0; i + j <= n; ++j) {
        const double s = double(i) / n, t = double(j) / n;
        const Point3 q{a[0] + s * (b[0] - a[0]) + t * (c[0] - a[0]),
                       a[1] + s * (b[1] - a[1]) + t * (c[1] - a[1]),
                       a[2] + s * (b[2] - a[2]) + t * (c[2] - a[2])};
        best = std::min(best, dist2(p, q));
      }
    const double h = lmax / n;
    const double d = std::sqrt(r.distance_squared), ds = std::sqrt(best);
    EXPECT_LE(d, ds + tol) << "case " << k;
    EXPECT_GE(d, ds - h - tol) << "case " << k;
  }
  EXPECT_EQ(degenerate, 150);
}

TEST(PointTriangle, SliversStayWithinTheirBound) {
  // c at the midpoint of ab, lifted by w across; p straight above a point of the strip at height
  // h (1e-12 .. 1), so the exact distance is h (up to the rounding of this construction).
  // Projecting on the sliver's plane would be off by up to ~1e-16 L^2 / w; the documented bound is
  // ~1e-8 L.
  double worst = 0;
  for (double w : {1e-9, 1e-11, 1e-13, 1e-15}) {
    for (std::uint64_t k = 0; k < 200; ++k) {
      const Point3 a = random_point(41, 2 * k, 1), b = random_point(41, 2 * k + 1, 1);
      const Point3 c{0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1]) + w, 0.5 * (a[2] + b[2])};
      const Point3 ab{b[0] - a[0], b[1] - a[1], b[2] - a[2]};
      const double ln = std::sqrt(ab[0] * ab[0] + ab[2] * ab[2]);
      const Point3 n{-ab[2] / ln, 0, ab[0] / ln};  // unit normal of the strip: ab x (0, 1, 0)
      const double h = std::pow(10.0, -12 + 12 * (shapes::hash_unit(42, k) + 1) / 2);  // 1e-12..1
      const double f = 0.5 * (shapes::hash_unit(43, k) + 1);  // across the strip
      const double t = 0.5 + 0.4 * shapes::hash_unit(44, k);  // along ab
      Point3 p;
      for (int d = 0; d < 3; ++d)
        p[d] = (1 - t) * a[d] + t * b[d] +
               f * (c[d] - 0.5 * (a[d] + b[d])) * (1 - 2 * std::abs(t - 0.5)) + h * n[d];
      const double err =
          std::abs(std::sqrt(psm::closest_point_on_triangle(p, a, b, c).distance_squared) - h);
      worst = std::max(worst, err / std::sqrt(dist2(a, b)));
    }
  }
  EXPECT_LT(worst, 1e-8);
}

// ---------------------------------------------------------------------------------------------
// Closest-point structure

// Random triangles of sizes spread over five decades, some degenerate: stresses the R buckets.
Mesh random_soup(int count) {
  shapes::Soup s;
  for (int t = 0; t < count; ++t) {
    const Point3 o = random_point(21, std::uint64_t(t), 3.0);
    const double size = std::pow(10.0, -3 + 2.5 * (shapes::hash_unit(22, std::uint64_t(t)) + 1));
    Index v[3];
    for (int k = 0; k < 3; ++k) {
      const Point3 d = random_point(23, std::uint64_t(3 * t + k), size);
      v[k] = s.add(o[0] + d[0], o[1] + d[1], o[2] + d[2]);
    }
    if (t % 17 == 0) s.x[v[2]] = s.x[v[0]], s.y[v[2]] = s.y[v[0]], s.z[v[2]] = s.z[v[0]];
    s.face(v[0], v[1], v[2]);
  }
  return shapes::mesh(s);
}

void expect_locator_matches_brute_force(const Mesh& m, double near, double far, int queries) {
  const psm::TriangleLocator loc(psm::view(m));
  ASSERT_EQ(loc.num_faces(), m.num_faces());
  for (int i = 0; i < queries; ++i) {
    Point3 p;
    if (i % 4 == 3) {  // exactly at a vertex, and just off it
      const Index v = Index(i * 7919) % m.num_vertices();
      p = vertex(m, v);
      if (i % 8 == 7) p[0] += 1e-3;
    } else {
      p = random_point(31, std::uint64_t(i), i % 2 ? near : far);
    }
    const Brute b = brute_closest(m, p);
    const psm::TriangleLocator::Hit h = loc.closest(p);
    EXPECT_EQ(h.distance, b.distance) << "query " << i;
    EXPECT_EQ(h.face, b.face) << "query " << i;
    EXPECT_NEAR(std::sqrt(dist2(h.point, p)), h.distance, 1e-12 * (1 + h.distance));
  }
}

TEST(TriangleLocator, MatchesBruteForceOnAJitteredSphere) {
  shapes::Soup s = shapes::icosphere(3);
  shapes::jitter(s, 0.02);
  expect_locator_matches_brute_force(shapes::mesh(s), 1.2, 4.0, 600);
}

TEST(TriangleLocator, MatchesBruteForceOnACube) {
  expect_locator_matches_brute_force(shapes::mesh(shapes::cube(6, 2.0)), 1.5, 5.0, 600);
}

TEST(TriangleLocator, MatchesBruteForceOnTrianglesOfManySizes) {
  expect_locator_matches_brute_force(random_soup(800), 3.5, 20.0, 600);
}

TEST(TriangleLocator, DistancesSkipIsolatedVerticesAndCheckSizes) {
  const Mesh m = psm::build_mesh({0, 1, 0, 5}, {0, 0, 1, 5}, {0, 0, 0, 5}, {0, 1, 2});
  const psm::TriangleLocator loc(psm::view(m));
  std::vector<double> out(4, -1);
  loc.distances(m.x, m.y, m.z, out, m.vertex_flags);
  EXPECT_EQ(out[0], 0.0);
  EXPECT_TRUE(std::isnan(out[3]));
  loc.distances(m.x, m.y, m.z, out);
  // (5, 5, 5) projects beyond the hypotenuse: closest point (0.5, 0.5, 0).
  EXPECT_DOUBLE_EQ(out[3], std::sqrt(4.5 * 4.5 * 2 + 25));
  std::vector<double> small(3);
  EXPECT_THROW(loc.distances(m.x, m.y, m.z, small), psm::InvalidInput);
  // No faces: infinite distance.
  const Mesh empty = psm::build_mesh({0}, {0}, {0}, {});
  EXPECT_EQ(psm::TriangleLocator(psm::view(empty)).closest({1, 2, 3}).distance,
            std::numeric_limits<double>::infinity());
}

// ---------------------------------------------------------------------------------------------
// Ev

Mesh scaled(const shapes::Soup& soup, double s) {
  shapes::Soup t = soup;
  for (Index i = 0; i < t.num_vertices(); ++i)
    t.x[i] *= Real(s), t.y[i] *= Real(s), t.z[i] *= Real(s);
  return shapes::mesh(t);
}

TEST(Ev, MeshAgainstItselfIsZero) {
  for (const Mesh& m : {shapes::mesh(shapes::icosphere(3)), shapes::mesh(shapes::cube(5)),
                        shapes::mesh(shapes::plane(6, 0.2))}) {
    const psm::QualityReport q = psm::evaluate(psm::view(m), psm::view(m));
    EXPECT_EQ(q.ev, 0.0);
    EXPECT_EQ(q.ev_rel, 0.0);
    // Samples inside the faces lie on them only to rounding (the coordinates are about 1).
    EXPECT_LE(q.hausdorff, 1e-15);
    psm::EvalOptions at_vertices;
    at_vertices.hausdorff_sampling = psm::HausdorffSampling::vertices;
    EXPECT_EQ(psm::evaluate(psm::view(m), psm::view(m), at_vertices).hausdorff, 0.0);
    EXPECT_EQ(q.normal_error_deg, 0.0);
    EXPECT_EQ(q.max_displacement, 0.0);
    EXPECT_EQ(q.normal_faces, m.num_faces());
    EXPECT_DOUBLE_EQ(q.mean_edge_ref, psm::mean_edge_length(psm::view(m)));
  }
}

TEST(Ev, SphereAgainstALargerCopyIsTheRadiusGap) {
  // Every vertex of the radius-(r+d) copy lies on the ray through a vertex of the inscribed
  // (convex) polyhedron, inside that vertex's normal cone: its closest point is that vertex.
  const double r = 1.0, d = 0.01;
  const shapes::Soup soup = shapes::icosphere(4, r);
  const Mesh ref = shapes::mesh(soup), cand = scaled(soup, (r + d) / r);
  const psm::QualityReport q = psm::evaluate(psm::view(ref), psm::view(cand));
  EXPECT_NEAR(q.ev, d, 1e-6);
  EXPECT_NEAR(q.ev_rel, d / q.mean_edge_ref, 1e-6 / q.mean_edge_ref);
  EXPECT_NEAR(q.hausdorff_cand_to_ref, d, 1e-6);
  EXPECT_LE(q.hausdorff_ref_to_cand, d + 1e-6);
  EXPECT_EQ(q.hausdorff, std::max(q.hausdorff_cand_to_ref, q.hausdorff_ref_to_cand));
  EXPECT_NEAR(q.max_displacement, d, 1e-6);
  EXPECT_NEAR(q.normal_error_deg, 0.0, 1e-3);
}

TEST(Ev, HandComputedSingleTriangle) {
  const Mesh ref = psm::build_mesh({0, 1, 0}, {0, 0, 1}, {0, 0, 0}, {0, 1, 2});
  const double h = 0.25;
  // Whole triangle lifted by h: every vertex at distance h.
  const Mesh lifted = psm::build_mesh({0, 1, 0}, {0, 0, 1}, {Real(h), Real(h), Real(h)}, {0, 1, 2});
  EXPECT_DOUBLE_EQ(psm::evaluate(psm::view(ref), psm::view(lifted)).ev, h);
  // One corner lifted: the three vertices share the one face, so A(v) = area / 3 each and
  // Ev = sqrt((h^2 + 0 + 0) / 3) whatever the area.
  const Mesh corner = psm::build_mesh({0, 1, 0}, {0, 0, 1}, {Real(h), 0, 0}, {0, 1, 2});
  const psm::QualityReport q = psm::evaluate(psm::view(ref), psm::view(corner));
  EXPECT_DOUBLE_EQ(q.ev, h / std::sqrt(3.0));
  EXPECT_DOUBLE_EQ(q.hausdorff_cand_to_ref, h);
  // The candidate's normal is (h, h, 1). The reference's vertex 0 projects into the candidate
  // triangle, at the plane distance h / sqrt(1 + 2 h^2); its vertices 1 and 2 are on it.
  EXPECT_NEAR(q.hausdorff_ref_to_cand, h / std::sqrt(1 + 2 * h * h), 1e-7);
  EXPECT_NEAR(q.normal_error_deg, std::atan(h * std::sqrt(2.0)) * 180 / std::numbers::pi, 1e-5);
}

TEST(Ev, AreaWeightsFollowTheCandidate) {
  // Ev against brute force: candidate a different tessellation (icosphere 3 vs 2), jittered.
  shapes::Soup cs = shapes::icosphere(3, 1.0);
  shapes::jitter(cs, 0.01, 7);
  const Mesh ref = shapes::mesh(shapes::icosphere(2, 1.0)), cand = shapes::mesh(cs);
  psm::EvalOptions at_vertices;
  at_vertices.hausdorff_sampling = psm::HausdorffSampling::vertices;
  const psm::QualityReport q = psm::evaluate(psm::view(ref), psm::view(cand), at_vertices);
  double num = 0, den = 0, hc = 0, hr = 0;
  std::vector<double> area(cand.num_vertices(), 0);
  for (Index f = 0; f < cand.num_faces(); ++f) {
    const Point3 a = vertex(cand, cand.triangles[3 * f]),
                 b = vertex(cand, cand.triangles[3 * f + 1]),
                 c = vertex(cand, cand.triangles[3 * f + 2]);
    const Point3 u{b[0] - a[0], b[1] - a[1], b[2] - a[2]}, v{c[0] - a[0], c[1] - a[1], c[2] - a[2]};
    const Point3 n{u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]};
    const double A = 0.5 * std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
    for (int k = 0; k < 3; ++k) area[cand.triangles[3 * f + k]] += A / 3;
  }
  for (Index i = 0; i < cand.num_vertices(); ++i) {
    const double d = brute_closest(ref, vertex(cand, i)).distance;
    num += area[i] * d * d;
    den += area[i];
    hc = std::max(hc, d);
  }
  for (Index i = 0; i < ref.num_vertices(); ++i)
    hr = std::max(hr, brute_closest(cand, vertex(ref, i)).distance);
  EXPECT_NEAR(q.ev, std::sqrt(num / den), 1e-12 * q.ev);
  EXPECT_EQ(q.hausdorff_cand_to_ref, hc);
  EXPECT_EQ(q.hausdorff_ref_to_cand, hr);
  EXPECT_EQ(q.hausdorff, std::max(hc, hr));
  // Different connectivity: the index-matched metrics are undefined.
  EXPECT_TRUE(std::isnan(q.normal_error_deg));
  EXPECT_TRUE(std::isnan(q.max_displacement));
  EXPECT_EQ(q.normal_faces, 0u);
  // One-sided option.
  psm::EvalOptions one = at_vertices;
  one.two_sided_hausdorff = false;
  const psm::QualityReport q1 = psm::evaluate(psm::view(ref), psm::view(cand), one);
  EXPECT_TRUE(std::isnan(q1.hausdorff_ref_to_cand));
  EXPECT_EQ(q1.hausdorff, hc);
  EXPECT_EQ(q1.ev, q.ev);
  // Over the surfaces (the default) the samples include the vertices: at least those maxima,
  // and here more (the coarse reference's face centres are farther inside the finer sphere
  // than any vertex), the rest unchanged.
  const psm::QualityReport s = psm::evaluate(psm::view(ref), psm::view(cand));
  EXPECT_GE(s.hausdorff_cand_to_ref, hc);
  EXPECT_GT(s.hausdorff_ref_to_cand, hr);
  EXPECT_EQ(s.ev, q.ev);
  one.hausdorff_sampling = psm::HausdorffSampling::surface;
  EXPECT_EQ(psm::evaluate(psm::view(ref), psm::view(cand), one).hausdorff,
            s.hausdorff_cand_to_ref);
  // Both directions equal, to the bit, the brute-force max over the samples as
  // HausdorffSampling::surface defines them (so the queries the evaluator skips, where a
  // sample's distance to a near face cannot raise the max, change nothing).
  const double h = s.hausdorff_spacing;
  auto brute_surface = [&](const Mesh& from, const Mesh& to) {
    double best = 0;
    auto at = [&](const Point3& p) { best = std::max(best, brute_closest(to, p).distance); };
    for (Index i = 0; i < from.num_vertices(); ++i) at(vertex(from, i));
    for (Index f = 0; f < from.num_faces(); ++f) {
      Point3 c[3];
      for (int k = 0; k < 3; ++k) c[k] = vertex(from, from.triangles[3 * f + k]);
      double longest = 0;
      for (int k = 0; k < 3; ++k) {
        const Index ia = from.triangles[3 * f + k], ib = from.triangles[3 * f + (k + 1) % 3];
        const Point3 &a = c[k], &b = c[(k + 1) % 3];
        const Point3 d{b[0] - a[0], b[1] - a[1], b[2] - a[2]};
        const double l = std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
        longest = std::max(longest, l);
        // Each edge once, from its smaller vertex (of a closed mesh, one face runs it that way).
        if (ia > ib) continue;
        const double parts = std::max(2.0, std::ceil(l / h));
        for (double t = 1; t < parts; ++t)
          at({a[0] + t / parts * d[0], a[1] + t / parts * d[1], a[2] + t / parts * d[2]});
      }
      const double n = std::max(3.0, std::ceil(longest / h));
      for (double j = 1; j < n - 1; ++j)
        for (double k = 1; j + k < n; ++k) {
          const double u = j / n, v = k / n;
          at({c[0][0] + u * (c[1][0] - c[0][0]) + v * (c[2][0] - c[0][0]),
              c[0][1] + u * (c[1][1] - c[0][1]) + v * (c[2][1] - c[0][1]),
              c[0][2] + u * (c[1][2] - c[0][2]) + v * (c[2][2] - c[0][2])});
        }
    }
    return best;
  };
  EXPECT_EQ(s.hausdorff_cand_to_ref, brute_surface(cand, ref));
  EXPECT_EQ(s.hausdorff_ref_to_cand, brute_surface(ref, cand));
}

// ---------------------------------------------------------------------------------------------
// Normal error

Mesh rotated(const shapes::Soup& soup, double angle, int axis) {
  shapes::Soup t = soup;
  const double c = std::cos(angle), s = std::sin(angle);
  for (Index i = 0; i < t.num_vertices(); ++i) {
    double p[3] = {t.x[i], t.y[i], t.z[i]};
    const int u = (axis + 1) % 3, v = (axis + 2) % 3;
    const double pu = c * p[u] - s * p[v], pv = s * p[u] + c * p[v];
    p[u] = pu, p[v] = pv;
    t.x[i] = Real(p[0]), t.y[i] = Real(p[1]), t.z[i] = Real(p[2]);
  }
  return shapes::mesh(t);
}

// ---------------------------------------------------------------------------------------------
// Hausdorff over the surfaces

Mesh square(double size) {
  return psm::build_mesh({0, Real(size), Real(size), 0}, {0, 0, Real(size), Real(size)},
                         {0, 0, 0, 0}, {0, 1, 2, 0, 2, 3});
}

TEST(Hausdorff, AFaceSpanningAHoleIsSeen) {
  // Two triangles over a grid with a round hole of radius 0.2 in the middle: every vertex of
  // either mesh lies on the other (so the vertices alone read 0), but the middle of the square
  // is about 0.2 from the grid.
  const Mesh ref = shapes::mesh(shapes::plane(20, 0.2)), cand = square(1.0);
  psm::EvalOptions at_vertices;
  at_vertices.hausdorff_sampling = psm::HausdorffSampling::vertices;
  const psm::QualityReport v = psm::evaluate(psm::view(ref), psm::view(cand), at_vertices);
  EXPECT_EQ(v.hausdorff, 0.0);
  EXPECT_TRUE(std::isnan(v.hausdorff_spacing));
  const psm::QualityReport q = psm::evaluate(psm::view(ref), psm::view(cand));
  // The exact value, to within the 0.0025 spacing of a dense grid of queries by brute force
  // over the hole (elsewhere the square lies on the grid).
  double exact = 0;
  for (int j = 100; j <= 300; ++j)
    for (int i = 100; i <= 300; ++i)
      exact = std::max(exact, brute_closest(ref, {i / 400.0, j / 400.0, 0}).distance);
  EXPECT_GT(exact, 0.15);
  std::printf("hole: exact %.5f, sampled %.5f at spacing %.5f\n", exact,
              q.hausdorff_cand_to_ref, q.hausdorff_spacing);
  // A sampled max is a lower bound, and the samples are at most the spacing apart (the distance
  // is 1-Lipschitz): within the spacing below the exact value. The finer mesh sets the spacing.
  EXPECT_LE(q.hausdorff_cand_to_ref, exact + 0.0025);
  EXPECT_GE(q.hausdorff_cand_to_ref, exact - q.hausdorff_spacing);
  EXPECT_LE(q.hausdorff_spacing, psm::mean_edge_length(psm::view(ref)));
  EXPECT_EQ(q.hausdorff_ref_to_cand, 0.0);
  EXPECT_EQ(q.hausdorff, q.hausdorff_cand_to_ref);
  // A finer spacing gets closer.
  psm::EvalOptions fine;
  fine.hausdorff_spacing_rel = 0.25;
  const psm::QualityReport f = psm::evaluate(psm::view(ref), psm::view(cand), fine);
  EXPECT_NEAR(f.hausdorff_spacing, 0.25 * q.hausdorff_spacing, 1e-12);
  EXPECT_GE(f.hausdorff_cand_to_ref, exact - f.hausdorff_spacing);
  EXPECT_LE(f.hausdorff_cand_to_ref, exact + 0.0025);
  // At a spacing past the square's edges its samples are its vertices, the midpoints of its
  // edges and the centroids of its two faces: only the diagonal's midpoint, the middle of the
  // square, lies over the hole.
  psm::EvalOptions coarse;
  coarse.hausdorff_spacing_rel = 20;
  const psm::QualityReport c = psm::evaluate(psm::view(ref), psm::view(cand), coarse);
  EXPECT_EQ(c.hausdorff_cand_to_ref, brute_closest(ref, {0.5, 0.5, 0}).distance);
  EXPECT_GT(c.hausdorff_cand_to_ref, 0.15);
  // One triangle around the hole, its edges 0.24 from the middle (on the grid nearly
  // everywhere): only the samples inside the face see the hole from the candidate's side.
  const double s3 = 0.48 * std::sqrt(3.0) / 2;
  const Mesh tri = psm::build_mesh({0.5f, Real(0.5 - s3), Real(0.5 + s3)}, {0.98f, 0.26f, 0.26f},
                                   {0, 0, 0}, {0, 1, 2});
  EXPECT_EQ(psm::evaluate(psm::view(ref), psm::view(tri), at_vertices).hausdorff_cand_to_ref,
            0.0);
  const psm::QualityReport t = psm::evaluate(psm::view(ref), psm::view(tri));
  EXPECT_GE(t.hausdorff_cand_to_ref, exact - t.hausdorff_spacing);
  EXPECT_LE(t.hausdorff_cand_to_ref, exact + 0.0025);
}

TEST(Hausdorff, AHugeFaceAgainstAFineMeshStaysWithinTheSampleBudget) {
  // A reference of two triangles 1000 wide against a candidate of 10,201 vertices in its
  // corner: sampling the reference at the candidate's spacing (0.01) would take about 10^10
  // queries; the spacing is coarsened to the budget. The far corner of the reference is a
  // vertex, 999 sqrt 2 from the candidate's corner (1, 1).
  const Mesh ref = square(1000.0), cand = shapes::mesh(shapes::plane(100));
  const psm::QualityReport q = psm::evaluate(psm::view(ref), psm::view(cand));
  EXPECT_NEAR(q.hausdorff_ref_to_cand, 999 * std::sqrt(2.0), 1e-9);
  EXPECT_EQ(q.hausdorff_cand_to_ref, 0.0);
  // The samples of the reference at its spacing, as HausdorffSampling::surface defines them:
  // within the budget, and not far inside it (the spacing grows by steps of 1.125 at least).
  const double h = q.hausdorff_spacing, side = 1000, diagonal = side * std::sqrt(2.0);
  auto parts = [&](double l) { return std::max(2.0, std::ceil(l / h)); };
  const double n = std::max(3.0, std::ceil(diagonal / h));
  const double samples = 4 * (parts(side) - 1) + (parts(diagonal) - 1) + 2 * (n - 1) * (n - 2) / 2;
  const double budget = psm::kHausdorffSampleBudget * double(4 + cand.num_vertices()) + 65536;
  EXPECT_LE(samples, budget);
  EXPECT_GT(samples, budget / 4);
  EXPECT_GT(h, 1.0);
}

TEST(Evaluate, ANonFiniteCoordinateIsRefused) {
  // A diverged result (a coordinate at infinity or NaN) has no distance to measure: a clear
  // error naming the vertex, in either role, where it had made the surface sampling run without
  // end (a NaN floor for its budget) and every locator query visit every face.
  const Mesh ref = shapes::mesh(shapes::icosphere(2));
  constexpr Real kInf = std::numeric_limits<Real>::infinity();
  for (const Real bad : {kInf, -kInf, std::numeric_limits<Real>::quiet_NaN()}) {
    Mesh cand = ref;
    cand.x[5] = bad;
    for (const psm::HausdorffSampling h :
         {psm::HausdorffSampling::surface, psm::HausdorffSampling::vertices}) {
      psm::EvalOptions o;
      o.hausdorff_sampling = h;
      try {
        psm::evaluate(psm::view(ref), psm::view(cand), o);
        ADD_FAILURE() << "no throw";
      } catch (const psm::InvalidInput& e) {
        EXPECT_NE(std::string(e.what()).find("candidate vertex 5"), std::string::npos) << e.what();
      }
      try {
        psm::evaluate(psm::view(cand), psm::view(ref), o);
        ADD_FAILURE() << "no throw";
      } catch (const psm::InvalidInput& e) {
        EXPECT_NE(std::string(e.what()).find("reference vertex 5"), std::string::npos) << e.what();
      }
    }
    EXPECT_THROW(psm::TriangleLocator{psm::view(cand)}, psm::InvalidInput);
  }
}

TEST(Hausdorff, RejectsABadSpacing) {
  const Mesh m = shapes::mesh(shapes::icosphere(1));
  for (double bad : {0.0, -1.0, std::numeric_limits<double>::infinity(),
                     std::numeric_limits<double>::quiet_NaN()}) {
    psm::EvalOptions o;
    o.hausdorff_spacing_rel = bad;
    EXPECT_THROW(psm::evaluate(psm::view(m), psm::view(m), o), psm::InvalidInput) << bad;
  }
}

TEST(NormalError, OneFlippedFace) {
  const shapes::Soup soup = shapes::cube(2);
  shapes::Soup flipped = soup;
  std::swap(flipped.tri[1], flipped.tri[2]);
  const Mesh ref = shapes::mesh(soup), cand = shapes::mesh(flipped);
  const psm::QualityReport q = psm::evaluate(psm::view(ref), psm::view(cand));
  EXPECT_NEAR(q.normal_error_deg, 180.0 / ref.num_faces(), 1e-12);
  EXPECT_EQ(q.ev, 0.0);  // same surface
}

TEST(NormalError, NeedsTheSameFacesByIndex) {
  // The same surface with its face list reordered: face f is another face in each mesh, so the
  // per-index normal error would be meaningless (about 90 degrees on a cube). It is NaN, and the
  // faces that differ are counted; the distance metrics still see the same surface.
  const shapes::Soup soup = shapes::cube(2);
  shapes::Soup shuffled = soup;
  const std::size_t nf = soup.tri.size() / 3;
  for (std::size_t f = 0; f < nf; ++f)  // reverse the face order
    for (int k = 0; k < 3; ++k) shuffled.tri[3 * f + k] = soup.tri[3 * (nf - 1 - f) + k];
  const Mesh ref = shapes::mesh(soup), cand = shapes::mesh(shuffled);
  psm::QualityReport q = psm::evaluate(psm::view(ref), psm::view(cand));
  EXPECT_TRUE(std::isnan(q.normal_error_deg));
  EXPECT_EQ(q.normal_faces, 0u);
  EXPECT_GT(q.normal_faces_unmatched, 0u);
  EXPECT_EQ(q.ev, 0.0);
  EXPECT_EQ(q.hausdorff, 0.0);
  // Vertices renumbered as well (an STL round trip does it): the index-matched displacement
  // would pair unrelated vertices, so it is NaN too.
  shapes::Soup renumbered = shuffled;
  const std::size_t nv = soup.x.size();
  for (std::size_t i = 0; i < nv; ++i) {
    renumbered.x[i] = soup.x[nv - 1 - i], renumbered.y[i] = soup.y[nv - 1 - i];
    renumbered.z[i] = soup.z[nv - 1 - i];
  }
  for (auto& v : renumbered.tri) v = Index(nv - 1 - v);
  q = psm::evaluate(psm::view(ref), psm::view(shapes::mesh(renumbered)));
  EXPECT_TRUE(std::isnan(q.max_displacement));
  EXPECT_EQ(q.ev, 0.0);
  // A face whose corners are only rotated (same vertices, same orientation) still matches.
  shapes::Soup rotated_corners = soup;
  std::rotate(rotated_corners.tri.begin(), rotated_corners.tri.begin() + 1,
              rotated_corners.tri.begin() + 3);
  q = psm::evaluate(psm::view(ref), psm::view(shapes::mesh(rotated_corners)));
  EXPECT_EQ(q.normal_faces_unmatched, 0u);
  EXPECT_EQ(q.normal_error_deg, 0.0);
}

TEST(NormalError, RotatedPlaneGivesTheAngleOnEveryFace) {
  const shapes::Soup soup = shapes::plane(10);
  const Mesh ref = shapes::mesh(soup);
  const double a = 30.0;
  // About the x axis (in the plane): every face normal turns by a.
  psm::QualityReport q =
      psm::evaluate(psm::view(ref), psm::view(rotated(soup, a * std::numbers::pi / 180, 0)));
  EXPECT_NEAR(q.normal_error_deg, a, 1e-4);
  EXPECT_EQ(q.normal_faces, ref.num_faces());
  // About the z axis (the normal): no face normal changes.
  q = psm::evaluate(psm::view(ref), psm::view(rotated(soup, a * std::numbers::pi / 180, 2)));
  EXPECT_NEAR(q.normal_error_deg, 0.0, 1e-4);
}

TEST(NormalError, SkipsZeroAreaFaces) {
  // Two separate triangles; in the candidate the second collapses onto a segment and the first
  // is tilted by 45 degrees about the x axis.
  const Mesh ref = psm::build_mesh({0, 1, 0, 5, 6, 5}, {0, 0, 1, 0, 0, 1}, {0, 0, 0, 0, 0, 0},
                                   {0, 1, 2, 3, 4, 5});
  const Mesh cand = psm::build_mesh({0, 1, 0, 5, 6, 5.5f}, {0, 0, 1, 0, 0, 0}, {0, 0, 1, 0, 0, 0},
                                    {0, 1, 2, 3, 4, 5});
  const psm::QualityReport q = psm::evaluate(psm::view(ref), psm::view(cand));
  EXPECT_EQ(q.normal_faces, 1u);
  EXPECT_EQ(q.normal_skipped_faces, 1u);
  EXPECT_NEAR(q.normal_error_deg, 45.0, 1e-12);
}

// ---------------------------------------------------------------------------------------------
// Volume

TEST(Volume, CubeSphereAndScaling) {
  const shapes::Soup cube = shapes::cube(4, 1.0);
  const Mesh unit = shapes::mesh(cube);
  EXPECT_NEAR(psm::signed_volume(psm::view(unit)), 1.0, 1e-12);
  const Mesh sphere = shapes::mesh(shapes::icosphere(5, 2.0));
  const double ball = 4.0 / 3.0 * std::numbers::pi * 8;
  const double v = psm::signed_volume(psm::view(sphere));
  EXPECT_LT(v, ball);  // inscribed
  EXPECT_NEAR(v / ball, 1.0, 1e-3);

  const double s = 1.5;
  const psm::QualityReport q = psm::evaluate(psm::view(unit), psm::view(scaled(cube, s)));
  EXPECT_NEAR(q.volume_ref, 1.0, 1e-12);
  EXPECT_NEAR(q.volume_cand, s * s * s, 1e-12);
  EXPECT_NEAR(q.volume_change, s * s * s - 1, 1e-12);
  EXPECT_TRUE(q.closed);
  // A closed mesh's volume does not depend on the origin.
  EXPECT_NEAR(psm::signed_volume(psm::view(unit), {10, -20, 30}), 1.0, 1e-9);
}

TEST(Volume, OpenMeshes) {
  // A plane encloses nothing: the relative change is undefined (NaN), not infinite.
  const Mesh plane = shapes::mesh(shapes::plane(5));
  psm::QualityReport q = psm::evaluate(psm::view(plane), psm::view(plane));
  EXPECT_FALSE(q.closed);
  EXPECT_EQ(q.volume_ref, 0.0);
  EXPECT_TRUE(std::isnan(q.volume_change));
  // An open cylinder: a cone volume from the common origin, comparable between the two.
  const shapes::Soup cyl = shapes::cylinder(1, 2, 24, 4);
  const Mesh ref = shapes::mesh(cyl);
  q = psm::evaluate(psm::view(ref), psm::view(ref));
  EXPECT_FALSE(q.closed);
  EXPECT_GT(std::abs(q.volume_ref), 0.0);
  EXPECT_EQ(q.volume_change, 0.0);
}

// ---------------------------------------------------------------------------------------------
// Displacement, determinism, reuse, bad input, real data

TEST(Evaluate, MaxDisplacementIsPerVertex) {
  shapes::Soup s = shapes::torus(1, 0.3, 20, 10);
  const Mesh ref = shapes::mesh(s);
  s.z[17] += 0.125f;
  s.x[3] -= 0.0625f;
  const psm::QualityReport q = psm::evaluate(psm::view(ref), psm::view(shapes::mesh(s)));
  EXPECT_NEAR(q.max_displacement, 0.125, 1e-7);
}

std::vector<double> fields(const psm::QualityReport& q) {
  return {q.mean_edge_ref,
          q.ev,
          q.ev_rel,
          q.normal_error_deg,
          double(q.normal_faces),
          double(q.normal_skipped_faces),
          q.hausdorff,
          q.hausdorff_cand_to_ref,
          q.hausdorff_ref_to_cand,
          q.hausdorff_spacing,
          q.volume_ref,
          q.volume_cand,
          q.volume_change,
          double(q.closed),
          q.max_displacement};
}

TEST(Evaluate, SameBitsForAnyThreadCount) {
  const Mesh ref = shapes::mesh(shapes::icosphere(5));
  std::vector<Real> x(ref.num_vertices()), y(x.size()), z(x.size());
  psm::NoiseParams p;
  p.level = 0.3;
  psm::add_noise(psm::view(ref), p, x, y, z);
  Mesh cand = ref;
  psm::set_positions(cand, x, y, z);
  std::vector<std::vector<double>> runs;
  tbb::global_control allow(tbb::global_control::max_allowed_parallelism, 8);
  for (int threads : {1, 2, 8}) {
    tbb::task_arena arena(threads);
    arena.execute([&] { runs.push_back(fields(psm::evaluate(psm::view(ref), psm::view(cand)))); });
  }
  for (std::size_t k = 1; k < runs.size(); ++k)
    EXPECT_EQ(std::memcmp(runs[0].data(), runs[k].data(), runs[0].size() * sizeof(double)), 0) << k;
  EXPECT_GT(runs[0][1], 0.0);
}

TEST(Evaluate, EvaluatorIsReusable) {
  const Mesh ref = shapes::mesh(shapes::icosphere(3));
  const psm::Evaluator ev(psm::view(ref));
  const Mesh a = scaled(shapes::icosphere(3), 1.02), b = scaled(shapes::icosphere(3), 1.05);
  EXPECT_EQ(fields(ev.evaluate(psm::view(a))), fields(psm::evaluate(psm::view(ref), psm::view(a))));
  EXPECT_EQ(fields(ev.evaluate(psm::view(b))), fields(psm::evaluate(psm::view(ref), psm::view(b))));
}

TEST(Evaluate, RejectsMeshesWithoutFaces) {
  const Mesh ref = shapes::mesh(shapes::icosphere(1));
  const Mesh empty = psm::build_mesh({0, 1}, {0, 0}, {0, 0}, {});
  auto message = [](auto&& f) {
    try {
      f();
    } catch (const psm::InvalidInput& e) {
      return std::string(e.what());
    }
    return std::string("no throw");
  };
  EXPECT_NE(message([&] {
              psm::evaluate(psm::view(empty), psm::view(ref));
            }).find("reference has no faces"),
            std::string::npos);
  EXPECT_NE(message([&] {
              psm::evaluate(psm::view(ref), psm::view(empty));
            }).find("candidate has no faces"),
            std::string::npos);
}

TEST(Evaluate, RealMeshWithNoise) {
  PSM_REQUIRE_DATA();
  const std::string path = (psm::test::data_dir() / "fandisk.ply").string();
  const psm::io::MeshData data = psm::io::read_mesh(path);
  const Mesh ref = psm::build_mesh(data.x, data.y, data.z, data.triangles);
  std::vector<Real> x(ref.num_vertices()), y(x.size()), z(x.size());
  psm::NoiseParams p;
  p.level = 0.1;
  p.direction = psm::NoiseDirection::normal;
  psm::add_noise(psm::view(ref), p, x, y, z);
  Mesh cand = ref;
  psm::set_positions(cand, x, y, z);
  const psm::QualityReport self = psm::evaluate(psm::view(ref), psm::view(ref));
  EXPECT_EQ(self.ev, 0.0);
  const psm::QualityReport q = psm::evaluate(psm::view(ref), psm::view(cand));
  // Normal noise of sigma = 0.1 e: the distance to the clean surface is at most the
  // displacement, and close to it where the surface is flat.
  EXPECT_GT(q.ev_rel, 0.07);
  EXPECT_LT(q.ev_rel, 0.105);
  EXPECT_GT(q.normal_error_deg, 1.0);
  EXPECT_LT(std::abs(q.volume_change), 0.01);
}

}  // namespace
