// Bilateral mesh denoising.
//
// Based on: S. Fleishman, I. Drori, D. Cohen-Or, "Bilateral mesh denoising", SIGGRAPH 2003
// (ACM TOG 22(3)), section 3 and the DenoisePoint algorithm of its Fig. 4: a vertex moves along
// its normal by the bilateral mean of its neighbours' heights above the tangent plane, with a
// closeness Gaussian W_c(t) (sigma_c) and a similarity Gaussian W_s(h) (sigma_s); neighbours are
// the vertices within rho = 2 sigma_c. Parameter choices as fixed by SPEC 4: sigma_c is the
// shortest ring edge, sigma_s the standard deviation of the heights in the neighbourhood (the
// paper sets sigma_c interactively and derives sigma_s from the offsets of a user-picked smooth
// region; per-vertex choices keep the baseline free of user input).
//
// Jacobi: both passes (vertex normals, then the update) read the positions of iteration k only.
// The neighbourhood is found by a breadth-first search from p over the sorted CSR rings that
// expands only through vertices inside the ball, so it is the part of the ball connected to p
// through the mesh (across a thin wall the other side is not a neighbour, as with a geodesic
// neighbourhood); its order is fixed by the rings, so the sums are too. Arithmetic in double.
#include "engine/bilateral.hpp"

#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>
#include <tbb/partitioner.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

namespace psm {
namespace {

constexpr Index kGrain = 1024;  // vertices per task (each does a small BFS: heavier than a ring)

// Per-thread scratch of the neighbourhood search: visit marks by epoch (a vertex is marked for
// the current search iff mark[v] == epoch, so nothing is cleared between searches), the BFS
// queue, and each neighbour's t^2 and h.
struct Scratch {
  std::vector<Index> mark;
  Index epoch = 0;
  std::vector<Index> queue;
  std::vector<double> t2, h;

