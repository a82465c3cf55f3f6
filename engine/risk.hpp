#pragma once
// When to stop smoothing: an unbiased estimate of the error of each iterate of Variant::robust,
// computed from the noisy input alone (no clean reference), so the iteration can end at the
// estimated minimum of the error curve (the curves of paper Fig. 6 and docs/QUALITY.md have one).
//
// Based on: Stein's unbiased risk estimate (C. Stein, "Estimation of the mean of a multivariate
// normal distribution", Ann. Statist. 1981), with a Monte-Carlo divergence in the manner of
// Ramani, Blu and Unser ("Monte-Carlo SURE", IEEE TIP 2008) and Hutchinson's trace estimator
// (1989). Model: the input is y = x + sigma g n, x the unknown clean positions, g_i independent
// N(0, 1), n_i the unit vertex normal. For the iterate y_k (a function of y), the mean squared
// error along the normals, (1/V) sum_i (n_i . (y_k,i - x_i))^2, has the unbiased estimate
//     R_k = (1/V) sum_i (n_i . (y_k,i - y_i))^2 + (2 sigma^2 / V) div_k - sigma^2,
// div_k = sum_i d(n_i . y_k,i) / d(sigma g_i), the divergence of y -> y_k along the normals.
// div_k is estimated with one Rademacher probe p (p_i = +-1 along n_i) as p . J_k p, J_k the
// Jacobian of k iterations with each step's weights held fixed: a robust step is y <- B W y
// (W its normalised eq. 13 weights, B = I - back_step (W - I) its back step), so J_k p is the
// probe pushed through the same linear maps, two sparse products per iteration with the weights
// the step has already computed. (Against a finite-difference divergence of the nonlinear step
// on the 27 noisy meshes of the experiment: median difference 2% at iteration 5, 6% at 40, at
// most 22%; at most 0.05 sigma^2 on R_k. Weights that follow the positions are what it leaves
// out.) The probe's signs are drawn per cell of the input positions (detail::PointCells: the
// cell of e / 16 a vertex is in, from the bounding box's lower corner; fixed seed), not per
// vertex index: the estimate's Monte-Carlo error, and with it where the stop falls and how many
// iterations the normal-filtering stage keeps, is the same for any numbering of the vertices and
// after moving or scaling the mesh (but for a vertex that rounding puts in another cell); a
// rotation draws other signs. (Drawn per index, six random renumberings of fandisk with noise
// 0.3 e kept 4 or 8 normal iterations, 16 in file order, results up to 0.28 e apart, and block
// stopped after 36 to 40 iterations; drawn per bits of the position, the same for every order but
// 4, 8 or 16 after scaling by 2 or 4 or moving by 0.125; drawn per cell, fandisk 16 and block 38
// in file order, six renumberings, scaled by 2, 4 and 3 and moved by 0.125, results at most
// 0.002 e apart.) Vertices in one cell share a sign.

#include "engine/buffer.hpp"
#include "engine/mesh.hpp"
#include "engine/psm.hpp"
#include "engine/types.hpp"

#include <vector>

namespace psm {

/// Tracks R_k along one run of Variant::robust (psm_step after psm_step on the same mesh).
/// Holds about 40 bytes per vertex (28 after release_scratch()), and 32 more where the step's
/// workspace cannot lend them (a mesh of fewer than half as many faces as vertices). A
/// partition of a distributed mesh can run it on its local mesh: risk() is then a mean over its
/// n local vertices (the risk is a sum over vertices divided by n, less sigma^2), so partitions
/// that each counted their own vertices only would combine exactly, as the mean of their risks
/// weighted by their n (the probe is drawn per cell of the tracker's own mesh: its bounding box
/// and mean edge, so a partition draws other signs than the whole mesh does, whatever its local
/// numbering; a cell frame shared by the partitions is not there yet). A partition's local mesh
/// has its halo too, which this class counts: a pinned halo vertex adds no residual but a unit
/// divergence term, as an unmoved vertex does, so its risk is biased by its halo's share (a mask
/// to leave the halo out is not there yet).
class RiskTracker {
public:
  /// `input`: the mesh at its noisy positions (iterate 0; the view must outlive the tracker).
  /// `sigma`: the noise level along the normals, mesh units (estimate_noise_sigma() when unknown),
  /// >= 0 and finite. Normals are those of the input. O(V + F).
  /// \throws InvalidInput if sigma is out of range or the view is inconsistent.
  RiskTracker(const MeshView& input, double sigma);

  double sigma() const { return sigma_; }
  /// R_0, the risk of the input itself: sigma^2 (less for vertices without a normal, whose
  /// noise the model does not see).
  double initial_risk() const;

  /// After one psm_step of Variant::robust on this mesh with workspace `ws` and back step factor
  /// `back_step` (StepParams::back_step), which wrote the iterate x, y, z: pushes the probe through
  /// that step's weights and returns R_k (mesh units^2). Call once per step, in order. Uses the
  /// step's face-record storage in `ws` as scratch (the next step rewrites it first): nothing
  /// else may use `ws` while it runs.
  /// \throws InvalidInput if the sizes differ or ws holds no robust step of this mesh.
  double advance(StepWorkspace& ws, double back_step, Span<const Real> x, Span<const Real> y,
                 Span<const Real> z);

  /// Takes the last advance() back (once): the probe returns to J_{k-1} p, for a caller that
  /// returns the iterate before the step whose risk rose. \throws InvalidInput if there is no
  /// advance() to take back.
  void undo_last();

  /// Frees what advance() works in and undo_last() needs (12 bytes per vertex, 44 without the
  /// workspace's room) for a stage that only reads probe() and risk(); a later advance()
  /// allocates it again. undo_last() then has nothing to take back until the next advance().
  void release_scratch();

  /// J_k p after the steps so far (SoA: x of all vertices, then y, then z; 3 #V). A stage that
  /// follows the iteration (e.g. normal filtering) extends the divergence by pushing this
  /// through its own Jacobian, e.g. by a finite difference, and hands the result to risk().
  Span<const Real> probe() const { return probe_; }
  /// R of the output x, y, z of any map of the input whose Jacobian applied to the probe p is
  /// `jp` (SoA, 3 #V): the same estimate advance() returns, for a stage after the iteration.
  /// \throws InvalidInput if the sizes differ.
  double risk(Span<const Real> x, Span<const Real> y, Span<const Real> z,
              Span<const Real> jp) const;

private:
  MeshView mesh_;
  double sigma_ = 0;
  std::vector<float> normal_;  // 3 #V, unit (zero where there is none)
  Buffer<Real> probe_;    // 3 #V: J_k p, p_i = +-1 along n_i at k = 0
  // advance()'s memory, sized by it (release_scratch() frees it):
  Buffer<Point4> packed_;        // #V: J_{k-1} p packed (the kernels' input)
  Buffer<Point4> packed_front_;  // #V: W J_{k-1} p packed (before the back step)
  Buffer<Real> previous_;        // 3 #V: J_{k-1} p (for undo_last)
  bool can_undo_ = false;
  std::vector<float> sign_;    // #V: p_i (0: no normal)
  Index probed_ = 0;           // vertices with p_i != 0
};

}  // namespace psm
