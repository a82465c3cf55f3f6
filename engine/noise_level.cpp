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
  // Compacted in place (write index <= read index); the two medians are independent.
  std::size_t cnt = 0;
  for (Index i = 0; i < n; ++i)
    if (has2[i]) s[cnt] = s[i], t[cnt] = t[i], ++cnt;
  double num = 0, den = 0;
  tbb::parallel_invoke([&] { num = median_abs(Span<double>(s.data(), cnt)); },
                       [&] { den = median_abs(Span<double>(t.data(), cnt)); });
  if (!(den > 0)) return 0;
  const double sigma = num / den;
  return std::isfinite(sigma) ? sigma : 0;
}

}  // namespace psm
