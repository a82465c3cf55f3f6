#pragma once
// One cell of the quality experiment: a clean mesh, its noisy copy at one level, and the error
// curve of one variant (methods.hpp) against the clean mesh, iteration by iteration.

#include "bench/quality/methods.hpp"
#include "engine/mesh.hpp"
#include "engine/metrics.hpp"

#include <cstdint>
#include <string>
#include <vector>

namespace psm::quality {

/// Reads a mesh file (io::read_mesh) and builds it. \throws IoError, InvalidInput.
Mesh load_mesh(const std::string& path);

/// The noisy input of one (mesh, level): Gaussian noise of sigma = level * e along the vertex
/// normals (SPEC 3), seeded. x, y, z: #V each; view() is the clean topology at these positions.
struct Noisy {
  std::vector<Real> x, y, z;
  MeshView view(const MeshView& clean) const { return with_positions(clean, x, y, z); }
};
Noisy make_noisy(const MeshView& clean, double level, std::uint64_t seed);

/// Errors of one variant; index = iteration (0: the noisy input, then 1..n).
struct Curve {
  std::vector<double> ev_rel;            ///< Ev / e (e: mean edge of the clean mesh)
  std::vector<double> normal_error_deg;  ///< mean face-normal angle error, degrees
  double smooth_seconds = 0;             ///< wall time in the smoother (evaluation excluded)
  double eval_seconds = 0;               ///< wall time in Evaluator::evaluate
};

/// Runs `v` on `noisy` for iterations 1..n, evaluating each against `clean` (one-sided Hausdorff,
/// which these two metrics do not use, so it is skipped).
/// \throws std::runtime_error if the runner skipped or repeated an iteration.
Curve run_curve(const Variant& v, const Evaluator& clean, const MeshView& noisy, int n);

}  // namespace psm::quality
