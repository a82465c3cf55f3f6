// CSR adjacency of an indexed triangle set: vertex -> corners by count / prefix sum / scatter in
// corner order, then per vertex in parallel the sorted ring from its corners, so the arrays do
// not depend on the thread count.
//
// Based on: the three-pass CSR build of meshoptimizer (updateEdgeAdjacency) and of the GAP
// benchmark suite (CountDegrees -> ParallelPrefixSum -> SquishCSR).
#include "engine/mesh.hpp"

#include "engine/detail/vertex_normal.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <numeric>
#include <string>

namespace psm {
namespace {

constexpr Index kNone = std::numeric_limits<Index>::max();
constexpr std::size_t kGrain = 4096;  // vertices or faces per task: amortises TBB overhead

// build_mesh's mark, between its steps 2 and 3, of a vertex with a face that repeats the vertices
// of another face (not a VertexFlag: cleared before build_mesh returns).
constexpr std::uint8_t kHasDuplicates = 0x80;

// The number of distinct third(key) over the n keys of one ring slot (its faces): 1 or 2 for
// nearly every edge, so those without a buffer.
template <class Third>
Index distinct_thirds(const std::uint64_t* keys, std::size_t n, Third&& third,
                      std::vector<Index>& buf) {
  if (n == 1) return 1;
  if (n == 2) return third(keys[0]) == third(keys[1]) ? 1 : 2;
  buf.resize(n);
  for (std::size_t k = 0; k < n; ++k) buf[k] = third(keys[k]);
  std::sort(buf.begin(), buf.end());
  return Index(std::unique(buf.begin(), buf.end()) - buf.begin());
}

// Smallest index in [0, n) for which bad(i) holds, or n. Parallel, result independent of threads.
template <class Pred>
std::size_t first_bad(std::size_t n, Pred bad) {
  return tbb::parallel_reduce(
      tbb::blocked_range<std::size_t>(0, n, kGrain), n,
      [&](const tbb::blocked_range<std::size_t>& r, std::size_t best) {
        for (std::size_t i = r.begin(); i < r.end() && i < best; ++i)
          if (bad(i)) return i;
        return best;
      },
      [](std::size_t a, std::size_t b) { return std::min(a, b); });
}

// In place: entries 1..n hold counts on entry (entry 0 is 0); on exit, exclusive offsets.
// \throws InvalidInput if the total reaches kNone (`what`: the entries counted, for the message).
void counts_to_offsets(Buffer<Index>& a, const char* what) {
  std::uint64_t total = 0;
  for (std::size_t i = 1; i < a.size(); ++i) {
    total += a[i];
    if (total >= kNone)
      throw InvalidInput(std::string("build_mesh: more than 4294967294 ") + what +
                         ", which 32-bit indices cannot hold");
    a[i] = Index(total);
  }
}

template <class T>
void parallel_copy(Span<const T> from, Buffer<T>& to) {
  to.resize(from.size());
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, from.size(), 16 * kGrain),
                    [&](const auto& r) {
                      std::copy(from.begin() + std::ptrdiff_t(r.begin()),
                                from.begin() + std::ptrdiff_t(r.end()), to.begin() + std::ptrdiff_t(r.begin()));
                    });
}

template <class T>
void parallel_fill(Buffer<T>& a, std::size_t n, T value) {
  a.resize(n);  // no zero fill (Buffer); first touch spread over the threads
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 16 * kGrain), [&](const auto& r) {
    std::fill(a.begin() + std::ptrdiff_t(r.begin()), a.begin() + std::ptrdiff_t(r.end()), value);
  });
}

