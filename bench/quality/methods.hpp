#pragma once
// The methods and variants of the quality experiment (the paper's Figure 6, docs/QUALITY.md):
// one table, one entry per curve. Adding a variant is one entry in methods.cpp.
//
// Every entry runs a smoother on a noisy mesh for iterations 1..n and hands the positions after
// each iteration to a callback, at the cost of n iterations (not 1 + 2 + ... + n): PSM through its
// step API (psm_step), the stateless baselines by chaining one-iteration calls, stateful ones (HC
// keeps the input positions) by reading their output from the progress callback, and NIM, which
// is not iterative, by stepping its parameter instead (the "iteration" axis is a sweep index).

#include "engine/mesh.hpp"
#include "engine/types.hpp"

#include <functional>
#include <string>
#include <vector>

namespace psm::quality {

/// Positions after some iterations; #V each.
struct Positions {
  Span<const Real> x, y, z;
};

/// Receives (iteration in 1..n, positions after that many iterations). Called exactly once per
/// iteration, not necessarily in increasing order; the positions are valid only during the call.
using Emit = std::function<void(int iteration, const Positions& p)>;

/// Runs the method on `noisy` (its own positions are the input) for iterations 1..n.
using Runner = std::function<void(const MeshView& noisy, int n, const Emit& emit)>;

/// The same method called once for n iterations through the engine's public API (the reference
/// the runner must reproduce bitwise); out: #V each.
using Direct = std::function<void(const MeshView& noisy, int n, Span<Real> out_x,
                                  Span<Real> out_y, Span<Real> out_z)>;

/// One curve of the experiment.
struct Variant {
  std::string method;       ///< psm, laplacian, taubin, hc, bilateral, nim, mcf (CSV `method`)
  std::string name;         ///< CSV `variant`; key=value pairs for parameter sweeps
  std::string description;  ///< the parameters in words (docs/QUALITY.md)
  /// The iteration count the method uses without tuning (its engine default); 0 if none.
  int default_iterations = 0;
  /// What the iteration axis means when it is not "iterations" (NIM), else empty.
  std::string axis;
  Runner run;
  Direct direct;
};

/// The comparison: PSM with its defaults and every baseline (SPEC section 4 defaults).
std::vector<Variant> main_table();

/// The calibration sweep of PSM: tau_rel x lambda_rel x kernel x conductance (the iteration
/// count is the curve's axis). Names read "tau=0.5,lambda=0.2,kernel=heat,cond=printed".
std::vector<Variant> sweep_table();

/// Variant::robust at its defaults and its ablations (each part off in turn) and a few settings
/// around the defaults; part of main_table().
std::vector<Variant> robust_entries();

/// The calibration grid of Variant::robust: lambda_factor x back_step x tau_rel, automatic stop
/// off (the iteration count is the curve's axis). Names read "robust:lf=1,back=0.8,tau=0.5".
std::vector<Variant> robust_sweep_table();

/// `mesh` viewed with other positions (same topology); x, y, z: #V each.
MeshView with_positions(const MeshView& mesh, Span<const Real> x, Span<const Real> y,
                        Span<const Real> z);

}  // namespace psm::quality
