#pragma once
// The non-iterative, feature-preserving mesh filter of Jones, Durand and Desbrun 2003 (SPEC
// section 4): every vertex moves to a robust weighted mean of its projections onto the planes of
// nearby faces,
//     p' = sum_q a_q f(|c_q - p|) g(|P_q(p) - p|) P_q(p) / sum_q a_q f(|c_q - p|) g(|P_q(p) - p|),
// over the faces q whose centroid c_q lies within support * sigma_f of p (a kd-tree query over
// the centroids, neighbors.hpp), with a_q the face area, P_q(p) the projection of p onto the
// plane through c_q with the face's mollified normal, and f, g Gaussians of standard deviation
// sigma_f (spatial) and sigma_g (influence). A prediction far from p (across a feature) gets a
// small influence weight, so features are kept.
// Mollified normals (the paper's section 3.2): the normals of the mesh whose vertices were first
// smoothed by one non-robust pass (g = 1, P_q(p) replaced by c_q) with spatial sigma sigma_f / 2.
// See smoother.hpp for the shared conventions (Jacobi, boundary, pinned, stats).

#include "engine/mesh.hpp"
#include "engine/smoother.hpp"
#include "engine/types.hpp"

#include <optional>

namespace psm {

inline constexpr double kDefaultNimSigmaFRel = 1.0;  ///< SPEC 4: sigma_f = 1.0 e
inline constexpr double kDefaultNimSigmaGRel = 1.0;  ///< SPEC 4: sigma_g = 1.0 e
inline constexpr double kDefaultNimSupport = 2.0;    ///< faces within 2 sigma_f (SPEC 4)

struct NimParams : SmootherControl {
  /// Passes; >= 0. The filter is non-iterative: 1 (default) is the method. n > 1 re-applies it to
  /// its own output (centroids, areas, kd-tree and mollified normals recomputed each pass).
  int iterations = 1;
  /// Spatial sigma, relative: sigma_f = sigma_f_rel * e (e: mean edge length of the input).
  /// In (0, 8]: every vertex gathers the faces within support * sigma_f, O((sigma_f / e)^2)
  /// of them, so a larger sigma makes the filter quadratic in practice. The filter's main
  /// parameter (its "range" in the comparison).
  double sigma_f_rel = kDefaultNimSigmaFRel;
  /// Influence sigma, relative: sigma_g = sigma_g_rel * e. > 0, finite.
  double sigma_g_rel = kDefaultNimSigmaGRel;
  /// Absolute sigma_f (mesh units); overrides sigma_f_rel. > 0, finite, at most 8 e.
  std::optional<double> sigma_f;
  /// Absolute sigma_g (mesh units); overrides sigma_g_rel. > 0, finite.
  std::optional<double> sigma_g;
  /// Neighbourhood: faces whose centroid is strictly within support * sigma_f; in (0, 8].
  double support = kDefaultNimSupport;
  /// Mollified normals (true, the paper) or the faces' own normals at the current positions.
  bool mollify = true;
};

/// The NIM filter of the mesh at its positions mesh.x/y/z into out_x/out_y/out_z (#V each,
/// caller-allocated, overlapping neither each other nor the input).
/// Zero-area faces, and faces whose (mollified) normal is zero, contribute nothing. A movable
/// vertex with no contributing face in reach, or with a non-finite result, keeps its position
/// (counted in BaselineStats::unusable). Weights are evaluated relative to the largest one, so
/// they never all underflow.
/// Time per pass O(F log F) for the kd-tree (serial build) plus O(V * faces in reach) (parallel);
/// extra memory about 50 bytes per face and 24 per vertex.
/// Deterministic: kd-tree hits are summed in increasing face order.
/// \throws InvalidInput before any work on bad parameters, sizes, overlap or an inconsistent
///         view. \throws Cancelled (see SmootherControl::cancel).
BaselineStats nim_smooth(const MeshView& mesh, const NimParams& params, Span<Real> out_x,
                         Span<Real> out_y, Span<Real> out_z);

}  // namespace psm
