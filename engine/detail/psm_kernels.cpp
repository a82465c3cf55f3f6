// Range functions of one PSM iteration: the metric / area-weight pass and the Jacobi update.
//
// Based on: A. F. El Ouafdi, D. Ziou, H. Krim, "A smart stochastic approach for manifolds
// smoothing", SGP 2008: diffusion tensor eq. (3) and its inverse as the metric, area weights
// alpha of eq. (10), transition weights eq. (13), update eq. (14), Cauchy conductance eq. (15);
// as fixed by SPEC section 1 (kernel, boundary and degenerate-input rules).
// No TBB here: the callers split the ranges.
#include "engine/detail/psm_kernels.hpp"

#include <algorithm>
#include <cmath>

namespace psm::detail {

StepConsts step_consts(const StepParams& p) {
  StepConsts c;
  c.paper_kernel = p.kernel == Kernel::paper;
  c.s = length_scale(p.mean_edge);
  const double s2 = double(c.s) * c.s;
  // Kernel heat: exp(-Q/(4 tau)) = exp(-d_s^T (Q / (4 tau s^2)) d_s). Kernel paper:
  // exp(-Q^2/(4 tau)) = exp(-(d_s^T (Q / (2 sqrt(tau) s^2)) d_s)^2). Either way the time scale goes
  // into the stored metric. In scaled units these are O(1) for relative parameters.
  c.scale = float(c.paper_kernel ? 1.0 / (2.0 * std::sqrt(p.tau) * s2) : 1.0 / (4.0 * p.tau * s2));
  c.inv_lambda = float(double(c.s) / p.lambda);
  c.continuous = p.conductance == Conductance::continuous;
  c.free_boundary = p.boundary == Boundary::free;
  return c;
}

Index metric_range(const MeshView& topo, const StepConsts& c, const std::uint8_t* pinned,
                   Frames fr, const FaceRecord* faces, Index begin, Index end,
                   VertexMetric* metric, Real* alpha) {
  const Index* vfs = topo.vf_slots.data();
  const Index* vvo = topo.vv_offsets.data();
  const std::uint8_t* vflags = topo.vertex_flags.data();
  Index unusable = 0;
  for (Index i = begin; i < end; ++i) {
    VertexMetric& out = metric[i];
    out = VertexMetric{};
    // Zeroed for kept vertices too: the update's block gather reads every slot of a block.
    std::fill(alpha + vvo[i], alpha + vvo[i + 1], Real(0));
    const std::uint8_t fl = vflags[i];
    // Kept by rule (SPEC 1): isolated, boundary under `fixed`, pinned. No estimate needed.
    if ((fl & kIsolated) || (!c.free_boundary && (fl & kBoundary)) || (pinned && pinned[i])) {
      out.keep = 1;
      continue;
    }
    // eq. (10): alpha_i = sum of the incident faces' |S| / 3; alpha_j (slot of j in i's ring) =
    // sum of |S| / 3 over the faces containing i and j (each face reaches its two other corners).
    // Gathered in the curvature loop over the incident corners. Float: a few positive terms.
    float ai = 0;
    const VertexCurvature v =
        vertex_curvature(topo, fr, faces, i, [&](Index q, const FaceRecord& r) {
          const float a3 = r.area * (1.0f / 3.0f);
          ai += a3;
          alpha[vfs[2 * std::size_t(q)]] += a3;
          alpha[vfs[2 * std::size_t(q) + 1]] += a3;
        });
    if (!(ai > 0) || !std::isfinite(ai)) {  // no ring area: keep (SPEC 1, degenerate input)
      out.keep = 1;
      ++unusable;
      continue;
    }
    out.alpha = ai;
    // Metric Q (SPEC 1.3, inverse of eq. 3): e1 e1^T / G(k1) + e2 e2^T / G(k2) + N N^T. With the
    // orthonormal frame, e1 e1^T + e2 e2^T + N N^T = I, so Q = I + g1 e1 e1^T + g2 e2 e2^T with
    // g = 1/G - 1: the same matrix, exactly the identity where no feature is detected.
    float m[6] = {1, 0, 0, 1, 0, 1};
    if (!(c.free_boundary && (fl & kBoundary))) {  // `free`: isotropic metric at the boundary
      if (v.flags) {  // no normal, no area, or not finite: keep (SPEC 1)
        out.keep = 1;
        ++unusable;
        continue;
      }
      const float g1 = conductance_excess(v.k1 * c.inv_lambda, c.continuous);
      const float g2 = conductance_excess(v.k2 * c.inv_lambda, c.continuous);
      const float* a = v.e1;
      const float* b = v.e2;
      m[0] += g1 * a[0] * a[0] + g2 * b[0] * b[0];
      m[1] += g1 * a[0] * a[1] + g2 * b[0] * b[1];
      m[2] += g1 * a[0] * a[2] + g2 * b[0] * b[2];
      m[3] += g1 * a[1] * a[1] + g2 * b[1] * b[1];
      m[4] += g1 * a[1] * a[2] + g2 * b[1] * b[2];
      m[5] += g1 * a[2] * a[2] + g2 * b[2] * b[2];
    }
    bool ok = true;
    for (int k = 0; k < 6; ++k) {
      out.m[k] = c.scale * m[k];
      ok = ok && std::isfinite(out.m[k]);
    }
    if (!ok) {
      out = VertexMetric{};
      out.keep = 1;
      ++unusable;
    }
  }
  return unusable;
}

namespace {

// The update runs over blocks of whole rings: gather each CSR slot's offset d = v_j - v_i, its
// alpha_j and its centre's metric into small SoA arrays (scalar loads through the index), compute
// all the weights of the block in one branch-free loop that the compiler vectorises (quadratic
// form and exp_neg), then sum each ring in CSR order. The sums, and so the result, are exactly
// those of a plain per-vertex loop: the per-slot arithmetic is the same function of the same
// inputs, and each ring is summed serially in slot order.
constexpr Index kSlots = 512;

struct SlotBlock {
  alignas(64) float dx[kSlots], dy[kSlots], dz[kSlots], m[6][kSlots], a[kSlots], w[kSlots];
};

template <bool PaperKernel>
inline void slot_weights(SlotBlock& b, Index n, float s) {
  for (Index t = 0; t < n; ++t) {
    const float x = b.dx[t] * s, y = b.dy[t] * s, z = b.dz[t] * s;
    float q = x * (b.m[0][t] * x + b.m[1][t] * y + b.m[2][t] * z) +
              y * (b.m[1][t] * x + b.m[3][t] * y + b.m[4][t] * z) +
              z * (b.m[2][t] * x + b.m[4][t] * y + b.m[5][t] * z);
    if constexpr (PaperKernel) q = q * q;
    b.w[t] = b.a[t] * exp_neg(q);
  }
}

template <bool PaperKernel>
void update_impl(const MeshView& topo, const StepConsts& c, const VertexMetric* metric,
                 const Real* alpha, const Coords& p, Index begin, Index end, Real* ox, Real* oy,
                 Real* oz) {
  const Index* vvo = topo.vv_offsets.data();
  const Index* vv = topo.vv.data();
  const Real* x = p.x;
  const Real* y = p.y;
  const Real* z = p.z;
  SlotBlock b;
  const float s = c.s;
  // Gathers slots [k0, k1) of centre v into the block from position t0.
  auto gather = [&](Index v, Index k0, Index k1, Index t0) {
    const VertexMetric& vm = metric[v];
    const float xi = x[v], yi = y[v], zi = z[v];
    for (Index k = k0; k < k1; ++k) {
      const Index j = vv[k], t = t0 + (k - k0);
      b.dx[t] = x[j] - xi, b.dy[t] = y[j] - yi, b.dz[t] = z[j] - zi;
      for (int q = 0; q < 6; ++q) b.m[q][t] = vm.m[q];
      b.a[t] = alpha[k];
    }
  };
  // Closed ring V_i*: the self term has Q_ii = 0, weight alpha_i and displacement 0, so the sums
  // start at (alpha_i; 0, 0, 0). Differences rather than absolute positions: no digits lost to a
  // far-away origin. Float accumulation in slot order: a few dozen positive terms.
  struct Sums {
    float w, x, y, z;
  };
  auto accumulate = [&](Sums& a, Index t0, Index t1) {
    for (Index t = t0; t < t1; ++t) {
      const float w = b.w[t];
      a.w += w;
      a.x += w * b.dx[t];
      a.y += w * b.dy[t];
      a.z += w * b.dz[t];
    }
  };
  auto finish = [&](Index v, const Sums& a) {
    const float xi = x[v], yi = y[v], zi = z[v];
    float nx = xi, ny = yi, nz = zi;
    if (!metric[v].keep) {
      const float inv = 1.0f / a.w;  // a.w >= alpha_i > 0 (SPEC 1.5: never underflows)
      const float tx = xi + a.x * inv, ty = yi + a.y * inv, tz = zi + a.z * inv;
      // Nothing non-finite leaves: a NaN weight (overflowing quadratic form) keeps the vertex.
      if (std::isfinite(tx) && std::isfinite(ty) && std::isfinite(tz)) nx = tx, ny = ty, nz = tz;
    }
    ox[v] = nx, oy[v] = ny, oz[v] = nz;
  };
  Index i = begin;
  while (i < end) {
    const Index s0 = vvo[i];
    if (vvo[i + 1] - s0 > kSlots) {  // one ring larger than a block: in pieces, same order
      Sums a{metric[i].alpha, 0, 0, 0};
      for (Index k0 = s0; k0 < vvo[i + 1]; k0 += kSlots) {
        const Index k1 = std::min(vvo[i + 1], k0 + kSlots);
        gather(i, k0, k1, 0);
        slot_weights<PaperKernel>(b, k1 - k0, s);
        accumulate(a, 0, k1 - k0);
      }
      finish(i, a);
      ++i;
      continue;
    }
    Index i1 = i + 1;  // whole rings [i, i1), at most kSlots slots
    while (i1 < end && vvo[i1 + 1] - s0 <= kSlots) ++i1;
    for (Index v = i; v < i1; ++v) gather(v, vvo[v], vvo[v + 1], vvo[v] - s0);
    slot_weights<PaperKernel>(b, vvo[i1] - s0, s);  // vectorised
    for (Index v = i; v < i1; ++v) {
      Sums a{metric[v].alpha, 0, 0, 0};
      accumulate(a, vvo[v] - s0, vvo[v + 1] - s0);
      finish(v, a);
    }
    i = i1;
  }
}

}  // namespace

PSM_VECTOR_CLONES
void update_range(const MeshView& topo, const StepConsts& c, const VertexMetric* metric,
                  const Real* alpha, const Coords& p, Index begin, Index end, Real* ox, Real* oy,
                  Real* oz) {
  if (c.paper_kernel)
    update_impl<true>(topo, c, metric, alpha, p, begin, end, ox, oy, oz);
  else
    update_impl<false>(topo, c, metric, alpha, p, begin, end, ox, oy, oz);
}

}  // namespace psm::detail
