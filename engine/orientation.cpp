// Face winding: the count of misoriented edges and the canonical winding (orientation.hpp).
#include "engine/orientation.hpp"

#include "engine/metrics.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_reduce.h>

#include <array>
#include <bit>

namespace psm {

namespace {

constexpr Index kGrain = 4096;
constexpr Index kNone = ~Index(0);

}  // namespace

Index misoriented_edges(const MeshView& m) {
  check_view("misoriented_edges", m);
  const Index nv = m.num_vertices();
  return tbb::parallel_reduce(
      tbb::blocked_range<Index>(0, nv, kGrain), Index(0),
      [&](const tbb::blocked_range<Index>& r, Index n) {
        std::vector<std::array<std::uint16_t, 2>> dir;  // per ring slot: corners going to j, from j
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
          dir.assign(s1 - s0, {0, 0});
          // Corner p of i: its face goes i -> next (the slot vf_slots[2p]) and prev -> i.
          for (Index p = q0; p < q1; ++p)
            for (int side = 0; side < 2; ++side) {
              std::uint16_t& c = dir[m.vf_slots[2 * std::size_t(p) + side] - s0][side];
              c = std::uint16_t(c + (c < 0xffff));
            }
          for (Index s = s0; s < s1; ++s)  // each edge once, from its smaller end
            if (m.vv[s] > i && m.edge_faces[s] == 2) {
              const auto [to, from] = dir[s - s0];
              n += to + from == 2 && (to == 2 || from == 2);  // two faces (no repeat), one way
            }
        }
        return n;
      },
      [](Index a, Index b) { return a + b; });
}

Orientation canonical_orientation(const MeshView& m) {
  Orientation o;
  o.misoriented_edges = misoriented_edges(m);
  const Index nf = m.num_faces();
  if (nf == 0) return o;
  const BoundingBox box = bounding_box(m);
  const std::array<double, 3> centre = {0.5 * (box.min[0] + box.max[0]),
                                        0.5 * (box.min[1] + box.max[1]),
                                        0.5 * (box.min[2] + box.max[2])};
  if (o.misoriented_edges == 0) {
    if (signed_volume(m, centre) < 0) {
      o.flip.assign(nf, 1);
      o.flipped = nf;
    }
    return o;
  }
  const Index* t = m.triangles.data();
  std::vector<std::uint8_t> flip(nf, 0);
  std::vector<Index> patch(nf, kNone), queue;
  std::vector<std::uint8_t> bad;
  for (Index seed = 0; seed < nf; ++seed) {
    if (patch[seed] != kNone) continue;
    const Index id = o.patches++;
    bad.push_back(0);
    patch[seed] = id;
    queue.assign(1, seed);
    for (std::size_t q = 0; q < queue.size(); ++q) {
      const Index f = queue[q];
      for (int k = 0; k < 3; ++k) {
        // Edge a -> b of f's own winding; third: f's other vertex.
        const Index a = t[3 * f + k], b = t[3 * f + (k + 1) % 3], third = t[3 * f + (k + 2) % 3];
        // The one other face on a and b (not on f's three vertices), else no neighbour: a
        // boundary or non-manifold edge does not join faces.
        Index g = kNone, found = 0;
        bool g_forward = false;  // g's own winding goes a -> b
        for (Index p = m.vf_offsets[a]; p < m.vf_offsets[a + 1] && found < 2; ++p) {
          const Index c = m.vf[p], h = c / 3, kk = c % 3;
          if (h == f) continue;
          const Index nx = t[3 * h + (kk + 1) % 3], pv = t[3 * h + (kk + 2) % 3];
          if (nx != b && pv != b) continue;
          if ((nx == b ? pv : nx) == third) continue;  // f repeated
          g = h, g_forward = nx == b, ++found;
        }
        if (found != 1) continue;
        // Consistent: g goes b -> a where f (as wound now) goes a -> b.
        const bool f_forward = !flip[f];
        const bool want_flip = g_forward == f_forward;
        if (patch[g] == kNone) {
          patch[g] = id, flip[g] = want_flip;
          queue.push_back(g);
        } else if (patch[g] == id && bool(flip[g]) != want_flip) {
          bad[id] = 1;  // the walk came round the other way: no consistent winding
        }
      }
    }
  }
  // Each patch outward: its signed volume about the box centre, in face order (deterministic).
  std::vector<double> volume(o.patches, 0.0);
  for (Index f = 0; f < nf; ++f) {
    double v[3][3];
    for (int k = 0; k < 3; ++k) {
      const Index i = t[3 * f + k];
      v[k][0] = double(m.x[i]) - centre[0];
      v[k][1] = double(m.y[i]) - centre[1];
      v[k][2] = double(m.z[i]) - centre[2];
    }
    const double cx = v[1][1] * v[2][2] - v[1][2] * v[2][1],
                 cy = v[1][2] * v[2][0] - v[1][0] * v[2][2],
                 cz = v[1][0] * v[2][1] - v[1][1] * v[2][0];
    const double d = v[0][0] * cx + v[0][1] * cy + v[0][2] * cz;
    volume[patch[f]] += flip[f] ? -d : d;
  }
  for (Index f = 0; f < nf; ++f) {
    flip[f] ^= std::uint8_t(volume[patch[f]] < 0);
    o.flipped += flip[f];
  }
  for (const std::uint8_t b : bad) o.nonorientable += b;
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
