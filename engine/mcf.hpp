#pragma once
// Implicit mean-curvature flow (Desbrun, Meyer, Schroeder, Barr 1999), SPEC section 4: one
// backward-Euler step of dX/dt = Delta X per iteration,
//     (A - dt W) X' = A X,
// with W the cotangent matrix (W_ij = (cot a_ij + cot b_ij) / 2 over the faces on edge ij,
// W_ii = -sum_j W_ij) and A the lumped (barycentric) vertex areas, A_i = 1/3 of the area of the
// faces around i, so that A^-1 W X approximates the Laplace-Beltrami operator of the positions,
// Delta X = -2 H n. Time therefore has units length^2: a sphere of radius r0 follows
// r(t)^2 = r0^2 - 4 t, and dt is given relative to e^2 (e: mean edge length of the input).
// See smoother.hpp for the shared conventions (boundary, pinned, progress, stats).

#include "engine/mesh.hpp"
#include "engine/smoother.hpp"
#include "engine/types.hpp"

#include <cstdint>
#include <optional>

namespace psm {

/// Not fixed by the paper or SPEC 4: with the mild default step, Ev on fandisk and bunny_small
/// (normal noise 0.1 to 0.5 e) kept falling up to 12-40 steps; 20 is the middle of that range.
inline constexpr int kDefaultMcfIterations = 20;
inline constexpr double kDefaultMcfTimeStepRel = 0.01;  ///< SPEC 4: dt = 0.01 e^2

/// How the sparse symmetric positive definite system is solved (Eigen; serial either way).
enum class McfSolver : std::uint8_t {
  ldlt,  ///< sparse Cholesky (Eigen SimplicialLDLT, AMD ordering): exact. Default.
  cg,    ///< conjugate gradients with a Jacobi preconditioner, warm-started at X: for small dt
         ///< the system is close to diagonal and this is much faster on large meshes
};

struct McfParams : SmootherControl {
  /// Backward-Euler steps; >= 0 (0 is the identity).
  int iterations = kDefaultMcfIterations;
  /// Time step relative to e^2: dt = time_step_rel * e^2 (length^2). > 0, finite. The default
  /// 0.01 is a mild step: on fandisk with 0.3 e normal noise, 20 such steps removed about as
  /// much noise as one uniform Laplacian step with l = 0.5.
  double time_step_rel = kDefaultMcfTimeStepRel;
  /// Absolute time step (mesh length^2); overrides time_step_rel. > 0, finite.
  std::optional<double> time_step;
  /// true (default, Desbrun et al.'s flow): W and A are rebuilt from the current positions every
  /// iteration (the semi-implicit linearisation: each step is linear in X'). false: they are
  /// built once from the input and the matrix is factored once (a linear low-pass filter; faster).
  bool update_operator = true;
  McfSolver solver = McfSolver::ldlt;
  /// cg only: stop when |residual| <= cg_tolerance |rhs| per coordinate; in (0, 1).
  double cg_tolerance = 1e-10;
  /// cg only: iteration cap per coordinate and step; >= 1. A step that hits it keeps the
  /// (finite) iterate reached.
  int cg_max_iterations = 1000;
};

/// Implicit mean-curvature flow of the mesh at its positions mesh.x/y/z into out_x/out_y/out_z
/// (#V each, caller-allocated, overlapping neither each other nor the input).
///
/// Kept vertices (isolated, boundary or non-manifold under fixed, pinned) are Dirichlet conditions:
/// their rows are removed and their known positions moved to the right-hand side, so the system
/// is over the moving vertices only.
/// Triangles: obtuse angles keep their (negative) cotangents, since the cotangent matrix is a sum
/// of per-triangle positive semi-definite element matrices for any triangle shape; A - dt W
/// restricted to the moving vertices is then symmetric positive definite and Cholesky applies
/// with no clamping. A degenerate triangle (twice its area <= 1e-6 times its longest edge
/// squared: coincident or collinear corners, or a needle beyond float precision) contributes
/// neither weights nor area. A moving vertex whose faces have no area left is kept for that
/// iteration, as is one whose solution is not finite (counted in BaselineStats::unusable).
/// Time per iteration: O(V + F) assembly (parallel) plus the serial Eigen solve. Cholesky: the
/// AMD ordering once (again only if the set of moving vertices changes), then one numeric
/// factorisation per iteration (once in all when update_operator is false); its cost grows
/// faster than V (fill-in): see bench/bench_baselines.cpp for measured times, and prefer
/// McfSolver::cg on meshes of several 100k vertices. cg: a few sparse products per coordinate.
/// Memory: about 350 bytes per vertex, plus the Cholesky factor.
/// Deterministic (Eigen's sparse solvers are serial; assembly sums in the sorted CSR order).
/// \throws InvalidInput before any work on bad parameters, sizes, overlap or an inconsistent
///         view. \throws Cancelled (see SmootherControl::cancel).
BaselineStats mcf_smooth(const MeshView& mesh, const McfParams& params, Span<Real> out_x,
                         Span<Real> out_y, Span<Real> out_z);

}  // namespace psm