void validate(Span<const Real> x, Span<const Real> y, Span<const Real> z, Span<const Index> t) {

  if (x.size() != y.size() || x.size() != z.size())
    throw InvalidInput("build_mesh: x, y, z have " + std::to_string(x.size()) + ", " +
                       std::to_string(y.size()) + ", " + std::to_string(z.size()) +
                       " elements; expected equal sizes");
  if (t.size() % 3 != 0)
    throw InvalidInput("build_mesh: triangles has " + std::to_string(t.size()) +
                       " indices; expected a multiple of 3");
  // kNone is reserved as "no index", and CSR offsets count corners and directed edges in Index.
  if (x.size() >= kNone || t.size() >= kNone)
    throw InvalidInput("build_mesh: " + std::to_string(x.size()) + " vertices and " +
                       std::to_string(t.size() / 3) +
                       " faces exceed 32-bit indices (at most 4294967294 of each corner/vertex)");
  const std::size_t nv = x.size();
  const std::size_t bad_v = first_bad(nv, [&](std::size_t i) {
    return !std::isfinite(x[i]) || !std::isfinite(y[i]) || !std::isfinite(z[i]);
  });
  if (bad_v != nv)
    throw InvalidInput("build_mesh: vertex " + std::to_string(bad_v) +
                       " has a non-finite coordinate (" + std::to_string(x[bad_v]) + ", " +
                       std::to_string(y[bad_v]) + ", " + std::to_string(z[bad_v]) + ")");
  const std::size_t nf = t.size() / 3;
  const std::size_t bad_f = first_bad(nf, [&](std::size_t f) {
    const Index a = t[3 * f], b = t[3 * f + 1], c = t[3 * f + 2];
    return a >= nv || b >= nv || c >= nv || a == b || b == c || a == c;
  });
  if (bad_f != nf) {
    const Index a = t[3 * bad_f], b = t[3 * bad_f + 1], c = t[3 * bad_f + 2];
    const std::string face = "build_mesh: face " + std::to_string(bad_f) + " (" +
                             std::to_string(a) + ", " + std::to_string(b) + ", " +
                             std::to_string(c) + ")";
    if (a >= nv || b >= nv || c >= nv)
      throw InvalidInput(face + " has an index out of range; the mesh has " + std::to_string(nv) +
                         " vertices");
    throw InvalidInput(face + " has fewer than 3 distinct vertex indices");
  }
}

}  // namespace

MeshView view(const Mesh& m) {
  return MeshView{m.x, m.y, m.z, m.triangles, m.vv_offsets, m.vv, m.edge_faces,
                  m.vf_offsets, m.vf, m.vf_slots, m.vertex_flags};
}

void check_view(const char* who, const MeshView& m) {
  const std::size_t nv = m.x.size(), nc = m.triangles.size();
  auto bad = [&](const char* what, std::size_t got, std::size_t want) {
    throw InvalidInput(std::string(who) + ": mesh view is inconsistent: " + what + " has " +
                       std::to_string(got) + " elements, expected " + std::to_string(want) +
                       " (build it with build_mesh())");
  };
  // A view of nothing (of a default Mesh{}) is an empty mesh, not an inconsistent one.
  if (nv == 0 && nc == 0 && m.y.empty() && m.z.empty() && m.vv_offsets.empty() &&
      m.vf_offsets.empty() && m.vv.empty() && m.vf.empty() && m.edge_faces.empty() &&
      m.vf_slots.empty() && m.vertex_flags.empty())
    return;
  if (m.y.size() != nv) bad("y", m.y.size(), nv);
  if (m.z.size() != nv) bad("z", m.z.size(), nv);
  if (nc % 3) bad("triangles", nc, nc - nc % 3);
  if (m.vv_offsets.size() != nv + 1) bad("vv_offsets", m.vv_offsets.size(), nv + 1);
  if (m.vf_offsets.size() != nv + 1) bad("vf_offsets", m.vf_offsets.size(), nv + 1);
  if (m.vertex_flags.size() != nv) bad("vertex_flags", m.vertex_flags.size(), nv);
  if (m.vv_offsets.back() != m.vv.size()) bad("vv", m.vv.size(), m.vv_offsets.back());
  if (m.edge_faces.size() != m.vv.size()) bad("edge_faces", m.edge_faces.size(), m.vv.size());
  if (m.vf.size() != nc) bad("vf", m.vf.size(), nc);
  if (m.vf_offsets.back() != nc) bad("vf_offsets.back()", m.vf_offsets.back(), nc);
  if (m.vf_slots.size() != 2 * nc) bad("vf_slots", m.vf_slots.size(), 2 * nc);
}

Index find_slot(const MeshView& m, Index i, Index j) {
  const Index* b = m.vv.data() + m.vv_offsets[i];
  const Index* e = m.vv.data() + m.vv_offsets[i + 1];
  const Index* it = std::lower_bound(b, e, j);
  return (it != e && *it == j) ? Index(it - m.vv.data()) : kNone;
}

