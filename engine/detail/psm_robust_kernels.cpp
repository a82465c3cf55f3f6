// Range functions of one Variant::robust iteration (psm_robust_kernels.hpp).
//
// The per-vertex arithmetic of the metric and of the eq. 13 weights is that of the paper variant
// (psm_kernels: conductance_excess, and its vectorised update, which also stores the normalised
// weights here); the curvature, back step and mollifier passes are plain per-vertex loops.
#include "engine/detail/psm_robust_kernels.hpp"

#include "engine/detail/psm_kernels.hpp"

#include <algorithm>
#include <cmath>

namespace psm::detail {

Index robust_curvature_range(const MeshView& topo, bool free_boundary,
                             const std::uint8_t* pinned, Frames fr, const FaceRecord* faces,
                             Index begin, Index end, RobustVertex* rec, Real* alpha, float* kabs) {
  const Index* vvo = topo.vv_offsets.data();
  const Index* vfs = topo.vf_slots.data();
  const std::uint8_t* vflags = topo.vertex_flags.data();
  Index unusable = 0;
  for (Index i = begin; i < end; ++i) {
    RobustVertex& r = rec[i];
    r = RobustVertex{};
    r.keep = 1;
    kabs[i] = -1;
    std::fill(alpha + vvo[i], alpha + vvo[i + 1], Real(0));
    const std::uint8_t fl = vflags[i];
    if ((fl & kIsolated) || (!free_boundary && (fl & kBoundary)) || (pinned && pinned[i]))
      continue;  // kept by rule (SPEC 1)
    // eq. (10) gathered over the incident corners, as metric_range.
    float ai = 0;
    const VertexCurvature vc = vertex_curvature(topo, fr, faces, i, [&](Index q,
                                                                        const FaceRecord& f) {
      const float a3 = f.area * (1.0f / 3.0f);
      ai += a3;
      alpha[vfs[2 * std::size_t(q)]] += a3;
      alpha[vfs[2 * std::size_t(q) + 1]] += a3;
    });
    const bool boundary_iso = free_boundary && (fl & kBoundary);
    if (!(ai > 0) || !std::isfinite(ai) || (!boundary_iso && vc.flags != 0)) {
      std::fill(alpha + vvo[i], alpha + vvo[i + 1], Real(0));
      ++unusable;
      continue;
    }
    r.alpha = ai;
    r.keep = 0;
    if (boundary_iso) continue;  // identity metric: k1 = k2 = 0 gives g = 0
    for (int d = 0; d < 3; ++d) r.e1[d] = vc.e1[d], r.e2[d] = vc.e2[d];
    r.k1 = vc.k1, r.k2 = vc.k2;
    kabs[i] = std::max(std::abs(vc.k1), std::abs(vc.k2));
  }
  return unusable;
}

Index robust_weights_range(const MeshView& topo, const RobustConsts& c, const RobustVertex* rec,
                           const Coords& p, Index begin, Index end, VertexMetric* metric,
                           Real* alpha_to_w, float* w_self, Real* ox, Real* oy, Real* oz) {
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
  return robust_update_range(topo, sc, metric, alpha_to_w, w_self, p, begin, end, ox, oy, oz);
}

void back_step_range(const MeshView& topo, float mu, const Real* w, const Coords& p,
                     Index begin, Index end, Real* ox, Real* oy, Real* oz) {
  const Index* vvo = topo.vv_offsets.data();
  const Index* vv = topo.vv.data();
  for (Index i = begin; i < end; ++i) {
    const float xi = p.x[i], yi = p.y[i], zi = p.z[i];
    float sx = 0, sy = 0, sz = 0;
    for (Index k = vvo[i]; k < vvo[i + 1]; ++k) {
      const Index j = vv[k];
      sx += w[k] * (p.x[j] - xi), sy += w[k] * (p.y[j] - yi), sz += w[k] * (p.z[j] - zi);
    }
    const float tx = xi + mu * sx, ty = yi + mu * sy, tz = zi + mu * sz;
    const bool ok = std::isfinite(tx) && std::isfinite(ty) && std::isfinite(tz);
    ox[i] = ok ? tx : xi, oy[i] = ok ? ty : yi, oz[i] = ok ? tz : zi;
  }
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
