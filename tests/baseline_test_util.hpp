#pragma once
// Helpers shared by the baseline smoother tests (laplacian, bilateral, nim, mcf): running a
// smoother into fresh arrays, the shapes and measurements the tests assert on.

#include "engine/mesh.hpp"
#include "engine/smoother.hpp"

#include "shapes.hpp"

#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <numbers>
#include <vector>

namespace psm::test {

/// Output positions of one smoother run.
struct Out {
  std::vector<Real> x, y, z;
  BaselineStats stats;
  std::array<double, 3> p(Index i) const { return {x[i], y[i], z[i]}; }
};

/// Runs fn(view, out_x, out_y, out_z) -> BaselineStats into fresh arrays of #V.
template <class Fn>
Out run(const Mesh& m, Fn&& fn) {
  Out o;
  o.x.assign(m.num_vertices(), -7.0f);
  o.y = o.x;
  o.z = o.x;
  o.stats = fn(view(m), Span<Real>(o.x), Span<Real>(o.y), Span<Real>(o.z));
  return o;
}

/// The same run under a TBB thread limit.
template <class Fn>
Out run_threads(std::size_t threads, const Mesh& m, Fn&& fn) {
  tbb::global_control gc(tbb::global_control::max_allowed_parallelism, threads);
  return run(m, fn);
}

inline bool same_bits(const std::vector<Real>& a, const std::vector<Real>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(Real)) == 0;
}
inline bool same_bits(const Out& a, const Out& b) {
  return same_bits(a.x, b.x) && same_bits(a.y, b.y) && same_bits(a.z, b.z);
}
inline bool same_bits(const Out& a, const Mesh& m) {
  return same_bits(a.x, std::vector<Real>(m.x.begin(), m.x.end())) &&
         same_bits(a.y, std::vector<Real>(m.y.begin(), m.y.end())) &&
         same_bits(a.z, std::vector<Real>(m.z.begin(), m.z.end()));
}

inline bool all_finite(const Out& o) {
  for (std::size_t i = 0; i < o.x.size(); ++i)
    if (!std::isfinite(o.x[i]) || !std::isfinite(o.y[i]) || !std::isfinite(o.z[i])) return false;
  return true;
}

/// Mean and standard deviation of |p| (distance to the origin) over the vertices.
struct RadiusStats {
  double mean = 0, stddev = 0;
};
inline RadiusStats radius_stats(const std::vector<Real>& x, const std::vector<Real>& y,
                                const std::vector<Real>& z) {
  const std::size_t n = x.size();
  double s = 0, s2 = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const double r = std::sqrt(double(x[i]) * x[i] + double(y[i]) * y[i] + double(z[i]) * z[i]);
    s += r;
    s2 += r * r;
  }
  RadiusStats st;
  st.mean = s / double(n);
  st.stddev = std::sqrt(std::max(0.0, s2 / double(n) - st.mean * st.mean));
  return st;
}
inline RadiusStats radius_stats(const Out& o) {
  return radius_stats(o.x, o.y, o.z);
}
inline RadiusStats radius_stats(const Mesh& m) {
  return radius_stats(std::vector<Real>(m.x.begin(), m.x.end()),
                      std::vector<Real>(m.y.begin(), m.y.end()),
                      std::vector<Real>(m.z.begin(), m.z.end()));
}

/// Enclosed volume of a closed, outward-oriented mesh at positions x, y, z.
inline double volume(const Mesh& m, const std::vector<Real>& x, const std::vector<Real>& y,
                     const std::vector<Real>& z) {
  double v = 0;
  for (Index f = 0; f < m.num_faces(); ++f) {
    const Index a = m.triangles[3 * f], b = m.triangles[3 * f + 1], c = m.triangles[3 * f + 2];
    v += (double(x[a]) * (double(y[b]) * z[c] - double(z[b]) * y[c]) -
          double(y[a]) * (double(x[b]) * z[c] - double(z[b]) * x[c]) +
          double(z[a]) * (double(x[b]) * y[c] - double(y[b]) * x[c])) /
         6.0;
  }
  return v;
}
inline double volume(const Mesh& m, const Out& o) {
  return volume(m, o.x, o.y, o.z);
}
inline double volume(const Mesh& m) {
  return volume(m, std::vector<Real>(m.x.begin(), m.x.end()),
                std::vector<Real>(m.y.begin(), m.y.end()),
                std::vector<Real>(m.z.begin(), m.z.end()));
}

