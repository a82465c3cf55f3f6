// PointIndex (kd-tree radius search) against brute force.
#include "engine/neighbors.hpp"

#include "shapes.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

namespace {

using namespace psm;
namespace shapes = psm::shapes;

TEST(PointIndex, RadiusSearchMatchesBruteForce) {
  const Index n = 5000;
  std::vector<Real> x(n), y(n), z(n);
  for (Index i = 0; i < n; ++i) {
    x[i] = Real(shapes::hash_unit(1, 3 * i));
    y[i] = Real(shapes::hash_unit(1, 3 * i + 1));
    z[i] = Real(0.1 * shapes::hash_unit(1, 3 * i + 2));  // anisotropic cloud
  }
  // Duplicates: a few points repeated exactly.
  for (Index i = 0; i < 20; ++i) x[n - 1 - i] = x[i], y[n - 1 - i] = y[i], z[n - 1 - i] = z[i];
  const PointIndex tree(x, y, z);
  EXPECT_EQ(tree.size(), n);
  std::vector<Index> hits;
  for (Index k = 0; k < 200; ++k) {
    const std::array<double, 3> q = {1.2 * shapes::hash_unit(2, 3 * k),
                                     1.2 * shapes::hash_unit(2, 3 * k + 1),
                                     0.2 * shapes::hash_unit(2, 3 * k + 2)};
    const double r = 0.02 + 0.2 * (shapes::hash_unit(3, k) + 1);
    tree.radius_search(q, r, hits);
    std::vector<Index> brute;
    for (Index i = 0; i < n; ++i) {
      const double dx = x[i] - q[0], dy = y[i] - q[1], dz = z[i] - q[2];
      if (dx * dx + dy * dy + dz * dz < r * r) brute.push_back(i);
    }
    EXPECT_EQ(hits, brute) << "query " << k;
  }
  // Query at a data point: the point itself is found (distance 0 < r).
  tree.radius_search({x[7], y[7], z[7]}, 1e-9, hits);
  EXPECT_NE(std::find(hits.begin(), hits.end(), Index(7)), hits.end());
  tree.radius_search({0, 0, 0}, 0.0, hits);
  EXPECT_TRUE(hits.empty());
  tree.radius_search({0, 0, 0}, std::nan(""), hits);
  EXPECT_TRUE(hits.empty());
}

TEST(PointIndex, EmptyAndInvalid) {
  const PointIndex empty({}, {}, {});
  std::vector<Index> hits{1, 2};
  empty.radius_search({0, 0, 0}, 1.0, hits);
  EXPECT_TRUE(hits.empty());
  std::vector<Real> a(3), b(2);
  EXPECT_THROW(PointIndex(a, a, b), InvalidInput);
  // Move keeps the tree usable.
  std::vector<Real> x = {0, 1, 2}, y = {0, 0, 0}, z = {0, 0, 0};
  PointIndex t(x, y, z);
  PointIndex u = std::move(t);
  u.radius_search({1.1, 0, 0}, 0.5, hits);
  EXPECT_EQ(hits, std::vector<Index>{1});
}

}  // namespace
