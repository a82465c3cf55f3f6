// Face winding: the count of misoriented edges and the consistent winding (orientation.hpp).
#include "engine/orientation.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>

#include <algorithm>
#include <bit>
#include <string>

namespace psm {

namespace {

constexpr Index kGrain = 4096;
constexpr Index kNone = ~Index(0);

// One face of an edge (a, b), seen from a < b: the face, which of its edges (a, b) is (edge k
// runs from corner k to corner k + 1), whether it runs a -> b, its third vertex, and b.
struct EdgeFace {
  Index slot, third, face, other;
  std::uint8_t k, forward;
  bool operator<(const EdgeFace& o) const {
    return slot != o.slot ? slot < o.slot : third != o.third ? third < o.third : face < o.face;
  }
};

// The faces of vertex i's edges to larger neighbours with one or two distinct faces
// (edge_faces 1 or 2), sorted by slot, then third vertex, then face: a face and its copies (the
// same third vertex) side by side, the face first (the smallest index of its vertex set).
void edge_faces_of(const MeshView& m, Index i, std::vector<EdgeFace>& out) {
  out.clear();
  const Index* t = m.triangles.data();
  for (Index p = m.vf_offsets[i]; p < m.vf_offsets[i + 1]; ++p) {
    const Index c = m.vf[p], f = c / 3, k = c % 3;
    const Index next = t[3 * f + (k + 1) % 3], prev = t[3 * f + (k + 2) % 3];
    const Index sn = m.vf_slots[2 * std::size_t(p)], sp = m.vf_slots[2 * std::size_t(p) + 1];
    // Edge k runs i -> next; edge k + 2 runs prev -> i.
    if (next > i && m.edge_faces[sn] <= 2)
      out.push_back({sn, prev, f, next, std::uint8_t(k), 1});
    if (prev > i && m.edge_faces[sp] <= 2)
      out.push_back({sp, next, f, prev, std::uint8_t((k + 2) % 3), 0});
  }
  std::sort(out.begin(), out.end());
}

// Calls pair(x, y) for each edge of `e` (one slot's run) with two distinct faces: x and y the
// first face of each of the two third vertices (copies are not neighbours).
template <class Pair>
void for_each_pair(const std::vector<EdgeFace>& e, Pair&& pair) {
  for (std::size_t a = 0; a < e.size();) {
    std::size_t b = a + 1;
    while (b < e.size() && e[b].slot == e[a].slot) ++b;
    std::size_t second = a + 1;
    while (second < b && e[second].third == e[a].third) ++second;
    if (second < b) pair(e[a], e[second]);  // edge_faces 2: exactly two third vertices
    a = b;
  }
}

// Calls copy(first, c) for each copy c of a face (the same three vertices, either way round)
// with `first`, the face it repeats; once a copy: at the face's edge between its two smallest
// vertices (third > other, seen from the smallest).
template <class Copy>
void for_each_copy(const std::vector<EdgeFace>& e, Copy&& copy) {
  for (std::size_t a = 0; a < e.size();) {
    std::size_t b = a + 1;
    while (b < e.size() && e[b].slot == e[a].slot && e[b].third == e[a].third) ++b;
    if (e[a].third > e[a].other)
      for (std::size_t c = a + 1; c < b; ++c) copy(e[a], e[c]);
    a = b;
  }
}

}  // namespace

Index misoriented_edges(const MeshView& m) {
  check_view("misoriented_edges", m);
  const Index nv = m.num_vertices();
  return tbb::parallel_reduce(
      tbb::blocked_range<Index>(0, nv, kGrain), Index(0),
      [&](const tbb::blocked_range<Index>& r, Index n) {
        std::vector<EdgeFace> e;
        for (Index i = r.begin(); i < r.end(); ++i) {
          const Index s0 = m.vv_offsets[i], s1 = m.vv_offsets[i + 1];
          const Index q0 = m.vf_offsets[i], q1 = m.vf_offsets[i + 1];
          if (s1 - s0 <= 64) {  // nearly every vertex: no slot reached twice the same way, done
            std::uint64_t to = 0, from = 0;
            for (Index p = q0; p < q1; ++p) {
              to |= std::uint64_t(1) << (m.vf_slots[2 * std::size_t(p)] - s0);
              from |= std::uint64_t(1) << (m.vf_slots[2 * std::size_t(p) + 1] - s0);
            }
            if (Index(std::popcount(to)) == q1 - q0 && Index(std::popcount(from)) == q1 - q0)
              continue;
          }
          edge_faces_of(m, i, e);
          for_each_pair(e, [&](const EdgeFace& x, const EdgeFace& y) {
            n += x.forward == y.forward;
          });
          // A copy wound against the face it repeats: the same defect.
          for_each_copy(e,
                        [&](const EdgeFace& f, const EdgeFace& c) { n += f.forward != c.forward; });
        }
        return n;
      },
      [](Index a, Index b) { return a + b; });
}

Orientation consistent_orientation(const MeshView& m) {
  Orientation o;
  o.misoriented_edges = misoriented_edges(m);
  const Index nf = m.num_faces(), nv = m.num_vertices();
  if (o.misoriented_edges == 0) return o;
  // Each face's neighbour across each edge (a face of the edge's other third vertex) and
  // whether it runs the edge the same way, written by the edge's smaller vertex (no races).
  std::vector<Index> nbr(3 * std::size_t(nf), kNone);
  std::vector<std::uint8_t> same(3 * std::size_t(nf), 0);
  // A copy of a face: the face it repeats (written once, at its first edge) and whether it runs
  // the same way; wound like that face after the walk.
  std::vector<Index> copy_of(nf, kNone);
  std::vector<std::uint8_t> copy_same(nf, 0);
  tbb::parallel_for(tbb::blocked_range<Index>(0, nv, kGrain), [&](const auto& r) {
    std::vector<EdgeFace> e;
    for (Index i = r.begin(); i < r.end(); ++i) {
      edge_faces_of(m, i, e);
      for_each_pair(e, [&](const EdgeFace& x, const EdgeFace& y) {
        nbr[3 * std::size_t(x.face) + x.k] = y.face;
        nbr[3 * std::size_t(y.face) + y.k] = x.face;
        same[3 * std::size_t(x.face) + x.k] = same[3 * std::size_t(y.face) + y.k] =
            x.forward == y.forward;
      });
      for_each_copy(e, [&](const EdgeFace& f, const EdgeFace& c) {
        copy_of[c.face] = f.face, copy_same[c.face] = f.forward == c.forward;
      });
    }
  });
  // Breadth-first from each patch's first face: a neighbour that runs the shared edge the same
  // way as the face (as wound now) is reversed. Serial: the same result for any thread count.
  std::vector<std::uint8_t> flip(nf, 0);
  std::vector<Index> patch(nf, kNone), queue;
  for (Index seed = 0; seed < nf; ++seed) {
    if (patch[seed] != kNone || copy_of[seed] != kNone) continue;
    const Index id = o.patches++;
    bool bad = false;
    patch[seed] = id;
    queue.assign(1, seed);
    for (std::size_t q = 0; q < queue.size(); ++q) {
      const Index f = queue[q];
      for (int k = 0; k < 3; ++k) {
        const Index g = nbr[3 * std::size_t(f) + k];
        if (g == kNone) continue;
        const bool want = bool(flip[f]) != bool(same[3 * std::size_t(f) + k]);
        if (patch[g] == kNone) {
          patch[g] = id, flip[g] = want;
          queue.push_back(g);
        } else if (bool(flip[g]) != want) {
          bad = true;  // came round the other way: no consistent winding
        }
      }
    }
    // The winding most of the patch's faces have in the file: the fewer reversed (a tie keeps
    // the first face's).
    std::size_t reversed = 0;
    for (const Index f : queue) reversed += flip[f];
    if (2 * reversed > queue.size())
      for (const Index f : queue) flip[f] ^= 1;
    o.nonorientable += bad;
  }
  for (Index f = 0; f < nf; ++f)
    if (copy_of[f] != kNone) flip[f] = std::uint8_t(flip[copy_of[f]] ^ !copy_same[f]);
  for (const std::uint8_t b : flip) o.flipped += b;
  if (o.flipped) o.flip = std::move(flip);
  return o;
}

std::vector<Index> oriented_triangles(const MeshView& m, const Orientation& o) {
  std::vector<Index> t(m.triangles.begin(), m.triangles.end());
  if (o.flip.empty()) return t;
  if (o.flip.size() != m.num_faces())
    throw InvalidInput("oriented_triangles: the orientation has " + std::to_string(o.flip.size()) +
                       " faces; the mesh has " + std::to_string(m.num_faces()));
  for (std::size_t f = 0; f < o.flip.size(); ++f)
    if (o.flip[f]) std::swap(t[3 * f + 1], t[3 * f + 2]);
  return t;
}

}  // namespace psm
