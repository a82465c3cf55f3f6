// Noise level of a mesh from the median of a second normal difference (noise_level.hpp).
#include "engine/noise_level.hpp"

#include "engine/buffer.hpp"
#include "engine/detail/point_cells.hpp"
#include "engine/detail/vertex_normal.hpp"
#include "engine/smoother.hpp"  // detail::check_view
#include "engine/types.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_invoke.h>
#include <tbb/parallel_reduce.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

namespace psm {
namespace {

constexpr std::size_t kGrain = 4096;
constexpr std::size_t kPlanarSample = 1024;  // the sample's size: 1024 to 2047 vertices
constexpr std::uint64_t kPlanarSeed = 0x91a7e5;  // any fixed value
constexpr Index kExactDegree = 256;          // the calibration's hubs are above (see below)

double sq(double v) { return v * v; }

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

// The coefficients of one vertex's calibration operator (estimate_noise_sigma) on the unit noise
// of each vertex of its two-ring: a small open-addressing table keyed by vertex index, reused
// from vertex to vertex and cleared through its list of used slots. The sum of squares adds the
// coefficients in the order they were first met (the ring order), so it does not depend on the
// table's size or the thread count.
class RingCoefficients {
 public:
  // Room for this many additions (an upper bound on the distinct vertices): load at most 1/2.
  void start(std::size_t terms) {
    std::size_t cap = std::size_t(1) << shift_bits_;
    if (cap >= 2 * terms && !key_.empty()) return;
    while (cap < 2 * terms) cap *= 2, ++shift_bits_;
    key_.assign(cap, kEmpty);
    val_.resize(cap);
    used_.resize(cap);
    used_count_ = 0;
  }
  void add(Index k, double w) {
    const std::size_t mask = key_.size() - 1;
    // Fibonacci hashing: the high bits of k times 2^64 / golden ratio.
    std::size_t h = std::size_t((std::uint64_t(k) * 0x9E3779B97F4A7C15ull) >> (64 - shift_bits_));
    Index* key = key_.data();
    while (key[h] != k) {
      if (key[h] == kEmpty) {
        key[h] = k, val_[h] = w, used_[used_count_++] = h;
        return;
      }
      h = (h + 1) & mask;
    }
    val_[h] += w;
  }
  double sum_of_squares_and_clear() {
    double s = 0;
    for (std::size_t u = 0; u < used_count_; ++u) {
      const std::size_t h = used_[u];
      s += val_[h] * val_[h], key_[h] = kEmpty;
    }
    used_count_ = 0;
    return s;
  }