namespace {
template <class T>
void vertex_normals_into(const MeshView& m, Span<T> nx, Span<T> ny, Span<T> nz) {
  check_view("vertex_normals", m);
  const std::size_t n = m.num_vertices();
  if (nx.size() != n || ny.size() != n || nz.size() != n)
    throw InvalidInput("vertex_normals: the outputs have " + std::to_string(nx.size()) + ", " +
                       std::to_string(ny.size()) + " and " + std::to_string(nz.size()) +
                       " entries; expected " + std::to_string(n) + " each");
  tbb::parallel_for(tbb::blocked_range<Index>(0, Index(n), 4096),
                    [&](const tbb::blocked_range<Index>& r) {
                      for (Index i = r.begin(); i < r.end(); ++i) {
                        double v[3];
                        detail::unit_vertex_normal(m, i, v);  // zero when it has no length
                        nx[i] = T(v[0]), ny[i] = T(v[1]), nz[i] = T(v[2]);
                      }
                    });
}
}  // namespace

void vertex_normals(const MeshView& m, Span<float> nx, Span<float> ny, Span<float> nz) {
  vertex_normals_into(m, nx, ny, nz);
}
void vertex_normals(const MeshView& m, Span<double> nx, Span<double> ny, Span<double> nz) {
  vertex_normals_into(m, nx, ny, nz);
}