/// Unit normal of face f at positions x, y, z (0 for a zero-area face).
inline std::array<double, 3> face_normal(const Mesh& m, const std::vector<Real>& x,
                                         const std::vector<Real>& y, const std::vector<Real>& z,
                                         Index f) {
  const Index a = m.triangles[3 * f], b = m.triangles[3 * f + 1], c = m.triangles[3 * f + 2];
  const double u[3] = {double(x[b]) - x[a], double(y[b]) - y[a], double(z[b]) - z[a]};
  const double v[3] = {double(x[c]) - x[a], double(y[c]) - y[a], double(z[c]) - z[a]};
  std::array<double, 3> n = {u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2],
                             u[0] * v[1] - u[1] * v[0]};
  const double l = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
  if (l > 0)
    for (double& c2 : n) c2 /= l;
  return n;
}

inline double angle_deg(const std::array<double, 3>& a, const std::array<double, 3>& b) {
  const double d = std::clamp(a[0] * b[0] + a[1] * b[1] + a[2] * b[2], -1.0, 1.0);
  return std::acos(d) * 180.0 / std::numbers::pi;
}

/// A plane grid of n x n quads over [0, 1]^2, jittered in the plane by `amp` (the interior only,
/// so the boundary stays a square), then rotated out of the coordinate planes. Returns the soup
/// and the plane: unit normal `normal`, passing through the origin.
struct TiltedPlane {
  shapes::Soup soup;
  std::array<double, 3> normal;
};
inline TiltedPlane tilted_plane(int n, double amp, std::uint64_t seed = 3) {
  TiltedPlane t;
  t.soup = shapes::plane(n);
  shapes::Soup& s = t.soup;
  const double h = 1.0 / n;
  for (Index i = 0; i < s.num_vertices(); ++i) {
    const bool edge = s.x[i] == 0 || s.x[i] == 1 || s.y[i] == 0 || s.y[i] == 1;
    if (edge) continue;
    s.x[i] += Real(amp * h * shapes::hash_unit(seed, 2 * i));
    s.y[i] += Real(amp * h * shapes::hash_unit(seed, 2 * i + 1));
  }
  // Rotation: about x by 0.6 rad, then about z by 0.4 rad.
  const double a = 0.6, b = 0.4;
  for (Index i = 0; i < s.num_vertices(); ++i) {
    const double px = s.x[i] - 0.5, py = s.y[i] - 0.5, pz = s.z[i];
    const double qy = std::cos(a) * py - std::sin(a) * pz, qz = std::sin(a) * py + std::cos(a) * pz;
    const double rx = std::cos(b) * px - std::sin(b) * qy, ry = std::sin(b) * px + std::cos(b) * qy;
    s.x[i] = Real(rx), s.y[i] = Real(ry), s.z[i] = Real(qz);
  }
  // Normal (0, 0, 1) under the same rotation.
  const double ny = -std::sin(a), nz = std::cos(a);
  t.normal = {-std::sin(b) * ny, std::cos(b) * ny, nz};
  return t;
}

/// Largest |distance| of the positions to the plane through the origin with unit normal n.
inline double max_plane_distance(const Out& o, const std::array<double, 3>& n) {
  double d = 0;
  for (std::size_t i = 0; i < o.x.size(); ++i)
    d = std::max(d, std::abs(o.x[i] * n[0] + o.y[i] * n[1] + o.z[i] * n[2]));
  return d;
}

