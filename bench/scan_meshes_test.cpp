// The scan-scale generator: the k-fold split and the scanner order keep the surface and its
// connectivity (closed stays closed, Euler characteristic, area, orientation), and the counts are
// the ones the split promises.
#include "scan_meshes.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <set>
#include <tuple>

namespace {

using psm::Index;
namespace shapes = psm::shapes;

double area(const shapes::Soup& s) {
  double a = 0;
  for (std::size_t f = 0; f < s.tri.size(); f += 3) {
    const Index i = s.tri[f], j = s.tri[f + 1], k = s.tri[f + 2];
    const double ux = s.x[j] - s.x[i], uy = s.y[j] - s.y[i], uz = s.z[j] - s.z[i];
    const double vx = s.x[k] - s.x[i], vy = s.y[k] - s.y[i], vz = s.z[k] - s.z[i];
    a += 0.5 * std::sqrt(std::pow(uy * vz - uz * vy, 2) + std::pow(uz * vx - ux * vz, 2) +
                         std::pow(ux * vy - uy * vx, 2));
  }
  return a;
}

// Signed volume: positive for a closed outward-oriented surface; its sign checks orientation.
double volume(const shapes::Soup& s) {
  double v = 0;
  for (std::size_t f = 0; f < s.tri.size(); f += 3) {
    const Index i = s.tri[f], j = s.tri[f + 1], k = s.tri[f + 2];
    v += (double(s.x[i]) * (double(s.y[j]) * s.z[k] - double(s.z[j]) * s.y[k]) -
          double(s.y[i]) * (double(s.x[j]) * s.z[k] - double(s.z[j]) * s.x[k]) +
          double(s.z[i]) * (double(s.x[j]) * s.y[k] - double(s.y[j]) * s.x[k])) / 6;
  }
  return v;
}

TEST(ScanMeshes, SplitKeepsTheSurfaceAndItsTopology) {
  const shapes::Soup s = shapes::icosphere(1);  // 42 vertices, 120 edges, 80 faces
  for (const int k : {1, 2, 3, 5}) {
    const shapes::Soup t = psm::bench::subdivide(s, k);
    EXPECT_EQ(t.num_faces(), 80u * k * k) << k;
    EXPECT_EQ(t.num_vertices(), 42u + 120u * (k - 1) + 80u * (k - 1) * (k - 2) / 2) << k;
    const psm::Mesh m = shapes::mesh(t);
    const auto st = psm::mesh_stats(psm::view(m));
    EXPECT_EQ(st.boundary_edges, 0u) << k << ": the split opened the surface";
    EXPECT_EQ(st.nonmanifold_edges, 0u) << k;
    EXPECT_EQ(st.isolated_vertices, 0u) << k;
    EXPECT_EQ(long(t.num_vertices()) - long(m.vv.size() / 2) + long(t.num_faces()), 2) << k;
    EXPECT_NEAR(area(t), area(s), 1e-5 * area(s)) << k << ": new vertices are off the faces";
    EXPECT_NEAR(volume(t), volume(s), 1e-5 * volume(s)) << k << ": orientation changed";
  }
}

TEST(ScanMeshes, ScannerOrderIsARenumbering) {
  shapes::Soup s = psm::bench::subdivide(shapes::torus(2, 0.5, 24, 12), 3);
  for (auto& y : s.y) y *= 0.5f;  // x the longest axis (along rows), y the second (across)
  shapes::Soup t = s;
  psm::bench::scanner_order(t, 0.05);
  ASSERT_EQ(t.num_vertices(), s.num_vertices());
  ASSERT_EQ(t.num_faces(), s.num_faces());
  EXPECT_NEAR(area(t), area(s), 1e-9 * area(s));
  EXPECT_NEAR(volume(t), volume(s), 1e-9 * std::abs(volume(s)));
  // The same faces as position triples (up to rotation of each face's corners).
  auto faces = [](const shapes::Soup& m) {
    std::multiset<std::tuple<float, float, float, float, float, float, float, float, float>> f;
    for (std::size_t i = 0; i < m.tri.size(); i += 3) {
      int r = 0;  // start each face at its lexicographically smallest corner
      for (int c = 1; c < 3; ++c) {
        const Index a = m.tri[i + c], b = m.tri[i + r];
        if (std::tie(m.x[a], m.y[a], m.z[a]) < std::tie(m.x[b], m.y[b], m.z[b])) r = c;
      }
      const Index a = m.tri[i + r], b = m.tri[i + (r + 1) % 3], c = m.tri[i + (r + 2) % 3];
      f.insert({m.x[a], m.y[a], m.z[a], m.x[b], m.y[b], m.z[b], m.x[c], m.y[c], m.z[c]});
    }
    return f;
  };
  EXPECT_TRUE(faces(t) == faces(s));
  // Scan lines: the coordinate across rows never decreases by more than a row.
  bool rows_ok = true;
  for (Index i = 1; i < t.num_vertices(); ++i) rows_ok &= t.y[i] >= t.y[i - 1] - 0.05f;
  EXPECT_TRUE(rows_ok) << "vertices are not in scan lines";
}

}  // namespace