 private:
  static constexpr Index kEmpty = ~Index(0);  // no vertex index: indices are below num_vertices
  unsigned shift_bits_ = 6;                   // the table holds 2^shift_bits_ slots
  std::vector<Index> key_;
  std::vector<double> val_;
  std::vector<std::size_t> used_;  // the slots in use, in the order first met
  std::size_t used_count_ = 0;
};

// The median of |t| for t drawn from the equal mixture of N(0, sd_i^2): the M at which the mean
// of erf(M / (sd_i sqrt 2)) is 1/2, what the median of |t| over many draws of t_i ~ N(0, sd_i^2)
// tends to. The sd are binned by their leading bits (256 bins an octave, each bin at the mean of
// its sd: the error in M is far below 1e-4 of it), then M is found by bisection: erf of every
// vertex's sd at each of ~50 bisection steps would cost more than the rest of the estimate.
double mixture_median_abs(Span<const double> sd) {
  std::uint64_t kmin = ~std::uint64_t(0), kmax = 0;
  std::size_t zeros = 0;
  const auto key = [](double d) {
    std::uint64_t b;
    std::memcpy(&b, &d, sizeof b);
    return b >> 44;  // sign (0), exponent, 8 bits of the mantissa: monotone in d > 0
  };
  for (const double d : sd) {
    if (!(d > 0)) {
      ++zeros;
      continue;
    }
    kmin = std::min(kmin, key(d)), kmax = std::max(kmax, key(d));
  }
  if (2 * zeros >= sd.size()) return 0;  // half of the mass at 0
  std::vector<double> weight(kmax - kmin + 1, 0.0), sum(weight.size(), 0.0);
  for (const double d : sd)
    if (d > 0) weight[key(d) - kmin] += 1, sum[key(d) - kmin] += d;
  std::size_t bins = 0;
  for (std::size_t b = 0; b < weight.size(); ++b)
    if (weight[b] > 0) weight[bins] = weight[b], sum[bins] = sum[b] / weight[b], ++bins;
  const double half = 0.5 * double(sd.size()), inv_sqrt2 = 1.0 / std::sqrt(2.0);
  // F(M) = zeros + sum of weight erf(M / (sd sqrt 2)) rises from zeros (< half) at 0 to at
  // least half where M / sd_max is the median of |N(0, 1)|, 0.6745.
  double lo = 0, hi = 0.6744897501960818 * sum[bins - 1] * (1 + 1e-9);
  for (int it = 0; it < 200 && hi - lo > 1e-15 * hi; ++it) {
    const double mid = 0.5 * (lo + hi);
    double f = double(zeros);
    for (std::size_t b = 0; b < bins; ++b) f += weight[b] * std::erf(mid * inv_sqrt2 / sum[b]);
    (f < half ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

}  // namespace

double estimate_noise_sigma(const MeshView& m) {
  detail::check_view("estimate_noise_sigma", m);
  const Index n = m.num_vertices();
  if (n == 0 || m.num_faces() == 0) return 0;
  // Buffers, not zero-filled vectors: every entry read below is written first (r only where ok,
  // s and sd where has2), and a cold zero fill of ~100 MB at 1M vertices cost as much as the
  // arithmetic.
  // hub_q: written and read only at vertices of more than kExactDegree neighbours.
  Buffer<double> nrm(3 * std::size_t(n)), r(n), s(n), sd(n), hub_q(n);
  Buffer<std::uint8_t> ok(n), has2(n);
  const auto finite = [&](Index i) {
    return std::isfinite(m.x[i]) && std::isfinite(m.y[i]) && std::isfinite(m.z[i]);
  };
  // Unit normals (zero where there is none) and which vertices qualify.
  for_vertices(n, [&](Index i) {
    double* v = &nrm[3 * std::size_t(i)];
    const bool has = finite(i) && detail::unit_vertex_normal(m, i, v);
    if (!has) v[0] = v[1] = v[2] = 0;
    const bool interior = !(m.vertex_flags[i] & (kBoundary | kNonManifold | kIsolated));
    bool ring_ok = m.vv_offsets[i + 1] > m.vv_offsets[i];
    for (Index k = m.vv_offsets[i]; ring_ok && k < m.vv_offsets[i + 1]; ++k)
      ring_ok = finite(m.vv[k]);
    ok[i] = has && interior && ring_ok;
  });
  const auto degree = [&](Index a) { return m.vv_offsets[a + 1] - m.vv_offsets[a]; };
  const auto dot = [&](Index a, Index b) {
    const double *p = &nrm[3 * std::size_t(a)], *q = &nrm[3 * std::size_t(b)];
    return p[0] * q[0] + p[1] * q[1] + p[2] * q[2];
  };
  // First differences of the mesh along the normals; at a hub (below) also q, the squares of
  // its ring's calibration coefficients, sum of (n_i . n_k)^2 / deg^2.
  for_vertices(n, [&](Index i) {
    if (!ok[i]) return;
    const double* ni = &nrm[3 * std::size_t(i)];
    double sx = 0, sy = 0, sz = 0;  // offsets, not positions: no digits lost to the origin
    for (Index k = m.vv_offsets[i]; k < m.vv_offsets[i + 1]; ++k) {
      const Index j = m.vv[k];
      sx += double(m.x[j]) - m.x[i], sy += double(m.y[j]) - m.y[i], sz += double(m.z[j]) - m.z[i];
    }
    const double inv = 1.0 / double(degree(i));
    r[i] = -(ni[0] * sx + ni[1] * sy + ni[2] * sz) * inv;
    if (degree(i) <= kExactDegree) return;
    double q = 0;
    for (Index k = m.vv_offsets[i]; k < m.vv_offsets[i + 1]; ++k) q += sq(dot(i, m.vv[k]));
    hub_q[i] = q * inv * inv;
  });
  // Second differences over the qualifying ring neighbours, and the standard deviation the same
  // operator gives unit Gaussian noise along the normals (xi_k independent N(0, 1)):
  // t_i = c_i - mean over the qualifying ring of c_j, c_a = xi_a - mean over the ring of a of
  // (n_a . n_k) xi_k; its variance is the sum of the squares of its coefficients on the xi_k of
  // the two-ring. Computed, not sampled: the estimate has no random part.
  // A neighbour j of more than kExactDegree ring vertices (a hub) adds the squares of its ring's
  // coefficients, q_j / cnt^2, without their overlap with the other terms (at most a few of its
  // ring; under 1% of the variance at that degree): each of a hub's D neighbours would otherwise
  // walk its D ring vertices, D^2 in all (a fan of 20,000 triangles took 2.5 s).
  const auto second_differences = [&](const tbb::blocked_range<Index>& rg) {
    RingCoefficients co;
    // Adds w c_a: w on xi_a, -w (n_a . n_k) / deg(a) on each ring neighbour xi_k.
    const auto add_c = [&](Index a, double w) {
      co.add(a, w);
      const double wd = w / double(degree(a));
      for (Index k = m.vv_offsets[a]; k < m.vv_offsets[a + 1]; ++k)
        co.add(m.vv[k], -wd * dot(a, m.vv[k]));
    };
    for (Index i = rg.begin(); i < rg.end(); ++i) {
      has2[i] = 0;
      if (!ok[i]) continue;
      double a = 0;
      Index cnt = 0;
      std::size_t terms = 1 + std::size_t(degree(i));
      for (Index k = m.vv_offsets[i]; k < m.vv_offsets[i + 1]; ++k) {
        const Index j = m.vv[k];
        if (!ok[j]) continue;
        a += r[j], ++cnt, terms += 1 + (degree(j) > kExactDegree ? 0 : std::size_t(degree(j)));
      }
      if (cnt == 0) continue;
      s[i] = r[i] - a / double(cnt);
      co.start(terms);
      add_c(i, 1.0);
      const double w = -1.0 / double(cnt);
      double hubs = 0;  // the hubs' ring terms, added apart
      for (Index k = m.vv_offsets[i]; k < m.vv_offsets[i + 1]; ++k) {
        const Index j = m.vv[k];
        if (!ok[j]) continue;
        if (degree(j) <= kExactDegree) {
          add_c(j, w);
        } else {
          co.add(j, w);
          hubs += w * w * hub_q[j];
        }
      }
      sd[i] = std::sqrt(co.sum_of_squares_and_clear() + hubs);
      has2[i] = 1;
    }
  };
  tbb::parallel_for(tbb::blocked_range<Index>(0, n, kGrain), second_differences);
  // Compacted in place (write index <= read index; has2 is kept for the sample below).
  std::size_t cnt = 0;
  for (Index i = 0; i < n; ++i)
    if (has2[i]) s[cnt] = s[i], sd[cnt] = sd[i], ++cnt;
  if (cnt == 0) return 0;
  // Nearly every vertex exactly piecewise planar (exactly_piecewise_planar; over 90% of them): a
  // clean tessellation of planes, such as a CAD export where nearly every vertex is on a crease
  // or a corner and the medians would read those as noise: 0. Judged on a sample of the entering
  // vertices, those whose cell (point_cells.hpp) hashes to 0 modulo k = cnt / kPlanarSample (at
  // least 1: about 1024 to 2047 of them), as the test over every vertex costs as much as the
  // rest of the estimate (BM_NoiseSigma at 1M, 2 threads: 91 -> 205 ms); by cell, so that the
  // sample follows the geometry, not the numbering (every k-th in index order made half of 30
  // shuffled copies of a grid near the 90% rule read 0, the others their noise). Measured
  // fractions: 97.5% (a bipyramid) to 100% (cubes, a capped cylinder) on the clean shapes of the
  // tests, 0-3% on them with noise 0.05 e, 83% and 84% on clean block and fandisk (estimated as
  // before: their curved parts and single-face corners read as a little noise), 0.1% on noisy
  // igea at 0.3 e, 1.5% on the 1M scan-scale input (those with the sample in index order). Above
  // 90% by chance: a mesh whose noise is within a few float spacings of its coordinates (far
  // from the origin), or a heightfield quantised to terraces; its estimate is then 0 and the
  // default smooth leaves it as it is.
  const std::uint64_t stride = std::max<std::size_t>(1, cnt / kPlanarSample);
  const detail::PointCells cells(m);
  using Counts = std::array<std::size_t, 2>;  // sampled, exactly piecewise planar
  const Counts c = tbb::parallel_reduce(
      tbb::blocked_range<Index>(0, n, kGrain), Counts{0, 0},
      [&](const tbb::blocked_range<Index>& range, Counts acc) {
        for (Index i = range.begin(); i != range.end(); ++i)
          if (has2[i] && cells.word(kPlanarSeed, m.x[i], m.y[i], m.z[i]) % stride == 0)
            ++acc[0], acc[1] += exactly_piecewise_planar(m, i);
        return acc;
      },
      [](Counts a, const Counts& b) { return Counts{a[0] + b[0], a[1] + b[1]}; });  // integers
  if (10 * c[1] > 9 * c[0]) return 0;
  // The two medians are independent.
  double num = 0, den = 0;
  tbb::parallel_invoke([&] { num = median_abs(Span<double>(s.data(), cnt)); },
                       [&] { den = mixture_median_abs(Span<const double>(sd.data(), cnt)); });
  if (!(den > 0)) return 0;
  const double sigma = num / den;
  return std::isfinite(sigma) ? sigma : 0;
}

}  // namespace psm
