#pragma once
// Umbrella-operator smoothers (SPEC section 4): the uniform Laplacian, Taubin's lambda/mu
// low-pass filter and Vollmer et al.'s HC-Laplacian. The umbrella operator of vertex i is
//     L(v_i) = mean_{j in ring(i)} v_j - v_i     (uniform weights over the sorted CSR ring).
// All three are Jacobi (every iteration reads only the previous positions) and parallel, with
// results bitwise identical for any thread count; their parameters are dimensionless, so they are
// scale-free by construction. See smoother.hpp for the conventions shared by all baselines
// (boundary rule, pinned mask, progress, cancellation, statistics).

#include "engine/mesh.hpp"
#include "engine/smoother.hpp"
#include "engine/types.hpp"

namespace psm {

// Iteration defaults: neither the papers nor SPEC 4 fix them. These sit in the middle of the
// range where Ev was lowest on fandisk and bunny_small with normal noise of 0.1, 0.3 and 0.5 e
// (measured when this was written; the comparison experiment sweeps the count anyway).
inline constexpr int kDefaultLaplacianIterations = 3;
inline constexpr int kDefaultTaubinIterations = 10;
inline constexpr int kDefaultHcIterations = 10;
inline constexpr double kDefaultLaplacianLambda = 0.5;  ///< SPEC 4: l = 0.5
inline constexpr double kDefaultTaubinLambda = 0.5;     ///< SPEC 4 (Taubin 1995): lambda 0.5
inline constexpr double kDefaultTaubinMu = -0.53;       ///< SPEC 4: mu -0.53
inline constexpr double kDefaultHcAlpha = 0.1;          ///< SPEC 4 (Vollmer et al. 1999): a 0.1
inline constexpr double kDefaultHcBeta = 0.5;           ///< SPEC 4: b 0.5

/// Uniform Laplacian: v_i += lambda L(v_i) per iteration.
struct LaplacianParams : SmootherControl {
  /// Iterations; >= 0 (0 is the identity). Each one shrinks the mesh: the count is the parameter.
  int iterations = kDefaultLaplacianIterations;
  /// Step l, dimensionless, in (0, 1] (1 moves each vertex to its ring's centroid; beyond 1 the
  /// update overshoots and stops being a convex combination of the ring).
  double lambda = kDefaultLaplacianLambda;
};

/// Taubin's lambda/mu filter: per iteration, v += lambda L(v), then v += mu L(v) (two Jacobi
/// passes, the second over the result of the first; one pair = one iteration).
struct TaubinParams : SmootherControl {
  int iterations = kDefaultTaubinIterations;  ///< pairs of passes; >= 0
  /// Shrinking step, in (0, 1].
  double lambda = kDefaultTaubinLambda;
  /// Inflating step, in [-1, 0), with lambda < -mu: the pass-band frequency
  /// k_PB = 1/lambda + 1/mu must be > 0 (Taubin 1995), 0.113 for the defaults.
  double mu = kDefaultTaubinMu;
};

/// HC-Laplacian (Vollmer, Mencl, Mueller 1999), per iteration with o the input positions and q
/// the previous iteration's:
///     p_i = mean_{j in ring(i)} q_j
///     b_i = p_i - (alpha o_i + (1 - alpha) q_i)
///     q_i' = p_i - (beta b_i + (1 - beta) mean_{j in ring(i)} b_j)
/// Vertices kept by rule have p_i = q_i and b_i = 0 (they do not move, so nothing is pushed back).
struct HcParams : SmootherControl {
  int iterations = kDefaultHcIterations;  ///< >= 0
  /// Pull towards the original positions o, in [0, 1] (0: towards the previous iteration only).
  double alpha = kDefaultHcAlpha;
  /// Weight of a vertex's own correction b_i against its ring's mean correction, in [0, 1].
  double beta = kDefaultHcBeta;
};

/// Each smoother reads the mesh at its positions mesh.x/y/z and writes the result to
/// out_x/out_y/out_z (#V each, caller-allocated; they must not overlap each other or the input).
/// Time O(iterations * (V + E)), parallel; extra memory: one position buffer (12 bytes per
/// vertex; taubin 24, hc 36) plus 1 byte per vertex.
/// A vertex with a non-finite result (only possible near the float range limit) keeps its
/// position (counted in BaselineStats::unusable). BaselineStats::mean_edge is 0 (not needed).
/// \throws InvalidInput before any work if a parameter is out of range, the pinned mask or an
///         output has the wrong size, an output overlaps the input, or the view is inconsistent.
/// \throws Cancelled if params.cancel returned true (see SmootherControl::cancel).
BaselineStats laplacian_smooth(const MeshView& mesh, const LaplacianParams& params,
                               Span<Real> out_x, Span<Real> out_y, Span<Real> out_z);
BaselineStats taubin_smooth(const MeshView& mesh, const TaubinParams& params, Span<Real> out_x,
                            Span<Real> out_y, Span<Real> out_z);
BaselineStats hc_smooth(const MeshView& mesh, const HcParams& params, Span<Real> out_x,
                        Span<Real> out_y, Span<Real> out_z);

}  // namespace psm
