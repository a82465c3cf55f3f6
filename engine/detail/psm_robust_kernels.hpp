#pragma once
// Internal: the range functions of one Variant::robust iteration (psm.hpp). The paper's pipeline
// (frames, face records, curvature, metric, eq. 13 weights, eq. 14 update) with three changes,
// each a separate pass so that every pass reads only inputs complete before it starts:
//   curvature_range   per vertex: principal curvatures and directions (vertex_curvature), alpha
//                     slots (eq. 10) and |k|max = max(|k1|, |k2|), the sample of the robust lambda;
//   weights_range     per vertex: the metric with the iteration's lambda, the normalised weights
//                     of eq. 13 stored per CSR slot (for the back step), and the update eq. 14;
//   back_step_range   per vertex: v <- v + mu (W v - v) with the same weights W (Taubin);
//   mollify_range     per vertex: one uniform umbrella step (the copy the curvature is read on).
// Like psm_kernels, each writes only the slots of its own range (no global state), so the serial
// reference and any TBB split give the same bits. Not installed.

#include "engine/detail/curvature_kernels.hpp"
#include "engine/detail/psm_kernels.hpp"
#include "engine/mesh.hpp"
#include "engine/types.hpp"

#include <cstdint>

namespace psm {
class StepWorkspace;
}

namespace psm::detail {

/// The normalised slot weights W of the last psm_step run with `ws` if that step was of
/// Variant::robust on a mesh of this size (its back step used them), else nullptr (psm.cpp).
const Real* robust_slot_weights(StepWorkspace& ws, const MeshView& mesh);
/// After such a step and until the next: `bytes` of 16-byte aligned scratch in the workspace
/// (the storage of its face records, which the next step rewrites first), or nullptr if the
/// step was not robust on this mesh or the records are too small (psm.cpp).
void* robust_step_scratch(StepWorkspace& ws, const MeshView& mesh, std::size_t bytes);

/// Per-vertex curvature record of the robust pass (scaled units, as VertexCurvature).
struct RobustVertex {
  float e1[3], e2[3];
  float k1, k2;
  float alpha;         ///< alpha_i of eq. 10 (scaled units)
  std::uint32_t keep;  ///< nonzero: the vertex keeps its position this iteration
};

/// Constants of one robust iteration.
struct RobustConsts {
  float s = 1;              ///< length_scale(mean_edge)
  float scale = 0;          ///< 1 / (4 tau s^2): the heat kernel's time scale (as StepConsts)
  float inv_lambda = 0;     ///< s / lambda for this iteration (scaled)
  bool continuous = false;  ///< conductance continuous (else printed, eq. 15)
  bool free_boundary = false;
};

/// Curvature pass over vertices [begin, end): rec[i], the alpha slots of i's ring, and
/// kabs[i] = max(|k1|, |k2|) (scaled), or -1 where the vertex is kept or unusable (not sampled).
/// `pinned` may be null. Returns the number of vertices kept because their estimate is unusable.
Index robust_curvature_range(const MeshView& topo, bool free_boundary,
                             const std::uint8_t* pinned, Frames fr, const FaceRecord* faces,
                             Index begin, Index end, RobustVertex* rec, Real* alpha, float* kabs);

/// Weights and update over vertices [begin, end): per vertex, the metric Q = I + g1 e1 e1^T +
/// g2 e2 e2^T (g = 1/G - 1, eq. 15 with c.inv_lambda), the normalised closed-ring weights at
/// positions p (w_self[i], w[slot]: overwrites alpha) and o = p_i + sum_j w_ij (p_j - p_i).
/// Boundary vertices under free boundary use the identity metric. A kept vertex, or one whose
/// result is not finite, is copied and gets w_self = 1, zero slot weights. `metric`: #V scratch
/// (the per-vertex records the vectorised update reads). Returns the number of vertices whose
/// weights were not finite.
/// `po`: also o packed (pack_range's layout) for a back step to read, or nullptr.
Index robust_weights_range(const MeshView& topo, const RobustConsts& c, const RobustVertex* rec,
                           const Point4* p, Index begin, Index end, VertexMetric* metric,
                           Real* alpha_to_w, float* w_self, Real* ox, Real* oy, Real* oz,
                           Point4* po);

/// Back step over vertices [begin, end): o_i = p_i + mu sum_j w_ij (p_j - p_i) with the weights of
/// robust_weights_range (a kept vertex has zero slot weights, so it is copied). mu < 0 inflates.
/// p packed (pack_range's layout: one vector load per neighbour); o in SoA, and packed into po
/// unless it is nullptr (for a second back step to read).
void back_step_range(const MeshView& topo, float mu, const Real* w, const Point4* p, Index begin,
                     Index end, Real* ox, Real* oy, Real* oz, Point4* po);

/// One uniform umbrella step over vertices [begin, end): o_i = p_i + 0.5 (mean of ring - p_i);
/// isolated vertices are copied. The copy only feeds the curvature estimate.
void mollify_range(const MeshView& topo, const Coords& p, Index begin, Index end, Real* ox,
                   Real* oy, Real* oz);

}  // namespace psm::detail
