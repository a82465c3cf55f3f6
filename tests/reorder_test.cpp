// The locality renumbering (engine/reorder.hpp) and smooth()'s use of it: a permutation that makes
// rings local, the same surface after renumbering, and smooth() giving the caller's numbering
// back with the same result (up to the order of ring sums) whatever the thread count.
#include "engine/psm.hpp"
#include "engine/reorder.hpp"
#include "shapes.hpp"

#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <vector>

namespace {

using psm::Index;
using psm::Real;
namespace shapes = psm::shapes;

// A jittered torus of about 80k vertices with its vertex indices shuffled.
shapes::Soup shuffled_torus(int nu = 400, int nv = 200) {
  shapes::Soup s = shapes::torus(2.0, 0.7, nu, nv);
  shapes::jitter(s, 0.004, 5);
  const Index V = s.num_vertices();
  std::vector<Index> perm(V);
  std::iota(perm.begin(), perm.end(), Index(0));
  for (Index i = V - 1; i > 0; --i) {
    const Index j = Index((shapes::hash_unit(3, i) * 0.5 + 0.5) * (i + 1)) % (i + 1);
    std::swap(perm[i], perm[j]);
  }
  shapes::Soup t;
  t.x.resize(V), t.y.resize(V), t.z.resize(V);
  for (Index i = 0; i < V; ++i) t.x[perm[i]] = s.x[i], t.y[perm[i]] = s.y[i], t.z[perm[i]] = s.z[i];
  t.tri = s.tri;
  for (Index& c : t.tri) c = perm[c];
  return t;
}

TEST(Reorder, SpatialOrderIsADeterministicPermutation) {
  const psm::Mesh m = shapes::mesh(shuffled_torus(120, 60));
  std::vector<Index> first;
  for (const int threads : {1, 2, 8}) {
    tbb::global_control gc(tbb::global_control::max_allowed_parallelism, threads);
    const std::vector<Index> o = psm::spatial_order(m.x, m.y, m.z);
    std::vector<Index> sorted = o;
    std::sort(sorted.begin(), sorted.end());
    for (Index i = 0; i < sorted.size(); ++i) ASSERT_EQ(sorted[i], i);
    if (first.empty()) first = o;
    EXPECT_EQ(o, first) << threads << " threads";
  }
}

TEST(Reorder, MakesRingsLocalAndKeepsTheSurface) {
  const psm::Mesh m = shapes::mesh(shuffled_torus());
  const double before = psm::far_neighbour_fraction(psm::view(m));
  EXPECT_GT(before, 0.5) << "a shuffled mesh has far neighbours";  // (1 - 16384/80000)^2 = 0.63
  const psm::Reordered r = psm::reorder(psm::view(m), psm::spatial_order(m.x, m.y, m.z));
  const double after = psm::far_neighbour_fraction(psm::view(r.mesh));
  EXPECT_LT(after, 0.1) << "renumbered rings are local";
  ASSERT_EQ(r.mesh.num_vertices(), m.num_vertices());
  ASSERT_EQ(r.mesh.num_faces(), m.num_faces());
  for (Index n = 0; n < m.num_vertices(); ++n) {
    ASSERT_EQ(r.mesh.x[n], m.x[r.order[n]]);
    ASSERT_EQ(r.mesh.z[n], m.z[r.order[n]]);
    // The same ring, renumbered.
    std::vector<Index> ring_new, ring_old;
    for (Index t = r.mesh.vv_offsets[n]; t < r.mesh.vv_offsets[n + 1]; ++t)
      ring_new.push_back(r.order[r.mesh.vv[t]]);
    const Index o = r.order[n];
    for (Index t = m.vv_offsets[o]; t < m.vv_offsets[o + 1]; ++t) ring_old.push_back(m.vv[t]);
    std::sort(ring_new.begin(), ring_new.end());
    ASSERT_EQ(ring_new, ring_old) << "vertex " << n;
  }
  // Faces keep their corners in cyclic order (orientation).
  for (Index f = 0; f < m.num_faces(); ++f) {
    const Index g = r.face_order[f];
    for (int c = 0; c < 3; ++c) ASSERT_EQ(r.order[r.mesh.triangles[3 * f + c]], m.triangles[3 * g + c]);
  }
  std::vector<Index> bad = r.order;
  bad[0] = bad[1];
  EXPECT_THROW(psm::reorder(psm::view(m), bad), psm::InvalidInput);
}

TEST(Reorder, SmoothGivesTheCallersNumberingBackWithTheSameResult) {
  const psm::Mesh m = shapes::mesh(shuffled_torus());
  const Index V = m.num_vertices();
  ASSERT_GE(V, 1u << 16);  // large enough for Reorder::automatic to act
  std::vector<std::uint8_t> pinned(V, 0);
  for (Index i = 0; i < V; i += 97) pinned[i] = 1;
  psm::SmoothParams p;
  p.iterations = 4;
  p.pinned = pinned;
  auto run = [&](psm::Reorder r, int threads) {
    tbb::global_control gc(tbb::global_control::max_allowed_parallelism, threads);
    p.reorder = r;
    std::vector<Real> x(V), y(V), z(V);
    psm::smooth(psm::view(m), p, x, y, z);
    return std::vector<std::vector<Real>>{x, y, z};
  };
  const auto plain = run(psm::Reorder::never, 2);
  const auto renumbered = run(psm::Reorder::always, 2);
  const double e = 2 * 3.14159 * 0.7 / 200;  // about the mean edge
  double worst = 0, moved = 0;
  for (int d = 0; d < 3; ++d)
    for (Index i = 0; i < V; ++i) {
      worst = std::max(worst, double(std::abs(plain[d][i] - renumbered[d][i])));
      const Real in = d == 0 ? m.x[i] : d == 1 ? m.y[i] : m.z[i];
      moved = std::max(moved, double(std::abs(plain[d][i] - in)));
      if (pinned[i]) {
        ASSERT_EQ(renumbered[d][i], in) << "pinned vertex " << i << " moved";
      }
    }
  EXPECT_GT(moved, 0.05 * e) << "the smoother did nothing: the comparison would be empty";
  EXPECT_LT(worst, 1e-4 * e) << "renumbering changed the result beyond rounding";
  // A shuffled mesh is renumbered by default; the bytes do not depend on the thread count.
  EXPECT_EQ(run(psm::Reorder::automatic, 2), renumbered);
  EXPECT_EQ(run(psm::Reorder::automatic, 1), renumbered);
  EXPECT_EQ(run(psm::Reorder::always, 8), renumbered);
}

// Reorder::automatic leaves a well-ordered mesh, and a poorly ordered one below 65536 vertices,
// in its own numbering: the bytes of Reorder::never (renumbered, the float sums would run in
// another order: Reorder::always gives other bytes on the same mesh).
TEST(Reorder, AutomaticLeavesAnOrderedOrSmallMeshAlone) {
  shapes::Soup t = shapes::torus(2.0, 0.7, 400, 200);
  shapes::jitter(t, 0.004, 5);
  const psm::Mesh ordered = shapes::mesh(std::move(t));
  const psm::Mesh small = shapes::mesh(shuffled_torus(200, 200));  // 40000 vertices
  ASSERT_GE(ordered.num_vertices(), 1u << 16);
  ASSERT_LT(small.num_vertices(), 1u << 16);
  EXPECT_LT(psm::far_neighbour_fraction(psm::view(ordered)), 0.2);
  EXPECT_GT(psm::far_neighbour_fraction(psm::view(small)), 0.2);
  for (const psm::Mesh* m : {&ordered, &small}) {
    auto run = [&](psm::Reorder r) {
      psm::SmoothParams p;
      p.iterations = 3;
      p.reorder = r;
      const Index V = m->num_vertices();
      std::vector<Real> x(V), y(V), z(V);
      psm::smooth(psm::view(*m), p, x, y, z);
      return std::vector<std::vector<Real>>{x, y, z};
    };
    const auto never = run(psm::Reorder::never);
    EXPECT_EQ(run(psm::Reorder::automatic), never) << m->num_vertices();
    EXPECT_NE(run(psm::Reorder::always), never) << m->num_vertices();
  }
}

TEST(Reorder, CancelLeavesTheLastIterationInTheCallersNumbering) {
  const psm::Mesh m = shapes::mesh(shuffled_torus());
  const Index V = m.num_vertices();
  psm::SmoothParams p;
  p.iterations = 2;
  p.reorder = psm::Reorder::always;
  std::vector<Real> x2(V), y2(V), z2(V);
  psm::smooth(psm::view(m), p, x2, y2, z2);
  p.iterations = 5;
  int polls = 0;
  p.cancel = [&] { return ++polls > 2; };  // cancelled before the third iteration
  std::vector<Real> x(V), y(V), z(V);
  EXPECT_THROW(psm::smooth(psm::view(m), p, x, y, z), psm::Cancelled);
  EXPECT_EQ(x, x2);
  EXPECT_EQ(y, y2);
  EXPECT_EQ(z, z2);
}

}  // namespace
