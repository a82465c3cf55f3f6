// Polygons whose fan folds over, ear-clipped in their plane (detail/common.hpp,
// untangle_polygons).
#include "io/detail/common.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

namespace psm::io::detail {
namespace {

constexpr std::size_t kMaxCorners = 256;

// Twice the signed area of (p, q, r) in the plane, counter-clockwise positive.
double cross2(const std::array<double, 2>& p, const std::array<double, 2>& q,
              const std::array<double, 2>& r, double sign) {
  return sign * ((q[0] - p[0]) * (r[1] - p[1]) - (q[1] - p[1]) * (r[0] - p[0]));
}

// Whether segments pq and rs meet (touching counts), in the plane.
bool segments_meet(const std::array<double, 2>& p, const std::array<double, 2>& q,
                   const std::array<double, 2>& r, const std::array<double, 2>& s) {
  const double d1 = cross2(r, s, p, 1), d2 = cross2(r, s, q, 1), d3 = cross2(p, q, r, 1),
               d4 = cross2(p, q, s, 1);
  if (((d1 > 0 && d2 < 0) || (d1 < 0 && d2 > 0)) && ((d3 > 0 && d4 < 0) || (d3 < 0 && d4 > 0)))
    return true;
  const auto on = [](const std::array<double, 2>& a, const std::array<double, 2>& b,
                     const std::array<double, 2>& c, double d) {  // c on segment ab, if d == 0
    return d == 0 && std::min(a[0], b[0]) <= c[0] && c[0] <= std::max(a[0], b[0]) &&
           std::min(a[1], b[1]) <= c[1] && c[1] <= std::max(a[1], b[1]);
  };
  return on(r, s, p, d1) || on(r, s, q, d2) || on(p, q, r, d3) || on(p, q, s, d4);
}

// A simple polygon: no two edges that are not neighbours meet. (Ear clipping of one that is not
// would make triangles of some unintended surface; its fan stays.) `work` counts the tests.
bool simple(const std::vector<std::array<double, 2>>& pts, std::uint64_t& work) {
  const std::size_t n = pts.size();
  for (std::size_t i = 0; i < n; ++i)
    for (std::size_t j = i + 2; j < n; ++j) {
      if (i == 0 && j == n - 1) continue;  // neighbours across the wrap
      ++work;
      if (segments_meet(pts[i], pts[(i + 1) % n], pts[j], pts[(j + 1) % n])) return false;
    }
  return true;
}

// Ear clipping of the polygon pts (counter-clockwise for `sign`) into n - 2 triangles of local
// corner numbers; false if some step finds no ear (a self-intersecting polygon) or it takes
// over 8 n^2 containment tests. `work` counts them, against the caller's budget.
bool ear_clip(const std::vector<std::array<double, 2>>& pts, double sign,
              std::vector<std::array<std::uint32_t, 3>>& out, std::uint64_t& work) {
  const std::size_t n = pts.size();
  const std::uint64_t cap = work + 8 * std::uint64_t(n) * n;  // this polygon's share
  std::vector<std::uint32_t> ring(n);
  for (std::size_t i = 0; i < n; ++i) ring[i] = std::uint32_t(i);
  out.clear();
  while (ring.size() > 3) {
    const std::size_t m = ring.size();
    bool clipped = false;
    for (std::size_t i = 0; i < m && !clipped; ++i) {
      const std::uint32_t ia = ring[(i + m - 1) % m], ib = ring[i], ic = ring[(i + 1) % m];
      const auto &a = pts[ia], &b = pts[ib], &c = pts[ic];
      if (!(cross2(a, b, c, sign) > 0)) continue;  // reflex or flat corner: not an ear
      bool empty = true;
      for (std::size_t k = 0; k < m && empty; ++k) {
        const std::uint32_t iv = ring[k];
        if (iv == ia || iv == ib || iv == ic) continue;
        ++work;
        const auto& v = pts[iv];
        // Inside or on the triangle (a corner on an edge would be cut off): not an ear.
        empty = !(cross2(a, b, v, sign) >= 0 && cross2(b, c, v, sign) >= 0 &&
                  cross2(c, a, v, sign) >= 0);
      }
      if (!empty) continue;
      out.push_back({ia, ib, ic});
      ring.erase(ring.begin() + std::ptrdiff_t(i));
      clipped = true;
    }
    if (!clipped || work > cap) return false;
  }
  out.push_back({ring[0], ring[1], ring[2]});
  return true;
}

}  // namespace

bool fan_folds(const MeshData& m, const Index* v, std::size_t n, std::array<double, 3>* normal) {
  if (n < 4) return false;
  std::array<double, 3> nn{0, 0, 0};  // Newell's normal: twice the area, along the normal
  double lo[3] = {m.x[v[0]], m.y[v[0]], m.z[v[0]]}, hi[3] = {lo[0], lo[1], lo[2]};
  for (std::size_t i = 0; i < n; ++i) {
    const Index a = v[i], b = v[(i + 1) % n];
    nn[0] += (double(m.y[a]) - m.y[b]) * (double(m.z[a]) + m.z[b]);
    nn[1] += (double(m.z[a]) - m.z[b]) * (double(m.x[a]) + m.x[b]);
    nn[2] += (double(m.x[a]) - m.x[b]) * (double(m.y[a]) + m.y[b]);
    const double p[3] = {m.x[a], m.y[a], m.z[a]};
    for (int d = 0; d < 3; ++d) lo[d] = std::min(lo[d], p[d]), hi[d] = std::max(hi[d], p[d]);
  }
  const double n2 = nn[0] * nn[0] + nn[1] * nn[1] + nn[2] * nn[2];
  if (!(n2 > 0)) return false;  // no area: nothing to fold
  // Nearly planar only: a bent polygon (a creased quad of a scan) is a surface, not a folded
  // outline; its fan stays.
  const double len = std::sqrt(n2);
  double d2 = 0;
  for (int d = 0; d < 3; ++d) d2 += (hi[d] - lo[d]) * (hi[d] - lo[d]);
  const double diag = std::sqrt(d2);
  const auto off_plane = [&](Index a) {
    return std::abs(((double(m.x[a]) - m.x[v[0]]) * nn[0] + (double(m.y[a]) - m.y[v[0]]) * nn[1] +
                     (double(m.z[a]) - m.z[v[0]]) * nn[2]) /
                    len);
  };
  for (std::size_t i = 1; i < n; ++i)
    if (off_plane(v[i]) > 1e-3 * diag) return false;
  // A fan triangle facing against the normal by more than rounding (1e-6 of the polygon's
  // area): a corner that lies on an edge in the file's decimals may round a hair either way. Or
  // one without area (within the same 1e-6): a corner on the line of v0's edge (a straight
  // corner of the outline) next to v0; ear clipping, which takes no flat ear, avoids it.
  bool folds = false;
  for (std::size_t i = 1; i + 1 < n && !folds; ++i) {
    const Index a = v[0], b = v[i], c = v[i + 1];
    const double u[3] = {double(m.x[b]) - m.x[a], double(m.y[b]) - m.y[a],
                         double(m.z[b]) - m.z[a]};
    const double w[3] = {double(m.x[c]) - m.x[a], double(m.y[c]) - m.y[a],
                         double(m.z[c]) - m.z[a]};
    const double cx = u[1] * w[2] - u[2] * w[1], cy = u[2] * w[0] - u[0] * w[2],
                 cz = u[0] * w[1] - u[1] * w[0];
    folds = cx * nn[0] + cy * nn[1] + cz * nn[2] <= 1e-6 * n2;
  }
  if (normal) *normal = nn;
  return folds;
}

void untangle_polygons(MeshData& m, const std::vector<PolygonSpan>& polygons) {
  if (polygons.empty()) return;
  std::vector<Index>& tri = m.triangles;
  std::vector<Index>* uv = m.obj_texture.corner_uv.size() == tri.size()
                               ? &m.obj_texture.corner_uv
                               : nullptr;
  // Budget: 1024 containment tests a triangle of the file, so no file can make this quadratic
  // in its size (ear_clip also stops a polygon at 8 n^2); past it the polygons keep their fans.
  // Only triangles of three distinct vertices count: finish_mesh drops the others, so the file
  // written from this mesh, read again, has the same budget and clips the same polygons.
  std::uint64_t triangles = 0;
  for (std::size_t t = 0; t + 2 < tri.size(); t += 3)
    triangles += tri[t] != tri[t + 1] && tri[t + 1] != tri[t + 2] && tri[t] != tri[t + 2];
  const std::uint64_t budget = 1024 * triangles + 1000000;
  std::uint64_t work = 0;
  std::size_t kept = 0;
  std::vector<Index> corner, corner_uv;
  std::vector<std::array<double, 2>> p2;
  std::vector<std::array<std::uint32_t, 3>> ears;
  for (const PolygonSpan& s : polygons) {
    const std::size_t n = s.n, t0 = s.first;
    // The polygon back from its fan: v0, then the second corner of each triangle, then the
    // last triangle's third.
    const auto unfan = [&](const std::vector<Index>& fan, std::vector<Index>& out) {
      out.resize(n);
      out[0] = fan[3 * t0];
      for (std::size_t i = 1; i + 1 < n; ++i) out[i] = fan[3 * (t0 + i - 1) + 1];
      out[n - 1] = fan[3 * (t0 + n - 3) + 2];
    };
    unfan(tri, corner);
    if (uv) unfan(*uv, corner_uv);
    std::array<double, 3> nn{0, 0, 0};
    if (!fan_folds(m, corner.data(), n, &nn)) continue;
    // In the plane of the two coordinates across the normal's largest part, counter-clockwise.
    const int k = std::abs(nn[0]) >= std::abs(nn[1]) && std::abs(nn[0]) >= std::abs(nn[2]) ? 0
                  : std::abs(nn[1]) >= std::abs(nn[2])                                  ? 1
                                                                                         : 2;
    const double sign = nn[std::size_t(k)] > 0 ? 1.0 : -1.0;
    const float* c[3] = {m.x.data(), m.y.data(), m.z.data()};
    p2.resize(n);
    for (std::size_t i = 0; i < n; ++i)
      p2[i] = {c[(k + 1) % 3][corner[i]], c[(k + 2) % 3][corner[i]]};
    if (n > kMaxCorners || work > budget || !simple(p2, work) || !ear_clip(p2, sign, ears, work)) {
      ++kept;
      continue;
    }
    for (std::size_t j = 0; j < ears.size(); ++j)
      for (int q = 0; q < 3; ++q) {
        tri[3 * (t0 + j) + std::size_t(q)] = corner[ears[j][std::size_t(q)]];
        if (uv) (*uv)[3 * (t0 + j) + std::size_t(q)] = corner_uv[ears[j][std::size_t(q)]];
      }
  }
  if (kept)
    m.warnings.push_back(std::to_string(kept) + " polygon(s) fold over (or flatten a triangle) "
                         "when fanned and could not be ear-clipped (edges that meet, over " +
                         std::to_string(kMaxCorners) + " corners, or past the work budget); "
                         "kept as fans");
}

}  // namespace psm::io::detail