  void begin_search(Index nv) {
    if (mark.size() != nv) mark.assign(nv, 0), epoch = 0;
    if (++epoch == 0) {  // wrapped: stale marks could collide, start over
      std::fill(mark.begin(), mark.end(), 0);
      epoch = 1;
    }
    queue.clear(), t2.clear(), h.clear();
  }
};

// Unit area-weighted normals (sum over incident faces of (b - a) x (c - a), sorted order) of the
// movable vertices of [b, e) at positions x, y, z; 0 where the sum is 0 or not finite.
void normals_range(const MeshView& m, const std::uint8_t* keep, const Real* x, const Real* y,
                   const Real* z, Real* nx, Real* ny, Real* nz, Index b, Index e) {
  const Index* tri = m.triangles.data();
  for (Index i = b; i < e; ++i) {
    double sx = 0, sy = 0, sz = 0;
    if (!keep[i])
      for (Index p = m.vf_offsets[i]; p < m.vf_offsets[i + 1]; ++p) {
        const Index* t = tri + 3 * (m.vf[p] / 3);
        const double ux = double(x[t[1]]) - x[t[0]], uy = double(y[t[1]]) - y[t[0]],
                     uz = double(z[t[1]]) - z[t[0]];
        const double vx = double(x[t[2]]) - x[t[0]], vy = double(y[t[2]]) - y[t[0]],
                     vz = double(z[t[2]]) - z[t[0]];
        sx += uy * vz - uz * vy;
        sy += uz * vx - ux * vz;
        sz += ux * vy - uy * vx;
      }
    const double len = std::sqrt(sx * sx + sy * sy + sz * sz);
    const bool ok = len > 0 && std::isfinite(len);
    nx[i] = ok ? Real(sx / len) : Real(0);
    ny[i] = ok ? Real(sy / len) : Real(0);
    nz[i] = ok ? Real(sz / len) : Real(0);
  }
}

struct Consts {
  std::optional<double> sigma_c;  // absolute, when fixed for all vertices
  std::optional<double> sigma_s;
  double radius_factor = 2;
};

// The update of one movable vertex i; false (and o untouched) when it is undefined.
bool denoise_vertex(const MeshView& m, const Consts& c, const Real* x, const Real* y, const Real* z,
                    const Real* nx, const Real* ny, const Real* nz, Index i, Scratch& s,
                    double o[3]) {
  const double n[3] = {nx[i], ny[i], nz[i]};
  if (n[0] == 0 && n[1] == 0 && n[2] == 0) return false;
  const double px = x[i], py = y[i], pz = z[i];
  const Index* off = m.vv_offsets.data();
  const Index* vv = m.vv.data();
  double sigma_c = 0;
  if (c.sigma_c) {
    sigma_c = *c.sigma_c;
  } else {  // SPEC 4: the shortest (nonzero) edge of the ring
    double best = std::numeric_limits<double>::infinity();
    for (Index k = off[i]; k < off[i + 1]; ++k) {
      const Index j = vv[k];
      const double dx = x[j] - px, dy = y[j] - py, dz = z[j] - pz;
      const double l2 = dx * dx + dy * dy + dz * dz;
      if (l2 > 0 && l2 < best) best = l2;
    }
    if (!std::isfinite(best)) return false;
    sigma_c = std::sqrt(best);
  }
  const double rho = c.radius_factor * sigma_c;
  const double rho2 = rho * rho;

  s.begin_search(m.num_vertices());
  s.mark[i] = s.epoch;
  s.queue.push_back(i);
  for (std::size_t head = 0; head < s.queue.size(); ++head) {
    const Index u = s.queue[head];
    for (Index k = off[u]; k < off[u + 1]; ++k) {
      const Index j = vv[k];
      if (s.mark[j] == s.epoch) continue;
      s.mark[j] = s.epoch;  // tested once, inside or not
      const double dx = x[j] - px, dy = y[j] - py, dz = z[j] - pz;
      const double d2 = dx * dx + dy * dy + dz * dz;
      if (!(d2 < rho2)) continue;
      s.queue.push_back(j);
      s.t2.push_back(d2);
      s.h.push_back(dx * n[0] + dy * n[1] + dz * n[2]);
    }
  }
  const std::size_t k = s.h.size();
  if (k == 0) return false;

  double sigma_s = 0;
  if (c.sigma_s) {
    sigma_s = *c.sigma_s;
  } else {  // SPEC 4: standard deviation of the offsets over the neighbourhood
    double mean = 0;
    for (double h : s.h) mean += h;
    mean /= double(k);
    double var = 0;
    for (double h : s.h) var += (h - mean) * (h - mean);
    sigma_s = std::sqrt(var / double(k));
  }
  // Exponents E = t^2 / 2 sigma_c^2 + h^2 / 2 sigma_s^2, shifted by their minimum so the largest
  // weight is 1: the ratio is unchanged and cannot become 0/0. sigma_s = 0 (all h equal): the
  // range weight's limit is the same for every neighbour, so it drops out.
  const double ic = 1.0 / (2 * sigma_c * sigma_c);
  double is = sigma_s > 0 ? 1.0 / (2 * sigma_s * sigma_s) : 0.0;
  if (!std::isfinite(is)) is = 0.0;
  double emin = std::numeric_limits<double>::infinity();
  for (std::size_t q = 0; q < k; ++q) {
    s.t2[q] = s.t2[q] * ic + s.h[q] * s.h[q] * is;  // t2 now holds the exponent
    emin = std::min(emin, s.t2[q]);
  }
  if (!std::isfinite(emin)) return false;
  double sw = 0, swh = 0;
  for (std::size_t q = 0; q < k; ++q) {
    const double w = std::exp(emin - s.t2[q]);
    sw += w;
    swh += w * s.h[q];
  }
  const double d = swh / sw;  // sw >= 1 (the minimum's weight)
  o[0] = px + d * n[0];
  o[1] = py + d * n[1];
  o[2] = pz + d * n[2];
  return true;  // finiteness is checked by the caller, after rounding to Real
}

}  // namespace

BaselineStats bilateral_smooth(const MeshView& mesh, const BilateralParams& params,
                               Span<Real> out_x, Span<Real> out_y, Span<Real> out_z) {
  using clock = std::chrono::steady_clock;
  const auto t0 = clock::now();
  const char* who = "bilateral_smooth";
  if (params.sigma_c_rel)
    detail::check_range(who, "sigma_c_rel", *params.sigma_c_rel, 0, 8, true, false);
  if (params.sigma_s_rel) detail::check_positive(who, "sigma_s_rel", *params.sigma_s_rel);
  detail::check_range(who, "radius_factor", params.radius_factor, 0, 16, true, false);
  detail::check_common(who, mesh, params.iterations, params);
  detail::check_outputs(who, mesh, out_x, out_y, out_z);

  BaselineStats st;
  const std::vector<std::uint8_t> keep_v = detail::keep_mask(mesh, params, st.fixed_vertices);
  const std::uint8_t* keep = keep_v.data();
  st.mean_edge = mean_edge_length(mesh);
  Consts c;
  c.radius_factor = params.radius_factor;
  // Relative sigmas need a length; with e == 0 (no edges, or all coincident) nothing can move
  // anyway, and the per-vertex rule then finds no nonzero edge either.
  if (params.sigma_c_rel) c.sigma_c = *params.sigma_c_rel * st.mean_edge;
  if (params.sigma_s_rel) c.sigma_s = *params.sigma_s_rel * st.mean_edge;
  const bool frozen = (c.sigma_c && !(*c.sigma_c > 0)) || (c.sigma_s && !(*c.sigma_s > 0));

  const Index nv = mesh.num_vertices();
  Buffer<Real> normals(params.iterations > 0 ? 3 * std::size_t(nv) : 0);
  const std::size_t n3 = normals.empty() ? 0 : nv;
  Real* nx = normals.data();
  Real *ny = nx + n3, *nz = ny + n3;
  tbb::enumerable_thread_specific<Scratch> scratch;
  tbb::affinity_partitioner ap_n, ap_u;
  detail::run_jacobi(
      mesh, params.iterations, params, out_x, out_y, out_z,
      [&](int, const Real* x, const Real* y, const Real* z, Real* ox, Real* oy, Real* oz) {
        tbb::parallel_for(
            tbb::blocked_range<Index>(0, nv, kGrain),
            [&](const tbb::blocked_range<Index>& r) {
              normals_range(mesh, keep, x, y, z, nx, ny, nz, r.begin(), r.end());
            },
            ap_n);
        return tbb::parallel_reduce(
            tbb::blocked_range<Index>(0, nv, kGrain), std::uint64_t(0),
            [&](const tbb::blocked_range<Index>& range, std::uint64_t bad) {
              Scratch& s = scratch.local();
              for (Index i = range.begin(); i < range.end(); ++i) {
                double o[3] = {0, 0, 0};
                Real r[3] = {x[i], y[i], z[i]};
                if (!keep[i]) {
                  bool moved = !frozen && denoise_vertex(mesh, c, x, y, z, nx, ny, nz, i, s, o);
                  const Real q[3] = {Real(o[0]), Real(o[1]), Real(o[2])};
                  moved =
                      moved && std::isfinite(q[0]) && std::isfinite(q[1]) && std::isfinite(q[2]);
                  if (moved)
                    r[0] = q[0], r[1] = q[1], r[2] = q[2];
                  else
                    ++bad;
                }
                ox[i] = r[0];
                oy[i] = r[1];
                oz[i] = r[2];
              }
              return bad;
            },
            [](std::uint64_t a, std::uint64_t b) { return a + b; }, ap_u);
      },
      t0, st);
  return st;
}

}  // namespace psm
