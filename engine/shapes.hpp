#pragma once
// Generated shapes with known properties, for tests, benchmarks and `psm demo`. Every generator
// returns an indexed triangle set (Soup) with outward-facing, consistently oriented triangles;
// mesh() builds the CSR mesh from it. Header-only: nothing here is on a hot path.

#include "engine/mesh.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <map>
#include <numbers>
#include <utility>
#include <vector>

namespace psm::shapes {

struct Soup {
  std::vector<Real> x, y, z;
  std::vector<Index> tri;

  Index add(double px, double py, double pz) {
    x.push_back(Real(px));
    y.push_back(Real(py));
    z.push_back(Real(pz));
    return Index(x.size() - 1);
  }
  void face(Index a, Index b, Index c) { tri.insert(tri.end(), {a, b, c}); }
  Index num_vertices() const { return Index(x.size()); }
  Index num_faces() const { return Index(tri.size() / 3); }
};

inline Mesh mesh(Soup s) {
  return build_mesh(std::move(s.x), std::move(s.y), std::move(s.z), std::move(s.tri));
}

/// Icosahedron subdivided `level` times, vertices on the sphere of radius r centred at 0.
/// #V = 10 * 4^level + 2, #F = 20 * 4^level.
inline Soup icosphere(int level, double r = 1.0) {
  const double t = (1.0 + std::sqrt(5.0)) / 2.0;
  std::vector<std::array<double, 3>> p = {{-1, t, 0}, {1, t, 0},   {-1, -t, 0}, {1, -t, 0},
                                          {0, -1, t}, {0, 1, t},   {0, -1, -t}, {0, 1, -t},
                                          {t, 0, -1}, {t, 0, 1},   {-t, 0, -1}, {-t, 0, 1}};
  std::vector<Index> f = {0, 11, 5, 0, 5,  1,  0, 1, 7, 0, 7,  10, 0, 10, 11, 1, 5, 9, 5, 11,
                          4, 11, 10, 2, 10, 7, 6, 7, 1, 8, 3,  9,  4, 3, 4,  2, 3, 2, 6, 3,
                          6, 8,  3,  8, 9,  4, 9, 5, 2, 4, 11, 6,  2, 10, 8, 6, 7, 9, 8, 1};
  auto normalise = [](std::array<double, 3> v) {
    const double l = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
    return std::array<double, 3>{v[0] / l, v[1] / l, v[2] / l};
  };
  for (auto& v : p) v = normalise(v);
  for (int l = 0; l < level; ++l) {
    std::map<std::pair<Index, Index>, Index> mid;
    auto midpoint = [&](Index a, Index b) {
      const auto key = std::minmax(a, b);
      auto it = mid.find(key);
      if (it != mid.end()) return it->second;
      p.push_back(normalise({p[a][0] + p[b][0], p[a][1] + p[b][1], p[a][2] + p[b][2]}));
      return mid[key] = Index(p.size() - 1);
    };
    std::vector<Index> g;
    g.reserve(f.size() * 4);
    for (std::size_t i = 0; i < f.size(); i += 3) {
      const Index a = f[i], b = f[i + 1], c = f[i + 2];
      const Index ab = midpoint(a, b), bc = midpoint(b, c), ca = midpoint(c, a);
      g.insert(g.end(), {a, ab, ca, b, bc, ab, c, ca, bc, ab, bc, ca});
    }
    f = std::move(g);
  }
  Soup s;
  for (const auto& v : p) s.add(r * v[0], r * v[1], r * v[2]);
  s.tri = std::move(f);
  return s;
}

/// Latitude-longitude sphere of radius r: nu segments around, nv rings from pole to pole.
inline Soup uv_sphere(int nu, int nv, double r = 1.0) {
  Soup s;
  const double pi = std::numbers::pi;
  const Index north = s.add(0, 0, r);
  for (int j = 1; j < nv; ++j)
    for (int i = 0; i < nu; ++i) {
      const double th = pi * j / nv, ph = 2 * pi * i / nu;
      s.add(r * std::sin(th) * std::cos(ph), r * std::sin(th) * std::sin(ph), r * std::cos(th));
    }
  const Index south = s.add(0, 0, -r);
  auto at = [&](int j, int i) { return Index(1 + (j - 1) * nu + (i % nu)); };
  for (int i = 0; i < nu; ++i) s.face(north, at(1, i), at(1, i + 1));
  for (int j = 1; j < nv - 1; ++j)
    for (int i = 0; i < nu; ++i) {
      s.face(at(j, i), at(j + 1, i), at(j + 1, i + 1));
      s.face(at(j, i), at(j + 1, i + 1), at(j, i + 1));
    }
  for (int i = 0; i < nu; ++i) s.face(at(nv - 1, i), south, at(nv - 1, i + 1));
  return s;
}

/// Torus around the z axis: tube centre radius R, tube radius r; nu segments around z, nv around
/// the tube. Point (u, v): ((R + r cos v) cos u, (R + r cos v) sin u, r sin v).
inline Soup torus(double R, double r, int nu, int nv) {
  Soup s;
  const double pi = std::numbers::pi;
  for (int i = 0; i < nu; ++i)
    for (int j = 0; j < nv; ++j) {
      const double u = 2 * pi * i / nu, v = 2 * pi * j / nv;
      s.add((R + r * std::cos(v)) * std::cos(u), (R + r * std::cos(v)) * std::sin(u),
            r * std::sin(v));
    }
  auto at = [&](int i, int j) { return Index((i % nu) * nv + (j % nv)); };
  for (int i = 0; i < nu; ++i)
    for (int j = 0; j < nv; ++j) {
      s.face(at(i, j), at(i + 1, j), at(i + 1, j + 1));
      s.face(at(i, j), at(i + 1, j + 1), at(i, j + 1));
    }
  return s;
}

/// Open cylinder of radius r around the z axis, z in [0, h]: nu segments around, nz rows.
/// Boundary: two loops of nu edges.
inline Soup cylinder(double r, double h, int nu, int nz) {
  Soup s;
  const double pi = std::numbers::pi;
  for (int j = 0; j <= nz; ++j)
    for (int i = 0; i < nu; ++i) {
      const double u = 2 * pi * i / nu;
      s.add(r * std::cos(u), r * std::sin(u), h * j / nz);
    }
  auto at = [&](int j, int i) { return Index(j * nu + (i % nu)); };
  for (int j = 0; j < nz; ++j)
    for (int i = 0; i < nu; ++i) {
      s.face(at(j, i), at(j, i + 1), at(j + 1, i + 1));
      s.face(at(j, i), at(j + 1, i + 1), at(j + 1, i));
    }
  return s;
}

/// Axis-aligned cube [-size/2, size/2]^3, each face an n x n grid (shared edge vertices welded):
/// 12 sharp edges and 8 corners. #V = 6 n^2 + 2, #F = 12 n^2.
inline Soup cube(int n, double size = 1.0) {
  Soup s;
  std::map<std::array<int, 3>, Index> id;
  auto vertex = [&](std::array<int, 3> g) {
    auto it = id.find(g);
    if (it != id.end()) return it->second;
    const double h = size / n;
    return id[g] = s.add(g[0] * h - size / 2, g[1] * h - size / 2, g[2] * h - size / 2);
  };
  // Each face: fixed axis a at 0 or n, grid over the other two (u, v) ordered for outward normal.
  for (int a = 0; a < 3; ++a)
    for (int side = 0; side < 2; ++side) {
      int u = (a + 1) % 3, v = (a + 2) % 3;
      if (side == 0) std::swap(u, v);
      for (int i = 0; i < n; ++i)
        for (int j = 0; j < n; ++j) {
          auto g = [&](int di, int dj) {
            std::array<int, 3> q{};
            q[a] = side ? n : 0;
            q[u] = i + di;
            q[v] = j + dj;
            return vertex(q);
          };
          s.face(g(0, 0), g(1, 0), g(1, 1));
          s.face(g(0, 0), g(1, 1), g(0, 1));
        }
    }
  return s;
}

/// Plane grid in z = 0 over [0, 1]^2 with n x n quads (2 triangles each); with hole > 0, the
/// faces whose centroid lies within `hole` of (0.5, 0.5) are removed (their unused vertices too).
inline Soup plane(int n, double hole = 0.0) {
  Soup g;
  for (int j = 0; j <= n; ++j)
    for (int i = 0; i <= n; ++i) g.add(double(i) / n, double(j) / n, 0);
  auto at = [&](int i, int j) { return Index(j * (n + 1) + i); };
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      const double cx = (i + 0.5) / n - 0.5, cy = (j + 0.5) / n - 0.5;
      if (hole > 0 && cx * cx + cy * cy < hole * hole) continue;
      g.face(at(i, j), at(i + 1, j), at(i + 1, j + 1));
      g.face(at(i, j), at(i + 1, j + 1), at(i, j + 1));
    }
  if (hole <= 0) return g;
  std::vector<Index> remap(g.num_vertices(), Index(-1));
  Soup s;
  for (Index& c : g.tri) {
    if (remap[c] == Index(-1)) remap[c] = s.add(g.x[c], g.y[c], g.z[c]);
    c = remap[c];
  }
  s.tri = std::move(g.tri);
  return s;
}

