// Umbrella-operator smoothers.
//
// Based on:
//  - The uniform ("umbrella") Laplacian: L(v_i) = mean of the ring - v_i, v_i += lambda L(v_i)
//    (e.g. G. Taubin, "A signal processing approach to fair surface design", SIGGRAPH 1995,
//    section 4, with uniform weights w_ij = 1 / |ring(i)|).
//  - Taubin 1995, the lambda/mu filter: alternate a shrinking step lambda > 0 and an inflating
//    step mu < -lambda; the transfer function (1 - lambda k)(1 - mu k) passes frequencies below
//    k_PB = 1/lambda + 1/mu and damps the rest (eq. 8 of the paper).
//  - J. Vollmer, R. Mencl, H. Mueller, "Improved Laplacian smoothing of noisy surface meshes",
//    Eurographics 1999: the HC algorithm (the paper's Fig. 3), as written in SPEC 4.
//
// Jacobi throughout (the papers' loops are written that way too): each pass reads one position
// buffer and writes another. Sums run over the sorted CSR ring in order, in float on the
// differences q_j - q_i (small next to the coordinates, so little cancellation), with no FMA
// contraction (engine-wide -ffp-contract=off): the result is the same for every chunking.
//
// Speed: the update is a gather over the ring; it is bound by memory traffic (about 50 bytes per
// vertex per pass on a 6-regular mesh), not arithmetic. Loops take raw pointers once, carry no
// calls, and keep the kept/moved choice as a select, so they compile to straight gathers.
#include "engine/laplacian.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_reduce.h>
#include <tbb/partitioner.h>

#include <chrono>
#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

