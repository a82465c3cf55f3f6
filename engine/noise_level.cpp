// Noise level of a mesh from the median of a second normal difference (noise_level.hpp).
#include "engine/noise_level.hpp"

#include "engine/buffer.hpp"
#include "engine/detail/random.hpp"
#include "engine/detail/vertex_normal.hpp"
#include "engine/smoother.hpp"  // detail::check_view
#include "engine/types.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_invoke.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <string>

namespace psm {
namespace {

constexpr std::size_t kGrain = 4096;
constexpr std::uint64_t kCalibrationSeed = 0x5eed0f5167a;  // any fixed value
constexpr std::size_t kPlanarSample = 1024;  // the sample's size: 1024 to 2047 vertices

template <class F>
void for_vertices(Index n, F&& f) {
  tbb::parallel_for(tbb::blocked_range<Index>(0, n, kGrain), [&](const tbb::blocked_range<Index>& r) {
    for (Index i = r.begin(); i < r.end(); ++i) f(i);
  });
}

// Lower median of |v| (a sample value); reorders v. The order statistic does not depend on the
// order of v, so any filling order gives the same value.
double median_abs(Span<double> v) {
  if (v.empty()) return 0;
  for (double& a : v) a = std::abs(a);
  const auto mid = v.begin() + std::ptrdiff_t((v.size() - 1) / 2);
  std::nth_element(v.begin(), mid, v.end());
  return *mid;
}

// Whether two faces around vertex i lie in one plane, to the rounding of the coordinates: a flat,
// crease or corner vertex of a clean piecewise-planar tessellation (a CAD export, where every
// vertex may lie on a crease), or, on a noisy or quantised mesh, a chance near-coplanar pair. A
// face is in the plane of an earlier one (through v_i, normal n = a x b of that face's edges a, b
// from v_i) when its two other vertices are within the plane's rounding bound
// 4 u (1 + |d| (|a| + |b|) / |n|) for a point at offset d, u the float spacing of the largest
// coordinate of the star (the positions are stored as float, so a vertex of an exact plane lies
// off it by up to half a unit in each coordinate, and the representative face's normal tilts by
// that over its edges). Zero-area faces are passed over.
bool exactly_piecewise_planar(const MeshView& m, Index i) {
  const Index q0 = m.vf_offsets[i], q1 = m.vf_offsets[i + 1];
  constexpr int kPlanes = 8;  // this many distinct planes and no pair: curved (a cost cap)
  struct Plane {
    double n[3], len, reach;  // normal (not unit), |n|, (|a| + |b|) / |n|
  };
  Plane planes[kPlanes];
  int np = 0;
  const double p[3] = {m.x[i], m.y[i], m.z[i]};
  double big = std::max({std::abs(p[0]), std::abs(p[1]), std::abs(p[2])});
  for (Index q = q0; q < q1; ++q) {
    const Index f = m.vf[q] / 3;
    for (int k = 0; k < 3; ++k) {
      const Index v = m.triangles[3 * std::size_t(f) + k];
      big = std::max({big, std::abs(double(m.x[v])), std::abs(double(m.y[v])),
                      std::abs(double(m.z[v]))});
    }
  }
  const double u = big * 0x1p-23;  // float spacing at the largest coordinate (or above)
  for (Index q = q0; q < q1; ++q) {
    const Index c = m.vf[q], f = c / 3, k = c - 3 * f;
    const Index va = m.triangles[3 * std::size_t(f) + (k + 1) % 3];
    const Index vb = m.triangles[3 * std::size_t(f) + (k + 2) % 3];
    const double a[3] = {m.x[va] - p[0], m.y[va] - p[1], m.z[va] - p[2]};
    const double b[3] = {m.x[vb] - p[0], m.y[vb] - p[1], m.z[vb] - p[2]};
    const double n[3] = {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                         a[0] * b[1] - a[1] * b[0]};
    const double len = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
    if (!(len > 0) || !std::isfinite(len)) continue;  // a zero-area face: no plane to read
    const double la = std::sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]);
    const double lb = std::sqrt(b[0] * b[0] + b[1] * b[1] + b[2] * b[2]);
    for (int t = 0; t < np; ++t) {
      const Plane& pl = planes[t];
      const auto off = [&](const double (&d)[3], double ld) {
        const double dist = std::abs(pl.n[0] * d[0] + pl.n[1] * d[1] + pl.n[2] * d[2]) / pl.len;
        return dist <= 4 * u * (1 + ld * pl.reach);
      };
      const bool same_side = pl.n[0] * n[0] + pl.n[1] * n[1] + pl.n[2] * n[2] > 0;
      if (same_side && off(a, la) && off(b, lb)) return true;
    }
    if (np == kPlanes) return false;
    planes[np++] = Plane{{n[0], n[1], n[2]}, len, (la + lb) / len};
  }
  return false;
}

}  // namespace