/// Two triangles sharing only vertex 0: a non-manifold (bow-tie) vertex, 6 boundary edges.
inline Soup bowtie() {
  Soup s;
  s.add(0, 0, 0);
  s.add(1, -0.5, 0);
  s.add(1, 0.5, 0);
  s.add(-1, 0.5, 0);
  s.add(-1, -0.5, 0);
  s.face(0, 1, 2);
  s.face(0, 3, 4);
  return s;
}

/// Deterministic pseudo-random number in [-1, 1) from (seed, i): splitmix64.
inline double hash_unit(std::uint64_t seed, std::uint64_t i) {
  std::uint64_t z = seed * 0x9E3779B97F4A7C15ull + i + 0x632BE59BD9B4E5Bull;
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  z ^= z >> 31;
  return double(z >> 11) * (2.0 / 9007199254740992.0) - 1.0;
}

/// Adds uniform noise of amplitude `amp` per coordinate (deterministic in seed).
inline void jitter(Soup& s, double amp, std::uint64_t seed = 1) {
  for (Index i = 0; i < s.num_vertices(); ++i) {
    s.x[i] += Real(amp * hash_unit(seed, 3ull * i));
    s.y[i] += Real(amp * hash_unit(seed, 3ull * i + 1));
    s.z[i] += Real(amp * hash_unit(seed, 3ull * i + 2));
  }
}

}  // namespace psm::shapes
