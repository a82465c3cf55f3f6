#pragma once
// Synthetic Gaussian noise for the evaluation protocol (SPEC section 3): the noisy inputs the
// smoothers are compared on.

#include <cstdint>

#include "engine/mesh.hpp"
#include "engine/types.hpp"

namespace psm {

/// Where the noise displaces each vertex.
enum class NoiseDirection {
  normal,     ///< along the unit vertex normal, by one N(0, sigma) scalar (default; the protocol
              ///< of later denoising papers). Normal = sum of the incident faces' (b-a) x (c-a),
              ///< i.e. area-weighted, normalised.
  random,     ///< along a uniformly distributed random unit direction, by one N(0, sigma) scalar
  isotropic,  ///< N(0, sigma) independently on x, y and z (so |displacement| has RMS sigma*sqrt 3)
};

struct NoiseParams {
  /// sigma in mean edge lengths of the input mesh (SPEC: sigma = level * e); >= 0.
  double level = 0.1;
  /// Absolute sigma in model units; when > 0 it replaces level * e (level is then ignored).
  double sigma = 0;
  NoiseDirection direction = NoiseDirection::normal;
  /// The random numbers drawn for vertex i are a pure function of (seed, i); any value is valid.
  std::uint64_t seed = 1;
  /// true: vertices on a boundary or non-manifold (kFixedByBoundaryRule) are copied unchanged,
  /// as Boundary::fixed keeps them when smoothing (else the smoothed result's error there is the
  /// noise itself, whatever the method). The others draw the same noise either way.
  bool keep_boundary = false;
};

struct NoiseStats {
  double sigma = 0;      ///< the standard deviation used, model units
  double mean_edge = 0;  ///< e of the input mesh
  Index unchanged = 0;   ///< vertices copied unchanged (isolated, kept boundary, or zero normal
                         ///< under `normal`)
};

/// Writes a noisy copy of the mesh's positions: out = position + noise.
///
/// Vertices used by no face (kIsolated) are copied unchanged under every direction: they are not
/// part of the surface the noise models. Under `normal`, a vertex whose incident face normals sum
/// to zero (e.g. two coincident faces of opposite orientation) is copied unchanged as well.
/// Noise is drawn in double from a counter-based generator (splitmix64 of (seed, i, k), then
/// Box-Muller), so the output does not depend on the thread count or the vertex order of work.
/// out_x/out_y/out_z: #V each, must not overlap mesh.x/y/z. O(V + F), parallel.
/// \throws InvalidInput if an output size differs from #V, outputs overlap the input, a position
///         is not finite, level or sigma is negative or not finite, or the resolved sigma is not
///         finite.
NoiseStats add_noise(const MeshView& mesh, const NoiseParams& params, Span<Real> out_x,
                     Span<Real> out_y, Span<Real> out_z);

}  // namespace psm
