#include "engine/reorder.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>
#include <tbb/parallel_sort.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <string>
#include <utility>

namespace psm {

namespace {

// Spreads the low 21 bits of v to every third bit (bit k -> bit 3k).
std::uint64_t spread3(std::uint64_t v) {
  v &= 0x1fffff;
  v = (v | v << 32) & 0x001f00000000ffffull;
  v = (v | v << 16) & 0x001f0000ff0000ffull;
  v = (v | v << 8) & 0x100f00f00f00f00full;
  v = (v | v << 4) & 0x10c30c30c30c30c3ull;
  v = (v | v << 2) & 0x1249249249249249ull;
  return v;
}

struct Box {
  double lo[3] = {HUGE_VAL, HUGE_VAL, HUGE_VAL};
  double hi[3] = {-HUGE_VAL, -HUGE_VAL, -HUGE_VAL};
};

}  // namespace

std::vector<Index> spatial_order(Span<const Real> x, Span<const Real> y, Span<const Real> z) {
  const Index V = Index(x.size());
  const Real* p[3] = {x.data(), y.data(), z.data()};
  // Min and max do not depend on the order they are combined in: deterministic.
  const Box box = tbb::parallel_reduce(
      tbb::blocked_range<Index>(0, V, 1 << 14), Box{},
      [&](const tbb::blocked_range<Index>& r, Box b) {
        for (Index i = r.begin(); i != r.end(); ++i)
          for (int d = 0; d < 3; ++d)
            b.lo[d] = std::min(b.lo[d], double(p[d][i])), b.hi[d] = std::max(b.hi[d], double(p[d][i]));
        return b;
      },
      [](Box a, const Box& b) {
        for (int d = 0; d < 3; ++d) a.lo[d] = std::min(a.lo[d], b.lo[d]), a.hi[d] = std::max(a.hi[d], b.hi[d]);
        return a;
      });
  // One cell size for all axes (the largest extent), so the curve follows the shape's proportions.
  double extent = 0;
  for (int d = 0; d < 3; ++d) extent = std::max(extent, box.hi[d] - box.lo[d]);
  const double cells = double((1u << 21) - 1);
  const double scale = extent > 0 && std::isfinite(extent) ? cells / extent : 0;
  std::vector<std::pair<std::uint64_t, Index>> key(V);
  tbb::parallel_for(tbb::blocked_range<Index>(0, V, 1 << 14), [&](const tbb::blocked_range<Index>& r) {
    for (Index i = r.begin(); i != r.end(); ++i) {
      std::uint64_t k = 0;
      for (int d = 0; d < 3; ++d) {
        const double q = (double(p[d][i]) - box.lo[d]) * scale;
        const auto c = std::uint64_t(std::clamp(std::isfinite(q) ? q : 0.0, 0.0, cells));
        k |= spread3(c) << d;
      }
      key[i] = {k, i};
    }
  });
  tbb::parallel_sort(key.begin(), key.end());  // (key, index) pairs are distinct: one result
  std::vector<Index> order(V);
  tbb::parallel_for(tbb::blocked_range<Index>(0, V, 1 << 14), [&](const tbb::blocked_range<Index>& r) {
    for (Index n = r.begin(); n != r.end(); ++n) order[n] = key[n].second;
  });
  return order;
}

double far_neighbour_fraction(const MeshView& mesh, Index window) {
  check_view("far_neighbour_fraction", mesh);
  const Index V = mesh.num_vertices();
  if (mesh.vv.empty()) return 0;
  // Integer counts: the sum is exact, whatever the split.
  const std::uint64_t far = tbb::parallel_reduce(
      tbb::blocked_range<Index>(0, V, 1 << 14), std::uint64_t(0),
      [&](const tbb::blocked_range<Index>& r, std::uint64_t n) {
        for (Index i = r.begin(); i != r.end(); ++i)
          for (Index t = mesh.vv_offsets[i]; t < mesh.vv_offsets[i + 1]; ++t) {
            const Index j = mesh.vv[t];
            n += (j > i ? j - i : i - j) > window;
          }
        return n;
      },
      [](std::uint64_t a, std::uint64_t b) { return a + b; });
  return double(far) / double(mesh.vv.size());
}

Reordered reorder(const MeshView& mesh, std::vector<Index> order) {
  check_view("reorder", mesh);
  const Index V = mesh.num_vertices(), F = mesh.num_faces();
  if (order.size() != V)
    throw InvalidInput("reorder: the order has " + std::to_string(order.size()) +
                       " entries for " + std::to_string(V) + " vertices");
  std::vector<Index> new_id(V, ~Index(0));
  for (Index n = 0; n < V; ++n) {
    if (order[n] >= V || new_id[order[n]] != ~Index(0))
      throw InvalidInput("reorder: the order is not a permutation (entry " + std::to_string(n) + ")");
    new_id[order[n]] = n;
  }
  std::vector<Real> x(V), y(V), z(V);
  tbb::parallel_for(tbb::blocked_range<Index>(0, V, 1 << 14), [&](const tbb::blocked_range<Index>& r) {
    for (Index n = r.begin(); n != r.end(); ++n)
      x[n] = mesh.x[order[n]], y[n] = mesh.y[order[n]], z[n] = mesh.z[order[n]];
  });
  std::vector<std::pair<Index, Index>> fkey(F);  // (lowest new vertex, old face): distinct
  tbb::parallel_for(tbb::blocked_range<Index>(0, F, 1 << 14), [&](const tbb::blocked_range<Index>& r) {
    for (Index f = r.begin(); f != r.end(); ++f) {
      const Index* t = mesh.triangles.data() + 3 * std::size_t(f);
      fkey[f] = {std::min({new_id[t[0]], new_id[t[1]], new_id[t[2]]}), f};
    }
  });
  tbb::parallel_sort(fkey.begin(), fkey.end());
  std::vector<Index> tri(3 * std::size_t(F));
  std::vector<Index> face_order(F);
  tbb::parallel_for(tbb::blocked_range<Index>(0, F, 1 << 14), [&](const tbb::blocked_range<Index>& r) {
    for (Index n = r.begin(); n != r.end(); ++n) {
      const Index f = fkey[n].second;
      face_order[n] = f;
      for (int c = 0; c < 3; ++c) tri[3 * std::size_t(n) + c] = new_id[mesh.triangles[3 * std::size_t(f) + c]];
    }
  });
  return {build_mesh(x, y, z, tri), std::move(order), std::move(face_order)};
}

}  // namespace psm