Mesh build_mesh(Span<const Real> x, Span<const Real> y, Span<const Real> z,
                Span<const Index> triangles) {
  validate(x, y, z, triangles);
  Mesh m;
  parallel_copy(x, m.x);
  parallel_copy(y, m.y);
  parallel_copy(z, m.z);
  parallel_copy(triangles, m.triangles);
  const std::size_t nv = m.x.size();
  const std::size_t nc = m.triangles.size();
  const Index* tri = m.triangles.data();

  // 1. vertex -> incident corners: count, prefix sum, scatter in corner order, so each range
  //    comes out sorted. Serial: on two threads, atomic counts and cursors plus the sort of each
  //    range that their order then needs took longer than this.
  parallel_fill(m.vf_offsets, nv + 1, Index(0));
  Index* vfo_w = m.vf_offsets.data();
  for (std::size_t c = 0; c < nc; ++c) ++vfo_w[tri[c] + 1];
  counts_to_offsets(m.vf_offsets, "incident corners");  // below kNone: validated
  const Index* vfo = m.vf_offsets.data();
  m.vf.resize(nc);
  {
    Buffer<Index> cursor(nv);
    Index* at = cursor.data();
    std::copy(vfo, vfo + nv, at);
    Index* vf = m.vf.data();
    for (std::size_t c = 0; c < nc; ++c) vf[at[tri[c]]++] = Index(c);
  }

  // 2. Per vertex: its ring candidates (each incident corner's two other vertices) as keys
  //    j << 32 | candidate, candidate = 2 q + side for the q-th incident corner, sorted, so equal
  //    j lie side by side in ascending order and each run is one ring slot (the sorted, unique
  //    ring; a run's length is the edge's count of faces, its distinct third vertices the
  //    count edge_faces keeps). Written now: the ring size, the
  //    flags, and each candidate's local slot in vf_slots (made absolute in step 3). A vertex
  //    writes only its own entries, so there are no races.
  m.vv_offsets.resize(nv + 1);
  m.vv_offsets[0] = 0;
  m.vf_slots.resize(2 * nc);
  m.vertex_flags.resize(nv);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, nv, kGrain), [&](const auto& r) {
    std::vector<std::uint64_t> keys;
    std::vector<Index> ends, thirds;  // ends[candidate]: its vertex
    std::vector<Index> parent;  // union-find over the incident faces of one vertex (fan count)
    for (std::size_t i = r.begin(); i < r.end(); ++i) {
      const Index q0 = vfo[i], nfi = vfo[i + 1] - q0;
      if (nfi == 0) {
        m.vv_offsets[i + 1] = 0;
        m.vertex_flags[i] = kIsolated;
        continue;
      }
      keys.resize(2 * std::size_t(nfi));
      ends.resize(keys.size());
      for (Index q = 0; q < nfi; ++q) {
        const Index c = m.vf[q0 + q], f = c / 3, k = c % 3;
        const std::uint64_t j1 = tri[3 * f + (k + 1) % 3], j2 = tri[3 * f + (k + 2) % 3];
        keys[2 * q] = j1 << 32 | (2 * q);
        keys[2 * q + 1] = j2 << 32 | (2 * q + 1);
        ends[2 * q] = Index(j1), ends[2 * q + 1] = Index(j2);
      }
      std::sort(keys.begin(), keys.end());
      // The third vertex of a candidate's face: the corner's other neighbour.
      auto third = [&](std::uint64_t key) { return ends[Index(key) ^ 1]; };
      parent.resize(nfi);
      std::iota(parent.begin(), parent.end(), Index(0));
      auto root = [&](Index a) {
        while (parent[a] != a) a = parent[a] = parent[parent[a]];
        return a;
      };
      Index* local = m.vf_slots.data() + 2 * std::size_t(q0);
      Index deg = 0, fans = nfi;
      std::uint8_t flags = 0;
      for (std::size_t a = 0, n = keys.size(); a < n; ++deg) {
        const std::uint64_t j = keys[a] >> 32;
        const Index qa = Index(keys[a]) / 2;  // the run's other faces join this face's fan
        local[Index(keys[a])] = deg;
        std::size_t b = a + 1;
        for (; b < n && keys[b] >> 32 == j; ++b) {
          local[Index(keys[b])] = deg;
          if (const Index ra = root(qa), rb = root(Index(keys[b]) / 2); ra != rb) {
            parent[rb] = ra;
            --fans;
          }
        }
        // The edge's faces counted by their third vertex: a face that repeats the vertices of
        // another (in either orientation) is not another face of the edge.
        const Index d = distinct_thirds(keys.data() + a, b - a, third, thirds);
        if (d != b - a) flags |= kHasDuplicates;
        if (d == 1) flags |= kBoundary;     // an edge of one face
        if (d > 2) flags |= kNonManifold;  // of three or more
        a = b;
      }
      if (fans > 1) flags |= kNonManifold;
      m.vv_offsets[i + 1] = deg;
      m.vertex_flags[i] = flags;  // kHasDuplicates is cleared in step 3
    }
  });
  // Up to 2 #C directed edges: more than 32-bit slots hold on a huge non-manifold input.
  counts_to_offsets(m.vv_offsets, "directed edges in the vertex rings");
  const Index* vvo = m.vv_offsets.data();

  // 3. Per vertex: the ring and the faces per edge from the local slots, which become vv slots.
  m.vv.resize(vvo[nv]);
  m.edge_faces.resize(vvo[nv]);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, nv, kGrain), [&](const auto& r) {
    std::vector<std::uint64_t> pairs;  // slot << 32 | third vertex of one of the slot's faces
    for (std::size_t i = r.begin(); i < r.end(); ++i) {
      const Index base = vvo[i];
      std::fill(m.edge_faces.begin() + base, m.edge_faces.begin() + vvo[i + 1], Index(0));
      for (Index p = vfo[i]; p < vfo[i + 1]; ++p) {
        const Index c = m.vf[p], f = c / 3, k = c % 3;
        for (Index side = 0; side < 2; ++side) {
          Index& slot = m.vf_slots[2 * std::size_t(p) + side];
          slot += base;
          m.vv[slot] = tri[3 * f + (k + 1 + side) % 3];
          ++m.edge_faces[slot];
        }
      }
      if (!(m.vertex_flags[i] & kHasDuplicates)) continue;
      // Faces repeating another's vertices: each edge counts the distinct third vertices of its
      // faces (as the flags of step 2 did). Rare, so a second pass here.
      m.vertex_flags[i] &= std::uint8_t(~kHasDuplicates);
      pairs.clear();
      for (Index p = vfo[i]; p < vfo[i + 1]; ++p) {
        const Index c = m.vf[p], f = c / 3, k = c % 3;
        for (Index side = 0; side < 2; ++side)
          pairs.push_back(std::uint64_t(m.vf_slots[2 * std::size_t(p) + side]) << 32 |
                          tri[3 * f + (k + 2 - side) % 3]);
      }
      std::sort(pairs.begin(), pairs.end());
      pairs.erase(std::unique(pairs.begin(), pairs.end()), pairs.end());
      std::fill(m.edge_faces.begin() + base, m.edge_faces.begin() + vvo[i + 1], Index(0));
      for (const std::uint64_t q : pairs) ++m.edge_faces[q >> 32];
    }
  });
  return m;
}