double estimate_noise_sigma(const MeshView& m) {
  detail::check_view("estimate_noise_sigma", m);
  const Index n = m.num_vertices();
  if (n == 0 || m.num_faces() == 0) return 0;
  // Buffers, not zero-filled vectors: every entry read below is written first (r and c only
  // where ok, s and t where has2), and a cold zero fill of ~100 MB at 1M vertices cost as much
  // as the arithmetic.
  Buffer<double> nrm(3 * std::size_t(n)), xi(n), r(n), c(n), s(n), t(n);
  Buffer<std::uint8_t> ok(n), has2(n);
  const auto finite = [&](Index i) {
    return std::isfinite(m.x[i]) && std::isfinite(m.y[i]) && std::isfinite(m.z[i]);
  };
  // Unit normals (zero where there is none), which vertices qualify, and unit Gaussian noise.
  const detail::VertexRandom rng(kCalibrationSeed);
  for_vertices(n, [&](Index i) {
    double* v = &nrm[3 * std::size_t(i)];
    const bool has = finite(i) && detail::unit_vertex_normal(m, i, v);
    if (!has) v[0] = v[1] = v[2] = 0;
    const bool interior = !(m.vertex_flags[i] & (kBoundary | kNonManifold | kIsolated));
    bool ring_ok = m.vv_offsets[i + 1] > m.vv_offsets[i];
    for (Index k = m.vv_offsets[i]; ring_ok && k < m.vv_offsets[i + 1]; ++k)
      ring_ok = finite(m.vv[k]);
    ok[i] = has && interior && ring_ok;
    double g0, g1;
    detail::gaussian_pair(rng.word(i, 0), rng.word(i, 1), g0, g1);
    xi[i] = g0;
  });
  // First differences: of the mesh (r) and of the noise along the normals (c).
  for_vertices(n, [&](Index i) {
    if (!ok[i]) return;
    const double* ni = &nrm[3 * std::size_t(i)];
    double sx = 0, sy = 0, sz = 0, sc = 0;  // offsets, not positions: no digits lost to the origin
    for (Index k = m.vv_offsets[i]; k < m.vv_offsets[i + 1]; ++k) {
      const Index j = m.vv[k];
      sx += double(m.x[j]) - m.x[i], sy += double(m.y[j]) - m.y[i], sz += double(m.z[j]) - m.z[i];
      const double* nj = &nrm[3 * std::size_t(j)];
      sc += xi[j] * (ni[0] * nj[0] + ni[1] * nj[1] + ni[2] * nj[2]);
    }
    const double inv = 1.0 / double(m.vv_offsets[i + 1] - m.vv_offsets[i]);
    r[i] = -(ni[0] * sx + ni[1] * sy + ni[2] * sz) * inv;
    c[i] = xi[i] - sc * inv;
  });
  // Second differences over the qualifying ring neighbours.
  for_vertices(n, [&](Index i) {
    has2[i] = 0;
    if (!ok[i]) return;
    double a = 0, b = 0;
    Index cnt = 0;
    for (Index k = m.vv_offsets[i]; k < m.vv_offsets[i + 1]; ++k) {
      const Index j = m.vv[k];
      if (!ok[j]) continue;
      a += r[j], b += c[j], ++cnt;
    }
    if (cnt == 0) return;
    s[i] = r[i] - a / double(cnt), t[i] = c[i] - b / double(cnt), has2[i] = 1;
  });
  // Compacted in place (write index <= read index; has2 is kept for the sample below).
  std::size_t cnt = 0;
  for (Index i = 0; i < n; ++i)
    if (has2[i]) s[cnt] = s[i], t[cnt] = t[i], ++cnt;
  if (cnt == 0) return 0;
  // Nearly every vertex exactly piecewise planar (exactly_piecewise_planar; over 90% of them): a
  // clean tessellation of planes, such as a CAD export where nearly every vertex is on a crease
  // or a corner and the medians would read those as noise: 0. Judged on every k-th entering
  // vertex in index order (k = cnt / kPlanarSample, at least 1: 1024 to 2047 of them), as
  // the test over every vertex costs as much as the rest of the estimate (BM_NoiseSigma at 1M,
  // 2 threads: 91 -> 205 ms). Measured fractions: 97.5% (a bipyramid) to 100% (cubes, a capped
  // cylinder) on the clean shapes of the tests, 0-3% on them with noise 0.05 e, 83% and 84% on
  // clean block and fandisk (estimated as before: their curved parts and single-face
  // corners read as a little noise), 0.1% on noisy igea at 0.3 e, 1.5% on the 1M scan-scale
  // input. Above 90% by chance: a mesh whose noise is within a few float spacings of its
  // coordinates (far from the origin), or a heightfield quantised to terraces; its estimate is
  // then 0 and the default smooth leaves it as it is.
  const std::size_t stride = std::max<std::size_t>(1, cnt / kPlanarSample);
  std::size_t sampled = 0, exact = 0, skip = 0;
  for (Index i = 0; i < n; ++i)
    if (has2[i] && skip-- == 0)
      skip = stride - 1, ++sampled, exact += exactly_piecewise_planar(m, i);
  if (10 * exact > 9 * sampled) return 0;
  // The two medians are independent.
  double num = 0, den = 0;
  tbb::parallel_invoke([&] { num = median_abs(Span<double>(s.data(), cnt)); },
                       [&] { den = median_abs(Span<double>(t.data(), cnt)); });
  if (!(den > 0)) return 0;
  const double sigma = num / den;
  return std::isfinite(sigma) ? sigma : 0;
}

}  // namespace psm
