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

/// A block of vertices whose curvature is diagonalised by one branch-free loop that the compiler
/// vectorises (metric_range, robust_curvature_range): the gathered corner sums and frame in, the
/// metric (metric_range) and the unusable mask out.
constexpr int kVertexBlock = 64;
struct CurvatureBlock {
  alignas(64) float P[kVertexBlock], ku[kVertexBlock], kuv[kVertexBlock], kv[kVertexBlock];
  alignas(64) float n[3][kVertexBlock], u[3][kVertexBlock];
  alignas(64) float m[6][kVertexBlock];
  alignas(64) Mask bad[kVertexBlock];  ///< curvature unusable (vertex_curvature's flags != 0)
};

/// SPEC 2.5, 2.6 for block vertex j, as vertex_curvature() operation for operation (branches
/// become selects of values computed with the same operations, comparisons are on bit patterns:
/// branchless.hpp), so e1, e2, k1, k2 are bitwise those of vertex_curvature for every value that
/// can be used (a NaN makes the vertex unusable). Sets B.bad[j].
[[gnu::always_inline]] inline void block_curvature(CurvatureBlock& B, int j, float (&e1)[3],
                                                   float (&e2)[3], float& k1, float& k2) {
  const float P = B.P[j];
  const float n[3] = {B.n[0][j], B.n[1][j], B.n[2][j]};
  const float u[3] = {B.u[0][j], B.u[1][j], B.u[2][j]};
  const Mask no_area = ~(positive(P) & finite_mask(P)) |
                       -Mask(((bits(n[0]) | bits(n[1]) | bits(n[2])) & 0x7fffffff) == 0);
  const float invP = 1.0f / P;
  const float ku = B.ku[j] * invP, kuv = B.kuv[j] * invP, kv = B.kv[j] * invP;
  const float w[3] = {n[1] * u[2] - n[2] * u[1], n[2] * u[0] - n[0] * u[2],
                      n[0] * u[1] - n[1] * u[0]};
  const float h = 0.5f * (ku - kv), mid = 0.5f * (ku + kv), rad = std::sqrt(h * h + kuv * kuv);
  const Mask hpos = -Mask(bits(h) >= 0) | -Mask(bits(h) == INT32_MIN);  // h >= 0, -0 included
  const float cu0 = sel(hpos, h + rad, kuv), cw0 = sel(hpos, kuv, rad - h);
  const float l = 1.0f / std::sqrt(cu0 * cu0 + cw0 * cw0);
  const Mask rpos = positive(rad);
  const float cu = sel(rpos, cu0 * l, 1.0f), cw = sel(rpos, cw0 * l, 0.0f);
  for (int d = 0; d < 3; ++d) e1[d] = cu * u[d] + cw * w[d];
  const float l1 = 1.0f / std::sqrt(e1[0] * e1[0] + e1[1] * e1[1] + e1[2] * e1[2]);
  for (float& v : e1) v *= l1;
  e2[0] = n[1] * e1[2] - n[2] * e1[1];
  e2[1] = n[2] * e1[0] - n[0] * e1[2];
  e2[2] = n[0] * e1[1] - n[1] * e1[0];
  k1 = mid + rad, k2 = mid - rad;
  const Mask finite = finite_mask(k1) & finite_mask(k2) & finite_mask(e1[0]) &
                      finite_mask(e1[1]) & finite_mask(e1[2]) & finite_mask(e2[0]) &
                      finite_mask(e2[1]) & finite_mask(e2[2]);
  B.bad[j] = no_area | ~finite;
}

/// Gathers vertex i into block lane j (metric_range, robust_curvature_range): the tensor sums of
/// vertex_curvature over its incident corners in sorted vf order, its frame, and eq. (10):
/// alpha_i = sum of the incident faces' |S| / 3 (returned), alpha_j (slot of j in i's ring) = sum
/// of |S| / 3 over the faces containing i and j, added into i's own slots (each face reaches its
/// two other corners). Float: a few positive terms. The record kPrefetchAhead corners ahead
/// (at most q_last, the range's last corner) is requested at each corner: on a poorly ordered
/// mesh the gather otherwise waits on every record in turn (measured: 3.6x on a shuffled one).
/// The same distance, in CSR slots, serves the update's gather of neighbour positions.
constexpr Index kPrefetchAhead = 640;
[[gnu::always_inline]] inline float gather_vertex(CurvatureBlock& B, int j, const MeshView& topo,
                                                  Frames fr, const FaceRecord* faces, Index i,
                                                  Index q_last, Real* alpha) {
  const Index* vfo = topo.vf_offsets.data();
  const Index* vf = topo.vf.data();
  const Index* vfs = topo.vf_slots.data();
  float ai = 0, P = 0, ku = 0, kuv = 0, kv = 0;
  for (Index q = vfo[i]; q < vfo[i + 1]; ++q) {
    __builtin_prefetch(faces + vf[q + kPrefetchAhead < q_last ? q + kPrefetchAhead : q_last] / 3);
    const Index cn = vf[q], f = cn / 3;
    const FaceRecord& r = faces[f];
    const float* t = r.corner[cn - 3 * f];
    P += t[0], ku += t[1], kuv += t[2], kv += t[3];
    const float a3 = r.area * (1.0f / 3.0f);
    ai += a3;
    alpha[vfs[2 * std::size_t(q)]] += a3;
    alpha[vfs[2 * std::size_t(q) + 1]] += a3;
  }
  B.P[j] = P, B.ku[j] = ku, B.kuv[j] = kuv, B.kv[j] = kv;
  for (int d = 0; d < 3; ++d) B.n[d][j] = fr[i].n[d], B.u[d][j] = fr[i].u[d];
  return ai;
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

/// A position padded to 16 bytes, w = 1: the update gathers each neighbour with one vector load
/// instead of three scalar loads from three arrays, and v_j - v_i comes out as (d, 1), the
/// 4-vector whose weighted sum is (sum w d, sum w).
struct alignas(16) Point4 {
  float x, y, z, w;
};
static_assert(sizeof(Point4) == 16, "Point4 must stay 16 bytes");

/// Positions [begin, end) of p into out[begin, end), w = 1.
void pack_range(const Coords& p, Index begin, Index end, Point4* out);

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
Index robust_update_range(const MeshView& topo, const StepConsts& c, const VertexMetric* metric,
                          Real* alpha_to_w, float* w_self, const Point4* p, Index begin,
                          Index end, Real* ox, Real* oy, Real* oz);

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
