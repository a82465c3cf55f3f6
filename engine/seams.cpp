// Seams: the boundary vertices that coincide, and the triangles welded over them (seams.hpp).
#include "engine/seams.hpp"

#include <tbb/parallel_sort.h>

#include <algorithm>
#include <array>
#include <bit>
#include <cstdint>

namespace psm {

std::vector<Index> seam_representatives(const MeshView& m, Index* copies) {
  check_view("seam_representatives", m);
  const Index nv = m.num_vertices();
  std::vector<Index> rep(nv);
  for (Index i = 0; i < nv; ++i) rep[i] = i;
  struct Key {
    std::array<std::uint32_t, 3> bits;
    Index i;
    bool operator<(const Key& o) const { return bits != o.bits ? bits < o.bits : i < o.i; }
  };
  std::vector<Key> keys;
  for (Index i = 0; i < nv; ++i)
    if ((m.vertex_flags[i] & kBoundary) && !(m.vertex_flags[i] & kIsolated))
      // + 0.0f: -0 becomes +0, so the two zeros weld.
      keys.push_back({{std::bit_cast<std::uint32_t>(m.x[i] + 0.0f),
                       std::bit_cast<std::uint32_t>(m.y[i] + 0.0f),
                       std::bit_cast<std::uint32_t>(m.z[i] + 0.0f)},
                      i});
  tbb::parallel_sort(keys.begin(), keys.end());  // a total order: the same for any thread count
  Index n = 0;
  for (std::size_t a = 0; a < keys.size();) {
    std::size_t b = a + 1;
    for (; b < keys.size() && keys[b].bits == keys[a].bits; ++b) rep[keys[b].i] = keys[a].i, ++n;
    a = b;
  }
  if (copies) *copies = n;
  return rep;
}

std::vector<Index> welded_triangles(const MeshView& m, const std::vector<Index>& rep,
                                    std::vector<Index>* kept) {
  if (rep.size() != m.num_vertices())
    throw InvalidInput("welded_triangles: " + std::to_string(rep.size()) +
                       " representatives for " + std::to_string(m.num_vertices()) + " vertices");
  std::vector<Index> t;
  t.reserve(m.triangles.size());
  if (kept) kept->clear();
  for (Index f = 0; f < m.num_faces(); ++f) {
    const Index a = rep[m.triangles[3 * f]], b = rep[m.triangles[3 * f + 1]],
                c = rep[m.triangles[3 * f + 2]];
    if (a == b || b == c || a == c) continue;
    t.insert(t.end(), {a, b, c});
    if (kept) kept->push_back(f);
  }
  return t;
}

}  // namespace psm
