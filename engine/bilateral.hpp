#pragma once
// Bilateral mesh denoising (Fleishman, Drori, Cohen-Or 2003), SPEC section 4: each vertex moves
// along its normal by a bilateral-weighted mean of its neighbours' offsets above its tangent
// plane, which smooths noise but not the large offsets across a feature edge.
//
// Per iteration, for a movable vertex p with unit normal n (area-weighted face normals of its
// ring at the current positions):
//   neighbourhood N(p): the vertices q != p with |q - p| < rho = radius_factor * sigma_c that are
//                       connected to p through such vertices (a breadth-first search over the
//                       CSR rings that stops at the ball's surface);
//   t = |p - q|, h = (q - p).n,
//   w = exp(-t^2 / (2 sigma_c^2)) exp(-h^2 / (2 sigma_s^2)),
//   p' = p + n sum(w h) / sum(w).
// Defaults (SPEC 4): sigma_c = the length of the shortest edge of p's ring (per vertex),
// rho = 2 sigma_c, sigma_s = the standard deviation of the offsets h over N(p) (per vertex).
// See smoother.hpp for the shared conventions (Jacobi, boundary, pinned, stats).

#include "engine/mesh.hpp"
#include "engine/smoother.hpp"
#include "engine/types.hpp"

#include <optional>

namespace psm {

/// Not fixed by the paper or SPEC 4: the middle of the range where Ev was lowest on fandisk and
/// bunny_small with normal noise of 0.1 to 0.5 e (more iterations round sharp edges).
inline constexpr int kDefaultBilateralIterations = 3;
inline constexpr double kDefaultBilateralRadiusFactor = 2.0;  ///< rho = 2 sigma_c (paper, SPEC 4)

struct BilateralParams : SmootherControl {
  /// Iterations; >= 0. Fleishman et al. iterate the filter a few times; the count is a parameter.
  int iterations = kDefaultBilateralIterations;
  /// Spatial sigma, relative: sigma_c = sigma_c_rel * e for every vertex (e: mean edge length of
  /// the input). Unset (default): per vertex, the shortest nonzero edge of its current ring
  /// (SPEC 4), which adapts to the local sampling. In (0, 8]: the ball of radius_factor *
  /// sigma_c holds O((radius / e)^2) vertices each, so a larger one makes the filter quadratic
  /// in practice (1e6 took 1.2 s on a 6,475-vertex mesh) for a result no smoother.
  std::optional<double> sigma_c_rel;
  /// Range sigma, relative: sigma_s = sigma_s_rel * e. Unset (default): per vertex, the standard
  /// deviation of the offsets h over its neighbourhood (SPEC 4). > 0, finite.
  std::optional<double> sigma_s_rel;
  /// Neighbourhood radius rho in units of sigma_c; > 0, finite, at most 16 (a larger ball makes
  /// the search cost grow with its area without changing the Gaussian's effective support).
  double radius_factor = kDefaultBilateralRadiusFactor;
};

/// Bilateral denoising of the mesh at its positions mesh.x/y/z into out_x/out_y/out_z (#V each,
/// caller-allocated, overlapping neither each other nor the input).
/// Undefined updates keep the vertex (counted in BaselineStats::unusable): a zero normal (ring of
/// zero area), an empty neighbourhood (all ring edges of zero length), or a non-finite result.
/// When sigma_s is 0 (all offsets equal, e.g. a single neighbour) the range weight is taken as
/// its limit, the same for every neighbour. Weights are evaluated relative to the largest one
/// (exponents shifted by their minimum), so they never all underflow.
/// Time O(iterations * V * |N|), parallel; extra memory 24 bytes per vertex plus, per thread,
/// 4 bytes per vertex of search marks. Deterministic: the neighbourhood and its order (BFS over
/// sorted rings) do not depend on the thread count.
/// \throws InvalidInput before any work on bad parameters, sizes, overlap or an inconsistent
///         view. \throws Cancelled (see SmootherControl::cancel).
BaselineStats bilateral_smooth(const MeshView& mesh, const BilateralParams& params,
                               Span<Real> out_x, Span<Real> out_y, Span<Real> out_z);

}  // namespace psm
