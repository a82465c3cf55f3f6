// Vertex attributes that follow the positions: the normals of a mesh whose vertices moved
// (mesh_io.hpp, refresh_normal_attributes).
#include "io/mesh_io.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

namespace psm::io {
namespace {

template <class T>
T get(const VertexAttribute& a, std::size_t i) {
  T v;
  std::memcpy(&v, a.data.data() + i * sizeof(T), sizeof(T));
  return v;
}

template <class T>
void put(VertexAttribute& a, std::size_t i, T v) {
  std::memcpy(a.data.data() + i * sizeof(T), &v, sizeof(T));
}

double value(const VertexAttribute& a, std::size_t i) {
  return a.type == ScalarType::f32 ? double(get<float>(a, i)) : get<double>(a, i);
}

void store(VertexAttribute& a, std::size_t i, double v) {
  if (a.type == ScalarType::f32)
    put<float>(a, i, float(v));
  else
    put<double>(a, i, v);
}

}  // namespace

NormalAttributes refresh_normal_attributes(std::vector<VertexAttribute>& attributes,
                                           const MeshView& before, Span<const Real> x,
                                           Span<const Real> y, Span<const Real> z) {
  std::array<VertexAttribute*, 3> a{nullptr, nullptr, nullptr};
  const char* names[3] = {"nx", "ny", "nz"};
  for (VertexAttribute& at : attributes)
    for (int d = 0; d < 3; ++d)
      if (at.name == names[d]) a[d] = &at;
  if (!a[0] || !a[1] || !a[2]) return NormalAttributes::absent;
  for (const VertexAttribute* at : a)
    if (at->type != ScalarType::f32 && at->type != ScalarType::f64) return NormalAttributes::kept;
  const std::size_t n = before.num_vertices();
  if (x.size() != n || y.size() != n || z.size() != n)
    throw IoError("refresh_normal_attributes: the new positions have " +
                  std::to_string(x.size()) + " vertices; the mesh has " + std::to_string(n));
  for (const VertexAttribute* at : a)
    if (at->data.size() != n * scalar_size(at->type))
      throw IoError("refresh_normal_attributes: attribute '" + at->name + "' holds " +
                    std::to_string(at->data.size() / scalar_size(at->type)) +
                    " values; the mesh has " + std::to_string(n) + " vertices");
  MeshView moved = before;
  moved.x = x, moved.y = y, moved.z = z;
  std::vector<double> nx(n), ny(n), nz(n);
  vertex_normals(moved, Span<double>(nx), Span<double>(ny), Span<double>(nz));
  // Which vertices moved (bits compared: a position written back unchanged is unchanged).
  const auto same = [](Real p, Real q) { return std::memcmp(&p, &q, sizeof(Real)) == 0; };
  std::vector<std::uint8_t> self(n), star(n);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 8192),
                    [&](const tbb::blocked_range<std::size_t>& r) {
                      for (std::size_t i = r.begin(); i < r.end(); ++i)
                        self[i] = !(same(x[i], before.x[i]) && same(y[i], before.y[i]) &&
                                    same(z[i], before.z[i]));
                    });
  // In one pass: whose star moved (and has a new normal to write), and each one's vote on the
  // orientation, old . new (0 for a non-finite old normal).
  std::vector<double> vote(n, 0.0);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 8192),
                    [&](const tbb::blocked_range<std::size_t>& r) {
                      for (std::size_t i = r.begin(); i < r.end(); ++i) {
                        bool m = self[i];
                        for (Index k = before.vv_offsets[i]; !m && k < before.vv_offsets[i + 1];
                             ++k)
                          m = self[before.vv[k]];
                        star[i] = m && !(nx[i] == 0 && ny[i] == 0 && nz[i] == 0);
                        if (!star[i]) continue;
                        const double d = value(*a[0], i) * nx[i] + value(*a[1], i) * ny[i] +
                                         value(*a[2], i) * nz[i];
                        if (std::isfinite(d)) vote[i] = d;
                      }
                    });
  // The orientation of each connected part: the sign of its votes' sum, added in vertex order
  // (the same sum for any thread count). Per part, since a file's parts may each disagree with
  // their winding differently (a shell written inside out beside one written right).
  Index parts = 0;
  const std::vector<Index> label = component_labels(before, &parts);
  std::vector<double> dot(parts, 0.0);
  for (std::size_t i = 0; i < n; ++i) dot[label[i]] += vote[i];
  std::vector<double> sign(parts);
  for (Index c = 0; c < parts; ++c) sign[c] = dot[c] < 0 ? -1.0 : 1.0;
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 8192),
                    [&](const tbb::blocked_range<std::size_t>& r) {
                      for (std::size_t i = r.begin(); i < r.end(); ++i) {
                        if (!star[i]) continue;
                        const double sg = sign[label[i]];
                        store(*a[0], i, sg * nx[i]);
                        store(*a[1], i, sg * ny[i]);
                        store(*a[2], i, sg * nz[i]);
                      }
                    });
  return NormalAttributes::recomputed;
}

}  // namespace psm::io
