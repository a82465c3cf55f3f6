// Range functions of one Variant::robust iteration (psm_robust_kernels.hpp).
//
// The per-vertex arithmetic of the metric and of the eq. 13 weights is that of the paper variant
// (psm_kernels: conductance_excess, and its vectorised update, which also stores the normalised
// weights here); the curvature, back step and mollifier passes are plain per-vertex loops.
#include "engine/detail/psm_robust_kernels.hpp"

#include "engine/detail/branchless.hpp"
#include "engine/detail/psm_kernels.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>

namespace psm::detail {

// In blocks, as metric_range: a scalar gather of the corner sums and alpha slots, the
// diagonalisation by block_curvature in a loop the compiler vectorises, then the keep rules. The
// same arithmetic as vertex_curvature, bit for bit (a plain per-vertex loop over it cost 19% of a
// whole default smooth at 1M vertices).
namespace {
// Cloned without a declaration of its own (see PSM_VECTOR_CLONES); robust_curvature_range calls it.
PSM_VECTOR_CLONES
Index robust_curvature_range_kernel(const MeshView& topo, bool free_boundary,
                                    const std::uint8_t* pinned, Frames fr, const FaceRecord* faces,
                                    Index begin, Index end, RobustVertex* rec, Real* alpha,
                                    float* kabs) {
  const Index* vvo = topo.vv_offsets.data();
  const Index* vfo = topo.vf_offsets.data();
  const std::uint8_t* vflags = topo.vertex_flags.data();
  Index unusable = 0;
  CurvatureBlock B;
  enum : std::uint8_t { kRule, kNoRingArea, kIsotropic, kCompute };
  std::uint8_t mode[kVertexBlock];
  float ring_area[kVertexBlock];
  alignas(64) float e1[3][kVertexBlock], e2[3][kVertexBlock], k1[kVertexBlock], k2[kVertexBlock];
  const std::size_t q_last = last_entry(vfo, begin, end);
  for (Index i0 = begin; i0 < end; i0 = next_block(i0, end, kVertexBlock)) {
    const int nb = int(std::min<Index>(kVertexBlock, end - i0));
    std::fill(alpha + vvo[i0], alpha + vvo[i0 + Index(nb)], Real(0));
    for (int j = 0; j < nb; ++j) {  // gather (scalar)
      const Index i = i0 + Index(j);
      const std::uint8_t fl = vflags[i];
      B.P[j] = 1, B.ku[j] = B.kuv[j] = B.kv[j] = 0;  // harmless stand-in for skipped lanes
      for (int d = 0; d < 3; ++d) B.n[d][j] = B.u[d][j] = 0;
      if ((fl & kIsolated) || (!free_boundary && (fl & kFixedByBoundaryRule)) ||
          (pinned && pinned[i])) {
        mode[j] = kRule;  // kept by rule (SPEC 1)
        continue;
      }
      const float ai = gather_corners<true>(B, j, topo, fr, faces, i, q_last, alpha);
      ring_area[j] = ai;
      if (!(ai > 0) || !std::isfinite(ai)) {
        mode[j] = kNoRingArea;
        continue;
      }
      mode[j] = (free_boundary && (fl & kBoundary)) ? kIsotropic : kCompute;
    }
    for (int j = 0; j < nb; ++j) {  // vectorised
      float a[3], b[3], ka, kb;
      block_curvature(B, j, a, b, ka, kb);
      for (int d = 0; d < 3; ++d) e1[d][j] = a[d], e2[d][j] = b[d];
      k1[j] = ka, k2[j] = kb;
    }
    for (int j = 0; j < nb; ++j) {  // keep rules, store
      const Index i = i0 + Index(j);
      RobustVertex& r = rec[i];
      r = RobustVertex{};
      r.keep = 1;
      kabs[i] = -1;
      if (mode[j] == kRule) continue;
      if (mode[j] == kNoRingArea || (mode[j] == kCompute && B.bad[j])) {
        std::fill(alpha + vvo[i], alpha + vvo[i + 1], Real(0));
        ++unusable;
        continue;
      }
      r.alpha = ring_area[j];
      r.keep = 0;
      if (mode[j] == kIsotropic) continue;  // identity metric: k1 = k2 = 0 gives g = 0
      for (int d = 0; d < 3; ++d) r.e1[d] = e1[d][j], r.e2[d] = e2[d][j];
      r.k1 = k1[j], r.k2 = k2[j];
      kabs[i] = std::max(std::abs(k1[j]), std::abs(k2[j]));
    }
  }
  return unusable;
}
}  // namespace

Index robust_curvature_range(const MeshView& topo, bool free_boundary, const std::uint8_t* pinned,
                             Frames fr, const FaceRecord* faces, Index begin, Index end,
                             RobustVertex* rec, Real* alpha, float* kabs) {
  return robust_curvature_range_kernel(topo, free_boundary, pinned, fr, faces, begin, end, rec,
                                       alpha, kabs);
}

Index robust_weights_range(const MeshView& topo, const RobustConsts& c, const RobustVertex* rec,
                           const Point4* p, Index begin, Index end, VertexMetric* metric,
                           Real* alpha_to_w, float* w_self, Real* ox, Real* oy, Real* oz,
                           Point4* po) {
  for (Index i = begin; i < end; ++i) {
    const RobustVertex& r = rec[i];
    VertexMetric& vm = metric[i];
    vm = VertexMetric{};
    vm.keep = r.keep;
    vm.alpha = r.alpha;
    if (r.keep) continue;  // slots already zero (curvature pass)
    const float g1 = conductance_excess(r.k1 * c.inv_lambda, c.continuous);
    const float g2 = conductance_excess(r.k2 * c.inv_lambda, c.continuous);
    const float* a = r.e1;
    const float* b = r.e2;
    vm.m[0] = c.scale * (1.0f + (g1 * a[0] * a[0] + g2 * b[0] * b[0]));
    vm.m[1] = c.scale * (0.0f + (g1 * a[0] * a[1] + g2 * b[0] * b[1]));
    vm.m[2] = c.scale * (0.0f + (g1 * a[0] * a[2] + g2 * b[0] * b[2]));
    vm.m[3] = c.scale * (1.0f + (g1 * a[1] * a[1] + g2 * b[1] * b[1]));
    vm.m[4] = c.scale * (0.0f + (g1 * a[1] * a[2] + g2 * b[1] * b[2]));
    vm.m[5] = c.scale * (1.0f + (g1 * a[2] * a[2] + g2 * b[2] * b[2]));
  }
  // The weights and the update: the paper's vectorised update with the weights stored.
  StepConsts sc;
  sc.s = c.s, sc.scale = c.scale, sc.inv_lambda = c.inv_lambda;
  sc.continuous = c.continuous, sc.free_boundary = c.free_boundary;
  return robust_update_range(topo, sc, metric, alpha_to_w, w_self, p, begin, end, ox, oy, oz, po);
}

// 4-wide over the packed points: lanes 0-2 x, y, z, each summed in slot order as the scalar
// form would (lane 3 is 1 - 0 per slot, not used). Cloned: the AVX2 clone loads each weight
// broadcast in one instruction (the same arithmetic: no contraction, -ffp-contract=off).
namespace {
// Cloned without a declaration of its own (see PSM_VECTOR_CLONES); back_step_range calls it.
PSM_VECTOR_CLONES
void back_step_range_kernel(const MeshView& topo, float mu, const Real* w, const Point4* p,
                            Index begin, Index end, Real* ox, Real* oy, Real* oz, Point4* po) {
  const Index* vvo = topo.vv_offsets.data();
  const Index* vv = topo.vv.data();
  auto load = [&](Index v) { return load4(p, v); };
  // The neighbour kPrefetchAhead slots ahead is requested at each slot, as in the update (perf:
  // without it a third of the pass waited on the neighbours' loads).
  const std::size_t k_last = last_entry(vvo, begin, end);
  for (Index i = begin; i < end; ++i) {
    const F4 pi = load(i);
    F4 ci = pi;
    ci[3] = 0;
    F4 s = {0, 0, 0, 0};
    const std::size_t k0 = vvo[i], k1 = vvo[i + 1];
    with_prefetch_clamp(k1, k_last, [&](auto clamp) __attribute__((always_inline)) {
      for (std::size_t k = k0; k < k1; ++k) {
        __builtin_prefetch(p + vv[prefetch_entry(k, k_last, clamp)]);
        s += w[k] * (load(vv[k]) - ci);
      }
    });
    const F4 t = pi + mu * s;
    F4 o = finite_xyz(t) ? t : pi;
    o[3] = 1;
    ox[i] = o[0], oy[i] = o[1], oz[i] = o[2];
    if (po) std::memcpy(po + i, &o, sizeof o);
  }
}
}  // namespace

void back_step_range(const MeshView& topo, float mu, const Real* w, const Point4* p, Index begin,
                     Index end, Real* ox, Real* oy, Real* oz, Point4* po) {
  back_step_range_kernel(topo, mu, w, p, begin, end, ox, oy, oz, po);
}

void mollify_range(const MeshView& topo, const Coords& p, Index begin, Index end, Real* ox,
                   Real* oy, Real* oz) {
  const Index* vvo = topo.vv_offsets.data();
  const Index* vv = topo.vv.data();
  for (Index i = begin; i < end; ++i) {
    const Index k0 = vvo[i], k1 = vvo[i + 1];
    const float xi = p.x[i], yi = p.y[i], zi = p.z[i];
    if (k0 == k1) {
      ox[i] = xi, oy[i] = yi, oz[i] = zi;
      continue;
    }
    float sx = 0, sy = 0, sz = 0;  // offsets, not positions: no digits lost to the origin
    for (Index k = k0; k < k1; ++k)
      sx += p.x[vv[k]] - xi, sy += p.y[vv[k]] - yi, sz += p.z[vv[k]] - zi;
    const float h = 0.5f / float(k1 - k0);
    ox[i] = xi + h * sx, oy[i] = yi + h * sy, oz[i] = zi + h * sz;
  }
}

}  // namespace psm::detail