/// Sharpness of a noisy cube after smoothing, measured against the clean cube (same indices):
/// `edge_angle`: mean angle (degrees) between the normals of the two faces on each sharp edge
/// (90 on the clean cube; rounding the edge lowers it); `flat_error`: mean angle between each
/// face's normal and its clean normal over the faces away from the sharp edges (the noise left).
struct CubeSharpness {
  double edge_angle = 0, flat_error = 0;
};
inline CubeSharpness cube_sharpness(const Mesh& clean, const std::vector<Real>& x,
                                    const std::vector<Real>& y, const std::vector<Real>& z) {
  const std::vector<Real> cx(clean.x.begin(), clean.x.end()), cy(clean.y.begin(), clean.y.end()),
      cz(clean.z.begin(), clean.z.end());
  const Index nf = clean.num_faces();
  std::vector<std::array<double, 3>> n0(nf), n1(nf);
  for (Index f = 0; f < nf; ++f)
    n0[f] = face_normal(clean, cx, cy, cz, f), n1[f] = face_normal(clean, x, y, z, f);
  // Faces per edge by brute force over the corners (cube meshes in tests are small).
  std::vector<char> near_edge(nf, 0);
  double angle_sum = 0;
  int edges = 0;
  for (Index f = 0; f < nf; ++f)
    for (Index g = f + 1; g < nf; ++g) {
      int shared = 0;
      for (int a = 0; a < 3; ++a)
        for (int b = 0; b < 3; ++b)
          shared += clean.triangles[3 * f + a] == clean.triangles[3 * g + b];
      if (shared != 2) continue;
      if (std::abs(angle_deg(n0[f], n0[g]) - 90) > 1) continue;
      angle_sum += angle_deg(n1[f], n1[g]);
      ++edges;
    }
  // Flat faces: no vertex on a sharp edge of the cube (two coordinates at +-half size).
  double flat_sum = 0;
  int flat = 0;
  double half = 0;
  for (Index i = 0; i < clean.num_vertices(); ++i)
    half = std::max(half, double(std::abs(clean.x[i])));
  for (Index f = 0; f < nf; ++f) {
    bool on_edge = false;
    for (int a = 0; a < 3; ++a) {
      const Index v = clean.triangles[3 * f + a];
      const int extreme = (std::abs(std::abs(clean.x[v]) - half) < 1e-6) +
                          (std::abs(std::abs(clean.y[v]) - half) < 1e-6) +
                          (std::abs(std::abs(clean.z[v]) - half) < 1e-6);
      on_edge = on_edge || extreme >= 2;
    }
    if (on_edge) continue;
    flat_sum += angle_deg(n0[f], n1[f]);
    ++flat;
  }
  return {angle_sum / edges, flat_sum / flat};
}
inline CubeSharpness cube_sharpness(const Mesh& clean, const Out& o) {
  return cube_sharpness(clean, o.x, o.y, o.z);
}
inline CubeSharpness cube_sharpness(const Mesh& clean, const Mesh& noisy) {
  return cube_sharpness(clean, std::vector<Real>(noisy.x.begin(), noisy.x.end()),
                        std::vector<Real>(noisy.y.begin(), noisy.y.end()),
                        std::vector<Real>(noisy.z.begin(), noisy.z.end()));
}

/// A mesh with every degenerate case at once: a small fan (interior vertex 0), a face whose
/// three corners coincide (zero area), a vertex duplicated at the position of another (a sliver
/// of zero area), an isolated vertex, and an edge shared by three faces (non-manifold).
inline shapes::Soup degenerate_soup() {
  shapes::Soup s;
  s.add(0, 0, 0.1);  // 0: centre of the fan
  for (int k = 0; k < 6; ++k) {
    const double a = 2 * std::numbers::pi * k / 6;
    s.add(std::cos(a), std::sin(a), 0);  // 1..6
  }
  for (Index k = 0; k < 6; ++k) s.face(0, 1 + k, 1 + (k + 1) % 6);
  const Index d0 = s.add(3, 0, 0), d1 = s.add(3, 0, 0), d2 = s.add(3, 0, 0);  // coincident
  s.face(d0, d1, d2);
  const Index c = s.add(1, 0, 0);  // duplicate of vertex 1's position: zero-area sliver
  s.face(1, c, 2);
  s.add(5, 5, 5);  // isolated
  // Non-manifold edge 7-8 (two of the coincident vertices... use fresh ones): three fins.
  const Index a = s.add(0, 3, 0), b = s.add(1, 3, 0);
  s.face(a, b, s.add(0.5, 4, 0));
  s.face(a, b, s.add(0.5, 3, 1));
  s.face(b, a, s.add(0.5, 2, 0.2));
  // A collinear (zero-area) face with three distinct positions.
  s.face(s.add(0, 6, 0), s.add(1, 6, 0), s.add(2, 6, 0));
  return s;
}
inline constexpr Index kDegenerateIsolated = 11;  // index of the isolated vertex above

}  // namespace psm::test
