#pragma once
// Internal: the per-vertex kernels of one PSM iteration (SPEC 1; paper eqs. 3, 10, 13, 14, 15) and
// their range functions, plus the serial reference. Each range function reads explicit inputs and
// writes only its own vertices' slots (no global state), so the serial reference, the TBB path
// and a partition of a distributed mesh all call the same code. Not installed.

#include "engine/detail/branchless.hpp"
#include "engine/detail/curvature_kernels.hpp"
#include "engine/mesh.hpp"
#include "engine/psm.hpp"
#include "engine/types.hpp"

#include <bit>
#include <cmath>
#include <cstdint>
#include <cstring>

namespace psm::detail {

/// Per-vertex input of the update pass, one 32-byte record (read once per vertex, streamed).
struct VertexMetric {
  /// The metric in scaled units (d_s = s d, s = length_scale(e)), pre-divided by the kernel's time
  /// scale: M = Q / (4 tau s^2) for kernel heat, Q / (2 sqrt(tau) s^2) for kernel paper, so the
  /// exponent of eq. 13 is d_s^T M d_s, or its square. Order m00, m01, m02, m11, m12, m22.
  float m[6];
  float alpha;         ///< alpha_i of eq. 10 (scaled units: only ratios of alphas matter)
  std::uint32_t keep;  ///< nonzero: the vertex keeps its position this iteration
};
static_assert(sizeof(VertexMetric) == 32, "VertexMetric must stay 32 bytes");

/// Constants of one iteration, derived from StepParams.
struct StepConsts {
  float s = 1;             ///< length_scale(mean_edge): kernel length unit
  float scale = 0;         ///< 1 / (4 tau s^2) (heat) or 1 / (2 sqrt(tau) s^2) (paper)
  float inv_lambda = 0;    ///< s / lambda: turns a scaled curvature into k / lambda
  bool continuous = false;
  bool free_boundary = false;
  bool paper_kernel = false;
};
StepConsts step_consts(const StepParams& p);

/// 1 / G(k) - 1 for the conductance of eq. 15, from r = k / lambda: 0 where G = 1, r^2
/// elsewhere. Capped at 1e12 (dimensionless; the weight across such a direction is 0 already) so
/// the metric stays finite for any curvature.
inline float conductance_excess(float r, bool continuous) {
  if (!continuous && std::abs(r) <= 1.0f) return 0.0f;
  const float t = r * r;
  return t < 1e12f ? t : 1e12f;
}

/// Unnormalised weight alpha_j exp(-d^T M d) (kernel heat) or alpha_j exp(-(d^T M d)^2) (kernel
/// paper) of the neighbour at scaled offset d from the centre (eq. 13). Float: the quadratic form
/// of a well-conditioned metric and an exponent of moderate size lose nothing worth double.
template <bool PaperKernel>
inline float edge_weight(const VertexMetric& vm, float alpha_j, float dx, float dy, float dz) {
  const float* m = vm.m;
  float q = dx * (m[0] * dx + m[1] * dy + m[2] * dz) + dy * (m[1] * dx + m[3] * dy + m[4] * dz) +
            dz * (m[2] * dx + m[4] * dy + m[5] * dz);
  if constexpr (PaperKernel) q = q * q;
  return alpha_j * exp_neg(q);
}

/// Metric and area-weight pass over vertices [begin, end) (SPEC 1.2-1.4; eqs. 3, 10, 15): the
/// curvature of the vertex (vertex_curvature), its metric record, and alpha_j of every CSR slot of
/// its ring (gathered over its incident faces through vf_slots in the same loop: each face adds
/// |S|/3 to the slots of its two other corners; a vertex writes only its own ring's slots).
/// `pinned` may be null. Returns the number of vertices of the range kept because their estimate
/// is unusable.
Index metric_range(const MeshView& topo, const StepConsts& c, const std::uint8_t* pinned,
                   Frames fr, const FaceRecord* faces, Index begin, Index end,
                   VertexMetric* metric, Real* alpha);

/// Four floats in one SSE register (GCC/Clang vector type): a Point4 as the kernels compute with
/// it. The update gathers each neighbour as one Point4 (pack_range) with w = 1, so v_j - v_i comes
/// out as (d, 1), the 4-vector whose weighted sum is (sum w d, sum w).
using F4 = float __attribute__((vector_size(16)));
/// p[v] as an F4.
[[gnu::always_inline]] inline F4 load4(const Point4* p, Index v) {
  F4 r;
  std::memcpy(&r, p + v, sizeof r);
  return r;
}
/// Lanes 0-2 (x, y, z) all finite: t - t is 0 in a finite lane and NaN in any other, so their
/// sum is 0 exactly when all three are finite (lane 3 is not looked at).
[[gnu::always_inline]] inline bool finite_xyz(F4 t) {
  const F4 z = t - t;
  return z[0] + z[1] + z[2] == 0.0f;
}

/// Update pass over vertices [begin, end) (eqs. 13, 14): o = v_i + sum_j w_ij (v_j - v_i) with the
/// normalised weights of the closed ring (self weight alpha_i, Q_ii = 0). Reads p (iteration k,
/// packed by pack_range; every vertex of the rings must be packed), writes o (iteration k+1). A
/// kept vertex, or one whose result is not finite, is copied.
void update_range(const MeshView& topo, const StepConsts& c, const VertexMetric* metric,
                  const Real* alpha, const Point4* p, Index begin, Index end, Real* ox, Real* oy,
                  Real* oz);

/// Variant::robust's forward step over [begin, end): update_range with kernel heat and the robust
/// metric records, which also stores the normalised weights (w_ij / sum in place of the alpha
/// slots it reads, w_ii / sum in w_self; a kept vertex gets zero slots and self weight 1).
/// Returns the number of vertices kept because their sum or result was not finite.
/// `po`: also the result packed (pack_range's layout), or nullptr.
Index robust_update_range(const MeshView& topo, const StepConsts& c, const VertexMetric* metric,
                          Real* alpha_to_w, float* w_self, const Point4* p, Index begin,
                          Index end, Real* ox, Real* oy, Real* oz, Point4* po);

/// Serial reference of psm_step: the same range functions, each called once over the whole
/// range, no TBB. Defined in psm.cpp.
StepStats psm_step_reference(const MeshView& topo, const StepParams& params,
                             Span<const std::uint8_t> pinned, Span<const Real> x,
                             Span<const Real> y, Span<const Real> z, Span<Real> ox, Span<Real> oy,
                             Span<Real> oz, StepWorkspace& ws);

/// Serial reference of smooth(): the PSM steps as psm_step_reference (plain loops, no TBB), the
/// oracle of the determinism tests. The noise estimate, the risk tracker and the normal-filtering
/// stage of Variant::robust run as in smooth() (TBB; their results do not depend on the
/// chunking, which the thread-count tests check against this reference).
SmoothStats smooth_reference(const MeshView& mesh, const SmoothParams& params, Span<Real> out_x,
                             Span<Real> out_y, Span<Real> out_z);

}  // namespace psm::detail
