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

struct Plane2 {
  int a = 0, b = 1;    // the two coordinates kept (the third, along the normal's largest part,
  double sign = 1;     // dropped); sign makes the polygon's winding counter-clockwise
};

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
// corner numbers; false if some step finds no ear (a self-intersecting polygon). `work` counts
// the containment tests, against the caller's budget.
bool ear_clip(const std::vector<std::array<double, 2>>& pts, double sign,
              std::vector<std::array<std::uint32_t, 3>>& out, std::uint64_t& work) {
  const std::size_t n = pts.size();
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
    if (!clipped) return false;
  }
  out.push_back({ring[0], ring[1], ring[2]});
  return true;
}

}  // namespace

void untangle_polygons(MeshData& m, const std::vector<PolygonSpan>& polygons) {
  if (polygons.empty()) return;
  std::vector<Index>& tri = m.triangles;
  std::vector<Index>* uv = m.obj_texture.corner_uv.size() == tri.size()
                               ? &m.obj_texture.corner_uv
                               : nullptr;
  // Budget: about 64 containment tests a triangle of the file, so no file can make this
  // quadratic in its size; past it the remaining polygons keep their fans.
  const std::uint64_t budget = 64 * std::uint64_t(tri.size() / 3) + 1000000;
  std::uint64_t work = 0;
  std::size_t untangled = 0, kept = 0;
  std::vector<Index> corner, corner_uv;
  std::vector<std::array<double, 3>> p3;
  std::vector<std::array<double, 2>> p2;
  std::vector<std::array<std::uint32_t, 3>> ears;
  for (const PolygonSpan& s : polygons) {
    const std::size_t n = s.n, t0 = s.first;
    // The polygon back from its fan: v0, then the second corner of each triangle, then the
    // last triangle's third.
    corner.resize(n), corner_uv.resize(n);
    corner[0] = tri[3 * t0];
    for (std::size_t i = 1; i + 1 < n; ++i) corner[i] = tri[3 * (t0 + i - 1) + 1];
    corner[n - 1] = tri[3 * (t0 + n - 3) + 2];
    if (uv) {
      corner_uv[0] = (*uv)[3 * t0];
      for (std::size_t i = 1; i + 1 < n; ++i) corner_uv[i] = (*uv)[3 * (t0 + i - 1) + 1];
      corner_uv[n - 1] = (*uv)[3 * (t0 + n - 3) + 2];
    }
    p3.resize(n);
    std::array<double, 3> nn{0, 0, 0};  // Newell's normal
    for (std::size_t i = 0; i < n; ++i) p3[i] = {m.x[corner[i]], m.y[corner[i]], m.z[corner[i]]};
    for (std::size_t i = 0; i < n; ++i) {
      const auto &a = p3[i], &b = p3[(i + 1) % n];
      nn[0] += (a[1] - b[1]) * (a[2] + b[2]);
      nn[1] += (a[2] - b[2]) * (a[0] + b[0]);
      nn[2] += (a[0] - b[0]) * (a[1] + b[1]);
    }
    // Does the fan fold: a triangle (v0, vi, vi+1) facing against the normal?
    bool folds = false;
    for (std::size_t i = 1; i + 1 < n && !folds; ++i) {
      const auto &a = p3[0], &b = p3[i], &c = p3[i + 1];
      const double u[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]};
      const double w[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
      const double cx = u[1] * w[2] - u[2] * w[1], cy = u[2] * w[0] - u[0] * w[2],
                   cz = u[0] * w[1] - u[1] * w[0];
      folds = cx * nn[0] + cy * nn[1] + cz * nn[2] < 0;
    }
    if (!folds) continue;
    const int k = std::abs(nn[0]) >= std::abs(nn[1]) && std::abs(nn[0]) >= std::abs(nn[2]) ? 0
                  : std::abs(nn[1]) >= std::abs(nn[2])                                  ? 1
                                                                                         : 2;
    Plane2 pl;
    pl.a = (k + 1) % 3, pl.b = (k + 2) % 3, pl.sign = nn[std::size_t(k)] > 0 ? 1.0 : -1.0;
    p2.resize(n);
    for (std::size_t i = 0; i < n; ++i)
      p2[i] = {p3[i][std::size_t(pl.a)], p3[i][std::size_t(pl.b)]};
    if (n > kMaxCorners || work > budget || !simple(p2, work) ||
        !ear_clip(p2, pl.sign, ears, work)) {
      ++kept;
      continue;
    }
    for (std::size_t j = 0; j < ears.size(); ++j)
      for (int c = 0; c < 3; ++c) {
        tri[3 * (t0 + j) + std::size_t(c)] = corner[ears[j][std::size_t(c)]];
        if (uv) (*uv)[3 * (t0 + j) + std::size_t(c)] = corner_uv[ears[j][std::size_t(c)]];
      }
    ++untangled;
  }
  if (kept)
    m.warnings.push_back(std::to_string(kept) + " polygon(s) fold over when fanned and could "
                         "not be ear-clipped (edges that meet, over " +
                         std::to_string(kMaxCorners) + " corners, or past the work budget); "
                         "kept as fans");
  (void)untangled;
}

}  // namespace psm::io::detail
