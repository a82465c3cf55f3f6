#include "scan_meshes.hpp"

#include "data_dir.hpp"
#include "io/mesh_io.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <memory>
#include <mutex>
#include <numeric>
#include <stdexcept>

namespace psm::bench {

namespace fs = std::filesystem;

constexpr Index kNone = ~Index(0);

fs::path cache_dir() {
  const char* env = std::getenv("PSM_BENCH_CACHE");
  return env && *env ? fs::path(env) : fs::path(PSM_BENCH_CACHE_DIR);
}

namespace {

fs::path igea_path() {
  const fs::path d = psm::test::data_dir();
  if (d.empty()) return {};
  const fs::path p = d / "igea.ply";
  std::error_code ec;
  return fs::is_regular_file(p, ec) ? p : fs::path();
}

// The scan the inputs are made from (igea: 134k vertices), or a torus of about its size.
shapes::Soup source_soup() {
  if (const fs::path p = igea_path(); !p.empty()) {
    io::MeshData d = io::read_mesh(p.string());
    shapes::Soup s;
    s.x = std::move(d.x), s.y = std::move(d.y), s.z = std::move(d.z);
    s.tri = std::move(d.triangles);
    return s;
  }
  shapes::Soup s = shapes::torus(1.0, 0.4, 580, 232);  // 134,560 vertices
  shapes::jitter(s, 0.002, 3);
  return s;
}

double mean_edge(const shapes::Soup& s) {
  double sum = 0;
  for (std::size_t f = 0; f < s.tri.size(); f += 3)
    for (int c = 0; c < 3; ++c) {
      const Index a = s.tri[f + c], b = s.tri[f + (c + 1) % 3];
      sum += std::sqrt(double(s.x[a] - s.x[b]) * (s.x[a] - s.x[b]) +
                       double(s.y[a] - s.y[b]) * (s.y[a] - s.y[b]) +
                       double(s.z[a] - s.z[b]) * (s.z[a] - s.z[b]));
    }
  return s.tri.empty() ? 0 : sum / double(s.tri.size());
}

}  // namespace

std::string scan_source() {
  return igea_path().empty() ? "torus (generated: ../shared/data absent)" : "igea";
}

shapes::Soup subdivide(const shapes::Soup& s, int k) {
  if (k < 1) throw std::invalid_argument("subdivide: k must be >= 1");
  const Mesh m = shapes::mesh(s);  // the CSR numbers the unique edges
  const Index V = m.num_vertices(), F = m.num_faces();
  // Edge id per CSR slot (u, v) with u < v; the slot (v, u) looks it up from v's side.
  std::vector<Index> edge_of_slot(m.vv.size(), kNone);
  Index E = 0;
  for (Index u = 0; u < V; ++u)
    for (Index t = m.vv_offsets[u]; t < m.vv_offsets[u + 1]; ++t)
      if (m.vv[t] > u) edge_of_slot[t] = E++;
  auto edge_id = [&](Index u, Index v) {  // u < v
    const Index* b = m.vv.data() + m.vv_offsets[u];
    const Index* e = m.vv.data() + m.vv_offsets[u + 1];
    return edge_of_slot[Index(std::lower_bound(b, e, v) - m.vv.data())];
  };
  const Index per_edge = Index(k - 1), per_face = Index((k - 1) * (k - 2) / 2);
  const std::size_t nv = std::size_t(V) + std::size_t(E) * per_edge + std::size_t(F) * per_face;
  if (nv >= std::size_t(kNone)) throw std::invalid_argument("subdivide: too many vertices");
  shapes::Soup out;
  out.x.resize(nv), out.y.resize(nv), out.z.resize(nv);
  out.tri.resize(std::size_t(F) * k * k * 3);
  std::copy(s.x.begin(), s.x.begin() + V, out.x.begin());
  std::copy(s.y.begin(), s.y.begin() + V, out.y.begin());
  std::copy(s.z.begin(), s.z.begin() + V, out.z.begin());
  auto lerp = [&](Index dst, Index a, Index b, double t) {
    out.x[dst] = Real(s.x[a] + t * (double(s.x[b]) - s.x[a]));
    out.y[dst] = Real(s.y[a] + t * (double(s.y[b]) - s.y[a]));
    out.z[dst] = Real(s.z[a] + t * (double(s.z[b]) - s.z[a]));
  };
  // Edge vertices, interpolated from the lower index so both faces of an edge agree.
  for (Index u = 0; u < V; ++u)
    for (Index t = m.vv_offsets[u]; t < m.vv_offsets[u + 1]; ++t)
      if (edge_of_slot[t] != kNone)
        for (Index q = 1; q < Index(k); ++q)
          lerp(V + edge_of_slot[t] * per_edge + q - 1, u, m.vv[t], double(q) / k);
  const Index face_base = V + E * per_edge;
  std::size_t w = 0;
  std::vector<Index> lattice(std::size_t(k + 1) * (k + 1));
  for (Index f = 0; f < F; ++f) {
    const Index a = s.tri[3 * f], b = s.tri[3 * f + 1], c = s.tri[3 * f + 2];
    // The vertex at step q of k along edge (p0 -> p1).
    auto on_edge = [&](Index p0, Index p1, int q) {
      if (q == 0) return p0;
      if (q == k) return p1;
      return p0 < p1 ? V + edge_id(p0, p1) * per_edge + Index(q - 1)
                     : V + edge_id(p1, p0) * per_edge + Index(k - q - 1);
    };
    Index interior = face_base + f * per_face;
    // Lattice point (i, j) = a + i/k (b - a) + j/k (c - a).
    for (int i = 0; i <= k; ++i)
      for (int j = 0; i + j <= k; ++j) {
        Index id;
        if (j == 0) id = on_edge(a, b, i);
        else if (i == 0) id = on_edge(a, c, j);
        else if (i + j == k) id = on_edge(b, c, j);
        else {
          id = interior++;
          const double ti = double(i) / k, tj = double(j) / k;
          out.x[id] = Real(s.x[a] + ti * (double(s.x[b]) - s.x[a]) + tj * (double(s.x[c]) - s.x[a]));
          out.y[id] = Real(s.y[a] + ti * (double(s.y[b]) - s.y[a]) + tj * (double(s.y[c]) - s.y[a]));
          out.z[id] = Real(s.z[a] + ti * (double(s.z[b]) - s.z[a]) + tj * (double(s.z[c]) - s.z[a]));
        }
        lattice[std::size_t(i) * (k + 1) + j] = id;
      }
    auto P = [&](int i, int j) { return lattice[std::size_t(i) * (k + 1) + j]; };
    for (int i = 0; i < k; ++i)
      for (int j = 0; i + j < k; ++j) {
        out.tri[w++] = P(i, j), out.tri[w++] = P(i + 1, j), out.tri[w++] = P(i, j + 1);
        if (i + j < k - 1)
          out.tri[w++] = P(i + 1, j), out.tri[w++] = P(i + 1, j + 1), out.tri[w++] = P(i, j + 1);
      }
  }
  return out;
}

void scanner_order(shapes::Soup& s, double row) {
  const Index V = s.num_vertices();
  if (V == 0) return;
  const std::vector<Real>* axes[3] = {&s.x, &s.y, &s.z};
  double lo[3], hi[3];
  for (int d = 0; d < 3; ++d) {
    const auto [mn, mx] = std::minmax_element(axes[d]->begin(), axes[d]->end());
    lo[d] = *mn, hi[d] = *mx;
  }
  int order[3] = {0, 1, 2};
  std::sort(order, order + 3, [&](int p, int q) { return hi[p] - lo[p] > hi[q] - lo[q]; });
  const std::vector<Real>& along = *axes[order[0]];
  const std::vector<Real>& across = *axes[order[1]];
  std::vector<std::pair<std::int64_t, Index>> key(V);
  for (Index i = 0; i < V; ++i) key[i] = {std::int64_t((across[i] - lo[order[1]]) / row), i};
  std::sort(key.begin(), key.end(), [&](const auto& p, const auto& q) {
    if (p.first != q.first) return p.first < q.first;
    if (along[p.second] != along[q.second]) return along[p.second] < along[q.second];
    return p.second < q.second;
  });
  std::vector<Index> new_id(V);
  shapes::Soup t;
  t.x.resize(V), t.y.resize(V), t.z.resize(V);
  for (Index n = 0; n < V; ++n) {
    const Index o = key[n].second;
    new_id[o] = n;
    t.x[n] = s.x[o], t.y[n] = s.y[o], t.z[n] = s.z[o];
  }
  const std::size_t F = s.tri.size() / 3;
  std::vector<std::pair<Index, Index>> fkey(F);  // (lowest new vertex, old face)
  for (std::size_t f = 0; f < F; ++f) {
    Index lowest = kNone;
    for (int c = 0; c < 3; ++c) lowest = std::min(lowest, new_id[s.tri[3 * f + c]]);
    fkey[f] = {lowest, Index(f)};
  }
  std::sort(fkey.begin(), fkey.end());
  t.tri.resize(s.tri.size());
  for (std::size_t n = 0; n < F; ++n)
    for (int c = 0; c < 3; ++c) t.tri[3 * n + c] = new_id[s.tri[3 * std::size_t(fkey[n].second) + c]];
  s = std::move(t);
}

namespace {

// k such that k^2 * V0 is closest to `nominal` (the k-fold split multiplies V by about k^2).
int split_for(long nominal, std::size_t v0) {
  return std::max(1, int(std::lround(std::sqrt(double(nominal) / double(v0)))));
}

std::mutex& cache_mutex() {
  static std::mutex m;
  return m;
}

}  // namespace

fs::path scan_mesh_file(long nominal) {
  std::lock_guard lock(cache_mutex());
  static std::unique_ptr<shapes::Soup> source;
  if (!source) source = std::make_unique<shapes::Soup>(source_soup());  // 134k vertices: ms
  const int k = split_for(nominal, source->x.size());
  // The name says what the file is; bump v when the recipe changes.
  const fs::path file = cache_dir() / ((igea_path().empty() ? "torus" : "igea") + std::string("_k") +
                                       std::to_string(k) + "_v1.ply");
  std::error_code ec;
  if (fs::is_regular_file(file, ec)) return file;
  fs::create_directories(cache_dir());
  std::fprintf(stderr, "scan_meshes: making %s (%s split %d-fold, scanner order)...\n",
               file.c_str(), scan_source().c_str(), k);
  shapes::Soup s = subdivide(*source, k);
  const double e = mean_edge(s);
  shapes::jitter(s, 0.1 * e, 17);  // a little noise: 10% of the new mean edge
  scanner_order(s, e);
  io::write_mesh(file.string(), s.x, s.y, s.z, s.tri);  // atomic: no half-written cache
  return file;
}

const shapes::Soup& scan_soup(long nominal) {
  static std::map<long, std::unique_ptr<shapes::Soup>> loaded;
  const fs::path file = scan_mesh_file(nominal);
  std::lock_guard lock(cache_mutex());
  auto& slot = loaded[nominal];
  if (!slot) {
    io::MeshData d = io::read_mesh(file.string());
    slot = std::make_unique<shapes::Soup>();
    slot->x = std::move(d.x), slot->y = std::move(d.y), slot->z = std::move(d.z);
    slot->tri = std::move(d.triangles);
  }
  return *slot;
}

const Mesh& scan_mesh(long nominal) {
  static std::map<long, std::unique_ptr<Mesh>> built;
  const shapes::Soup& s = scan_soup(nominal);
  std::lock_guard lock(cache_mutex());
  auto& slot = built[nominal];
  if (!slot) slot = std::make_unique<Mesh>(shapes::mesh(s));
  return *slot;
}

}  // namespace psm::bench