void set_positions(Mesh& m, Span<const Real> x, Span<const Real> y, Span<const Real> z) {
  const std::size_t n = m.x.size();
  if (x.size() != n || y.size() != n || z.size() != n)
    throw InvalidInput("set_positions: got " + std::to_string(x.size()) + ", " +
                       std::to_string(y.size()) + ", " + std::to_string(z.size()) +
                       " coordinates; the mesh has " + std::to_string(n) + " vertices");
  const std::size_t bad = first_bad(n, [&](std::size_t i) {
    return !std::isfinite(x[i]) || !std::isfinite(y[i]) || !std::isfinite(z[i]);
  });
  if (bad != n)
    throw InvalidInput("set_positions: vertex " + std::to_string(bad) + " is not finite");
  std::copy(x.begin(), x.end(), m.x.begin());
  std::copy(y.begin(), y.end(), m.y.begin());
  std::copy(z.begin(), z.end(), m.z.begin());
}

double BoundingBox::diagonal() const {
  const double dx = max[0] - min[0], dy = max[1] - min[1], dz = max[2] - min[2];
  return std::sqrt(dx * dx + dy * dy + dz * dz);
}

BoundingBox bounding_box(const MeshView& m) {
  check_view("bounding_box", m);
  const Index n = m.num_vertices();
  const bool all = m.num_faces() == 0;
  struct Acc {
    double lo[3], hi[3];
  };
  constexpr double inf = std::numeric_limits<double>::infinity();
  const Acc init{{inf, inf, inf}, {-inf, -inf, -inf}};
  const Acc a = tbb::parallel_reduce(
      tbb::blocked_range<Index>(0, n, kGrain), init,
      [&](const tbb::blocked_range<Index>& r, Acc acc) {
        for (Index i = r.begin(); i < r.end(); ++i) {
          if (!all && (m.vertex_flags[i] & kIsolated)) continue;
          const double p[3] = {m.x[i], m.y[i], m.z[i]};
          for (int d = 0; d < 3; ++d) {
            acc.lo[d] = std::min(acc.lo[d], p[d]);
            acc.hi[d] = std::max(acc.hi[d], p[d]);
          }
        }
        return acc;
      },
      [](Acc p, const Acc& q) {  // min/max are order-free: deterministic
        for (int d = 0; d < 3; ++d) {
          p.lo[d] = std::min(p.lo[d], q.lo[d]);
          p.hi[d] = std::max(p.hi[d], q.hi[d]);
        }
        return p;
      });
  BoundingBox b;
  if (a.lo[0] <= a.hi[0])
    for (int d = 0; d < 3; ++d) b.min[d] = a.lo[d], b.max[d] = a.hi[d];
  return b;
}

double mean_edge_length(const MeshView& m) {
  check_view("mean_edge_length", m);
  const Index n = m.num_vertices();
  if (m.vv.empty()) return 0.0;
  // Deterministic sum: fixed chunks of vertices summed serially, chunk sums added in order.
  constexpr Index kChunk = 8192;
  const Index chunks = (n + kChunk - 1) / kChunk;
  std::vector<double> part(chunks, 0.0);
  tbb::parallel_for(Index(0), chunks, [&](Index c) {
    double s = 0;
    const Index end = std::min(n, (c + 1) * kChunk);
    for (Index i = c * kChunk; i < end; ++i)
      for (Index k = m.vv_offsets[i]; k < m.vv_offsets[i + 1]; ++k) {
        const Index j = m.vv[k];
        if (j < i) continue;  // each undirected edge once
        const double dx = double(m.x[j]) - m.x[i], dy = double(m.y[j]) - m.y[i],
                     dz = double(m.z[j]) - m.z[i];
        s += std::sqrt(dx * dx + dy * dy + dz * dz);
      }
    part[c] = s;
  });
  return std::accumulate(part.begin(), part.end(), 0.0) / double(m.vv.size() / 2);
}

std::vector<Index> degenerate_faces(const MeshView& m) {
  check_view("degenerate_faces", m);
  std::vector<Index> out;
  const Index nf = m.num_faces();
  for (Index f = 0; f < nf; ++f) {
    const Index a = m.triangles[3 * f], b = m.triangles[3 * f + 1], c = m.triangles[3 * f + 2];
    const double ux = double(m.x[b]) - m.x[a], uy = double(m.y[b]) - m.y[a],
                 uz = double(m.z[b]) - m.z[a];
    const double vx = double(m.x[c]) - m.x[a], vy = double(m.y[c]) - m.y[a],
                 vz = double(m.z[c]) - m.z[a];
    const double nx = uy * vz - uz * vy, ny = uz * vx - ux * vz, nz = ux * vy - uy * vx;
    if (nx == 0 && ny == 0 && nz == 0) out.push_back(f);
  }
  return out;
}