namespace psm {
namespace {

// Vertices per task: amortises scheduling; 1M vertices give ~250 chunks for the partitioner.
constexpr Index kGrain = 4096;

inline bool finite3(Real a, Real b, Real c) {
  return std::isfinite(a) && std::isfinite(b) && std::isfinite(c);
}

// Sum over [0, n) of f(begin, end), in TBB chunks (integer: exact in any order).
template <class F>
std::uint64_t parallel_count(Index n, tbb::affinity_partitioner& ap, F&& f) {
  return tbb::parallel_reduce(
      tbb::blocked_range<Index>(0, n, kGrain), std::uint64_t(0),
      [&](const tbb::blocked_range<Index>& r, std::uint64_t acc) {
        return acc + f(r.begin(), r.end());
      },
      [](std::uint64_t a, std::uint64_t b) { return a + b; }, ap);
}

struct Ring {
  const Index* off;  // #V+1
  const Index* vv;   // #E2
};

// o_i = q_i + step * L(q_i) for the vertices of [b, e); kept vertices copied. Returns the number
// of movable vertices whose result was not finite (they are copied too).
std::uint64_t umbrella_range(Ring g, const std::uint8_t* keep, Real step, const Real* x,
                             const Real* y, const Real* z, Real* ox, Real* oy, Real* oz, Index b,
                             Index e) {
  std::uint64_t bad = 0;
  for (Index i = b; i < e; ++i) {
    const Index s0 = g.off[i], s1 = g.off[i + 1];
    const Real xi = x[i], yi = y[i], zi = z[i];
    Real sx = 0, sy = 0, sz = 0;
    for (Index s = s0; s < s1; ++s) {
      const Index j = g.vv[s];
      sx += x[j] - xi;
      sy += y[j] - yi;
      sz += z[j] - zi;
    }
    Real rx = xi, ry = yi, rz = zi;
    if (!keep[i]) {  // a kept vertex includes every isolated one, so s1 > s0 here
      const Real f = step / static_cast<Real>(s1 - s0);
      const Real nx = xi + f * sx, ny = yi + f * sy, nz = zi + f * sz;
      if (finite3(nx, ny, nz))
        rx = nx, ry = ny, rz = nz;
      else
        ++bad;
    }
    ox[i] = rx;
    oy[i] = ry;
    oz[i] = rz;
  }
  return bad;
}

// HC pass 1: p = mean of the ring of q, b = p - (alpha o + (1 - alpha) q). Kept: p = q, b = 0.
void hc_average_range(Ring g, const std::uint8_t* keep, Real alpha, const Real* ox0,
                      const Real* oy0, const Real* oz0, const Real* x, const Real* y, const Real* z,
                      Real* px, Real* py, Real* pz, Real* bx, Real* by, Real* bz, Index b,
                      Index e) {
  for (Index i = b; i < e; ++i) {
    const Index s0 = g.off[i], s1 = g.off[i + 1];
    const Real xi = x[i], yi = y[i], zi = z[i];
    Real sx = 0, sy = 0, sz = 0;
    for (Index s = s0; s < s1; ++s) {
      const Index j = g.vv[s];
      sx += x[j] - xi;
      sy += y[j] - yi;
      sz += z[j] - zi;
    }
    if (keep[i]) {
      px[i] = xi, py[i] = yi, pz[i] = zi;
      bx[i] = 0, by[i] = 0, bz[i] = 0;
      continue;
    }
    const Real f = Real(1) / static_cast<Real>(s1 - s0);
    const Real dx = f * sx, dy = f * sy, dz = f * sz;  // p - q
    px[i] = xi + dx, py[i] = yi + dy, pz[i] = zi + dz;
    // b = p - (alpha o + (1 - alpha) q) = (p - q) - alpha (o - q): differences, not coordinates.
    bx[i] = dx - alpha * (ox0[i] - xi);
    by[i] = dy - alpha * (oy0[i] - yi);
    bz[i] = dz - alpha * (oz0[i] - zi);
  }
}

// HC pass 2: q' = p - (beta b_i + (1 - beta) mean_j b_j). Kept (and non-finite): q' = q.
std::uint64_t hc_correct_range(Ring g, const std::uint8_t* keep, Real beta, const Real* x,
                               const Real* y, const Real* z, const Real* px, const Real* py,
                               const Real* pz, const Real* bx, const Real* by, const Real* bz,
                               Real* ox, Real* oy, Real* oz, Index b, Index e) {
  std::uint64_t bad = 0;
  for (Index i = b; i < e; ++i) {
    const Index s0 = g.off[i], s1 = g.off[i + 1];
    Real sx = 0, sy = 0, sz = 0;
    for (Index s = s0; s < s1; ++s) {
      const Index j = g.vv[s];
      sx += bx[j];
      sy += by[j];
      sz += bz[j];
    }
    Real rx = x[i], ry = y[i], rz = z[i];
    if (!keep[i]) {
      const Real f = (Real(1) - beta) / static_cast<Real>(s1 - s0);
      const Real nx = px[i] - (beta * bx[i] + f * sx);
      const Real ny = py[i] - (beta * by[i] + f * sy);
      const Real nz = pz[i] - (beta * bz[i] + f * sz);
      if (finite3(nx, ny, nz))
        rx = nx, ry = ny, rz = nz;
      else
        ++bad;
    }
    ox[i] = rx;
    oy[i] = ry;
    oz[i] = rz;
  }
  return bad;
}

using Clock = std::chrono::steady_clock;

// What every umbrella smoother does first: all checks (before any work), then the keep mask.
struct Setup {
  std::vector<std::uint8_t> keep;
  BaselineStats stats;
};

Setup setup(const char* who, const MeshView& mesh, int iterations, const SmootherControl& c,
            Span<Real> ox, Span<Real> oy, Span<Real> oz) {
  detail::check_common(who, mesh, iterations, c);
  detail::check_outputs(who, mesh, ox, oy, oz);
  Setup s;
  s.keep = detail::keep_mask(mesh, c, s.stats.fixed_vertices);
  return s;
}

}  // namespace

BaselineStats laplacian_smooth(const MeshView& mesh, const LaplacianParams& params,
                               Span<Real> out_x, Span<Real> out_y, Span<Real> out_z) {
  const auto t0 = Clock::now();
  const char* who = "laplacian_smooth";
  detail::check_range(who, "lambda", params.lambda, 0, 1, true, false);
  Setup s = setup(who, mesh, params.iterations, params, out_x, out_y, out_z);
  const Ring g{mesh.vv_offsets.data(), mesh.vv.data()};
  const std::uint8_t* keep = s.keep.data();
  const Real step = static_cast<Real>(params.lambda);
  const Index nv = mesh.num_vertices();
  tbb::affinity_partitioner ap;  // reused: the same chunks stay on the same cores
  detail::run_jacobi(
      mesh, params.iterations, params, out_x, out_y, out_z,
      [&](int, const Real* x, const Real* y, const Real* z, Real* ox, Real* oy, Real* oz) {
        return parallel_count(nv, ap, [&](Index b, Index e) {
          return umbrella_range(g, keep, step, x, y, z, ox, oy, oz, b, e);
        });
      },
      t0, s.stats);
  return s.stats;
}

BaselineStats taubin_smooth(const MeshView& mesh, const TaubinParams& params, Span<Real> out_x,
                            Span<Real> out_y, Span<Real> out_z) {
  const auto t0 = Clock::now();
  const char* who = "taubin_smooth";
  detail::check_range(who, "lambda", params.lambda, 0, 1, true, false);
  detail::check_range(who, "mu", params.mu, -1, 0, false, true);
  if (!(params.lambda < -params.mu))
    throw InvalidInput(std::string(who) + ": lambda (" + detail::num(params.lambda) +
                       ") must be smaller than -mu (" + detail::num(-params.mu) +
                       ") so that 1/lambda + 1/mu > 0 (Taubin's pass band)");
  Setup s = setup(who, mesh, params.iterations, params, out_x, out_y, out_z);
  const Ring g{mesh.vv_offsets.data(), mesh.vv.data()};
  const std::uint8_t* keep = s.keep.data();
  const Real lambda = static_cast<Real>(params.lambda), mu = static_cast<Real>(params.mu);
  const Index nv = mesh.num_vertices();
  // Intermediate positions after the lambda pass (3 #V).
  Buffer<Real> mid(params.iterations > 0 ? 3 * std::size_t(nv) : 0);
  Real* mx = mid.data();
  Real* my = mx + (mid.empty() ? 0 : nv);
  Real* mz = my + (mid.empty() ? 0 : nv);
  tbb::affinity_partitioner ap1, ap2;
  detail::run_jacobi(
      mesh, params.iterations, params, out_x, out_y, out_z,
      [&](int, const Real* x, const Real* y, const Real* z, Real* ox, Real* oy, Real* oz) {
        std::uint64_t bad = parallel_count(nv, ap1, [&](Index b, Index e) {
          return umbrella_range(g, keep, lambda, x, y, z, mx, my, mz, b, e);
        });
        bad += parallel_count(nv, ap2, [&](Index b, Index e) {
          return umbrella_range(g, keep, mu, mx, my, mz, ox, oy, oz, b, e);
        });
        return bad;
      },
      t0, s.stats);
  return s.stats;
}

BaselineStats hc_smooth(const MeshView& mesh, const HcParams& params, Span<Real> out_x,
                        Span<Real> out_y, Span<Real> out_z) {
  const auto t0 = Clock::now();
  const char* who = "hc_smooth";
  detail::check_range(who, "alpha", params.alpha, 0, 1);
  detail::check_range(who, "beta", params.beta, 0, 1);
  Setup s = setup(who, mesh, params.iterations, params, out_x, out_y, out_z);
  const Ring g{mesh.vv_offsets.data(), mesh.vv.data()};
  const std::uint8_t* keep = s.keep.data();
  const Real alpha = static_cast<Real>(params.alpha), beta = static_cast<Real>(params.beta);
  const Index nv = mesh.num_vertices();
  // p and b of the current iteration (6 #V).
  Buffer<Real> pb(params.iterations > 0 ? 6 * std::size_t(nv) : 0);
  const std::size_t n = pb.empty() ? 0 : nv;
  Real* px = pb.data();
  Real *py = px + n, *pz = py + n, *bx = pz + n, *by = bx + n, *bz = by + n;
  const Real *o0x = mesh.x.data(), *o0y = mesh.y.data(), *o0z = mesh.z.data();
  tbb::affinity_partitioner ap1, ap2;
  detail::run_jacobi(
      mesh, params.iterations, params, out_x, out_y, out_z,
      [&](int, const Real* x, const Real* y, const Real* z, Real* ox, Real* oy, Real* oz) {
        parallel_count(nv, ap1, [&](Index b, Index e) {
          hc_average_range(g, keep, alpha, o0x, o0y, o0z, x, y, z, px, py, pz, bx, by, bz, b, e);
          return std::uint64_t(0);
        });
        return parallel_count(nv, ap2, [&](Index b, Index e) {
          return hc_correct_range(g, keep, beta, x, y, z, px, py, pz, bx, by, bz, ox, oy, oz, b, e);
        });
      },
      t0, s.stats);
  return s.stats;
}

}  // namespace psm