std::vector<std::vector<Index>> boundary_loops(const MeshView& m) {
  check_view("boundary_loops", m);
  // Directed walk over undirected boundary edges: at each vertex take the smallest unused
  // boundary neighbour. Edges are marked used on both CSR slots.
  const Index n = m.num_vertices();
  std::vector<std::uint8_t> used(m.vv.size(), 0);  // per CSR slot
  std::vector<std::vector<Index>> loops;
  auto mark = [&](Index i, Index s) {
    used[s] = 1;
    used[find_slot(m, m.vv[s], i)] = 1;
  };
  for (Index start = 0; start < n; ++start) {
    if (!(m.vertex_flags[start] & kBoundary)) continue;
    for (;;) {
      Index s0 = kNone;
      for (Index s = m.vv_offsets[start]; s < m.vv_offsets[start + 1]; ++s)
        if (m.edge_faces[s] == 1 && !used[s]) {
          s0 = s;
          break;
        }
      if (s0 == kNone) break;
      std::vector<Index> loop{start};
      mark(start, s0);
      Index cur = m.vv[s0];
      while (cur != start) {
        loop.push_back(cur);
        Index next = kNone;
        for (Index s = m.vv_offsets[cur]; s < m.vv_offsets[cur + 1]; ++s)
          if (m.edge_faces[s] == 1 && !used[s]) {
            next = s;
            break;
          }
        if (next == kNone) break;  // open chain (pinched boundary): ends here
        mark(cur, next);
        cur = m.vv[next];
      }
      loops.push_back(std::move(loop));
    }
  }
  return loops;
}

MeshStats mesh_stats(const MeshView& m) {
  check_view("mesh_stats", m);
  MeshStats s;
  s.vertices = m.num_vertices();
  s.faces = m.num_faces();
  s.edges = Index(m.vv.size() / 2);
  s.mean_edge = mean_edge_length(m);
  s.bbox = bounding_box(m);
  for (Index i = 0; i < s.vertices; ++i) {
    if (m.vertex_flags[i] & kNonManifold) ++s.nonmanifold_vertices;
    if (m.vertex_flags[i] & kIsolated) ++s.isolated_vertices;
    for (Index k = m.vv_offsets[i]; k < m.vv_offsets[i + 1]; ++k) {
      if (m.vv[k] < i) continue;
      if (m.edge_faces[k] == 1) ++s.boundary_edges;
      if (m.edge_faces[k] > 2) ++s.nonmanifold_edges;
    }
  }
  s.boundary_loops = Index(boundary_loops(m).size());
  s.degenerate_faces = Index(degenerate_faces(m).size());
  // Components of faces: those of the vertex graph less the isolated vertices.
  component_labels(m, &s.components);
  s.components -= s.isolated_vertices;
  return s;
}

std::vector<Index> component_labels(const MeshView& m, Index* count) {
  check_view("component_labels", m);
  const Index n = m.num_vertices();
  // Union-find with the smaller root kept: every root is its component's smallest vertex.
  std::vector<Index> parent(n);
  std::iota(parent.begin(), parent.end(), Index(0));
  auto root = [&](Index a) {
    while (parent[a] != a) a = parent[a] = parent[parent[a]];
    return a;
  };
  for (Index i = 0; i < n; ++i)
    for (Index k = m.vv_offsets[i]; k < m.vv_offsets[i + 1]; ++k) {
      const Index ra = root(i), rb = root(m.vv[k]);
      if (ra != rb) parent[std::max(ra, rb)] = std::min(ra, rb);
    }
  for (Index i = 0; i < n; ++i) parent[i] = root(i);
  // Then labels in place: a root is its component's smallest index, so it is labelled before
  // its members read the label through it.
  Index c = 0;
  for (Index i = 0; i < n; ++i) parent[i] = parent[i] == i ? c++ : parent[parent[i]];
  if (count) *count = c;
  return parent;
}

}  // namespace psm
