#pragma once
// PSM: the probabilistic anisotropic smoother of El Ouafdi, Ziou and Krim, "A smart stochastic
// approach for manifolds smoothing" (SGP 2008), Algorithm 1 with eqs. 3, 10, 13, 14 and 15, as
// fixed by SPEC section 1.
//
// One iteration (Jacobi): from the current positions, estimate normals, principal curvatures and
// directions (curvature.hpp); build the per-vertex metric Q = e1 e1^T / G(k1) + e2 e2^T / G(k2)
// + N N^T (inverse of the diffusion tensor, eq. 3, conductance eq. 15) and the area weights alpha
// (eq. 10); move every vertex to the weighted mean of its closed ring (eqs. 13, 14):
//     v_i' = sum_{j in V_i*} w_ij v_j,  w_ij = alpha_j exp(-Q_i(v_j - v_i) / 4 tau) / (sum ...).
// Jacobi on purpose: the paper's Algorithm 1 reads as in-place (Gauss-Seidel), but then the result
// depends on the vertex order and on how threads split it. Here iteration k reads only the
// positions of iteration k and writes a second buffer, so the output is bitwise identical for any
// thread count (and equal to the serial reference).
//
// Variant::paper: every new position is a convex combination of the old ring (positive weights
// summing to 1): no vertex leaves its ring's convex hull, for any tau (the paper's unconditional
// stability). Variant::robust's back step (v - mu (W v - v), an extrapolation) and its
// normal-filtering stage are not convex combinations: a vertex may leave its ring's hull there.

#include "engine/mesh.hpp"
#include "engine/types.hpp"

#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <vector>

namespace psm {

/// Which smoother. `paper` stays the method exactly as SPEC 1.
enum class Variant : std::uint8_t {
  paper,   ///< SPEC section 1: the paper's eqs. 3, 10, 13, 14, 15, Rusinkiewicz curvature
  /// Beyond the paper (issue 8): the paper's iteration with (a) lambda re-estimated every
  /// iteration from robust statistics of the current curvature field (lambda_factor), (b) a
  /// Taubin-style back step with the iteration's own anisotropic weights against shrinkage
  /// (back_step), (c) optionally, curvature read on a mollified copy (mollify), and (d) an
  /// automatic stop (stop: by default at the minimum of an unbiased estimate of the error,
  /// risk.hpp). Kernel heat only.
  robust,
};

/// The transition kernel of eq. 13.
enum class Kernel : std::uint8_t {
  heat,   ///< exp(-Q / 4 tau): heat-kernel asymptotics of eq. 5 (Q is a squared distance); tau in
          ///< length^2. Default.
  paper,  ///< exp(-Q^2 / 4 tau): eq. 13 as printed (squares the quadratic form); tau in length^4
};

/// The conductance G of eq. 15, applied to each principal curvature.
enum class Conductance : std::uint8_t {
  printed,     ///< G(s) = 1 if |s| <= lambda, else 1 / (1 + (s/lambda)^2) (eq. 15). Default.
  continuous,  ///< G(s) = 1 / (1 + (s/lambda)^2) everywhere (no jump at |s| = lambda)
};

/// What happens at vertices on a boundary edge (Mesh kBoundary) and at non-manifold vertices
/// (kNonManifold; together kFixedByBoundaryRule).
enum class Boundary : std::uint8_t {
  fixed,  ///< both keep their positions. Default.
  free,   ///< both move by the same formula, boundary vertices with an isotropic metric (Q = I)
};

inline constexpr int kDefaultIterations = 8;      ///< SPEC 1 (paper Table 1 uses 6 on fandisk)
inline constexpr double kDefaultTauRel = 0.5;     ///< SPEC 1 starting default
inline constexpr double kDefaultLambdaRel = 0.2;  ///< SPEC 1 starting default
inline constexpr double kDefaultLambdaFactor = 1.4;       ///< Variant::robust: lambda / median |k|
inline constexpr double kDefaultBackStep = 0.9;           ///< Variant::robust: Taubin mu magnitude
inline constexpr int kDefaultMollify = 0;                 ///< Variant::robust: umbrella steps
inline constexpr double kDefaultStopRatio = 0.9;   ///< Variant::robust: stop threshold
/// Variant::robust: most normal iterations of its normal-filtering stage (see SmoothParams).
inline constexpr int kDefaultNormalFilterMax = 32;
/// Normal filtering (normal_filter.hpp), dimensionless range scale: about 11 degrees between
/// neighbouring face normals. Lowest mean normal error over the meshes and noise levels of
/// docs/QUALITY.md among 0.15, 0.2, 0.25, 0.3 with the risk-chosen count (research probe; the
/// experiment's row robust shows the result).
inline constexpr double kDefaultNormalSigmaS = 0.2;
/// Normal filtering: vertex iterations fitting the positions to the filtered normals.
inline constexpr int kDefaultVertexIterations = 10;
inline constexpr int kDefaultRobustMaxIterations = 40;    ///< Variant::robust: `iterations` cap

/// How Variant::robust decides when to stop (SmoothParams::stop); `iterations` is then a maximum.
enum class StopRule : std::uint8_t {
  /// Default. Stop at the first iterate whose estimated error is larger than the previous one's,
  /// and return the previous one: the error is Stein's unbiased risk estimate of the mean squared
  /// error along the normals (risk.hpp), for the noise level noise_sigma (estimated from the input
  /// by estimate_noise_sigma(), noise_level.hpp, when unset). On the experiment of
  /// docs/QUALITY.md it stops early on scans at low noise and late on CAD parts, as the oracle
  /// does (bunny_small 0.1 e: 4 against the oracle's 3; fandisk 0.3 e: 40 against 40), and too
  /// early on unevenly sampled CAD at high noise (casting 0.5 e: 12 against 34-40). Costs two
  /// sparse products per iteration (about +15% on a robust iteration, 1.2M vertices, 1 thread),
  /// one noise estimate (about one paper iteration) and about 40 bytes per vertex (the tracker,
  /// risk.hpp). Also runs the normal-filtering stage (SmoothParams::normal_filter_max).
  risk,
  /// Stop once the back step undoes more than stop_ratio of what it could (see stop_ratio).
  back_ratio,
  none,  ///< always `iterations`
};

/// Whether smooth() renumbers the vertices for memory locality while it works (engine/reorder.hpp;
/// the output is in the caller's order either way).
enum class Reorder : std::uint8_t {
  automatic,  ///< when the input's order is poor (over 20% of ring neighbours more than 16384
              ///< indices apart, 65536 vertices or more): a shuffled scan runs about 4x faster.
              ///< Default. The renumbered copy of the mesh is held while smoothing: `psm
              ///< smooth -n 4 --stop none` of a shuffled 1.2M-vertex scan peaked at 880 MB,
              ///< 579 MB in its scanner order (about 250 bytes per vertex more).
  never,
  always,
};

/// Parameters of smooth(). Units are relative to e, the mean edge length of the input mesh
/// (computed once, before the first iteration), so the defaults fit any scale; the absolute
/// fields, when set, override the relative ones (to reproduce the paper's absolute values).
struct SmoothParams {
  /// n in Algorithm 1; >= 0 (0 is the identity). The error falls, reaches a minimum, then grows
  /// (paper Fig. 6): the count is a real parameter. Variant::robust with its automatic stop: a
  /// maximum; set it to kDefaultRobustMaxIterations (40, what `psm smooth` uses), since the
  /// default 8 is the paper's count and too few for robust on CAD parts.
  int iterations = kDefaultIterations;
  /// Diffusion time, relative: tau = tau_rel * e^2 (kernel heat) or tau_rel * e^4 (kernel paper,
  /// whose tau has units length^4). > 0, finite.
  double tau_rel = kDefaultTauRel;
  /// Feature threshold on |k1|, |k2| (eq. 15), relative: lambda = lambda_rel / e. > 0, finite.
  double lambda_rel = kDefaultLambdaRel;
  /// Absolute tau (mesh length^2, or length^4 with kernel paper); overrides tau_rel. > 0, finite.
  std::optional<double> tau;
  /// Absolute lambda (1 / mesh length); overrides lambda_rel. > 0, finite.
  std::optional<double> lambda;
  Variant variant = Variant::paper;
  Kernel kernel = Kernel::heat;
  Conductance conductance = Conductance::printed;
  Boundary boundary = Boundary::fixed;
  // ---- Variant::robust only (ignored by Variant::paper) ----
  /// Data-driven lambda: every iteration, lambda = lambda_factor * median over the moving
  /// vertices of max(|k1|, |k2|) of the current mesh (lambda_rel and lambda are ignored). Noise
  /// sets the median, so a fixed fraction of the vertices counts as "feature" whatever the noise
  /// level and the scale; on a scan most detail falls under lambda instead of all of it counting
  /// as features (the paper's fixed lambda_rel / e does that on scans), and lambda falls as the
  /// noise goes. Dimensionless; >= 0, finite; 0: off (the fixed lambda of lambda_rel / lambda, as
  /// the paper). lambda is floored at 1e-3 / e (a plane: median 0).
  double lambda_factor = kDefaultLambdaFactor;
  /// Back step (Taubin 1995 lambda|mu with lambda = 1): after each step, v <- v - back_step *
  /// (W v - v) with the same normalised weights W of that step; it undoes the low-frequency part
  /// of the step (shrinkage) and leaves the high-frequency part removed. Dimensionless, in
  /// [0, 1); 0: off.
  double back_step = kDefaultBackStep;
  /// Curvature (and the metric) read on a mollified copy: this many uniform umbrella steps of
  /// factor 0.5 applied to the current positions before the curvature estimate; the weights and
  /// the update still use the current positions. In [0, 10]; 0: off.
  int mollify = kDefaultMollify;
  /// Variant::robust: how smoothing ends (StopRule). Default StopRule::risk.
  StopRule stop = StopRule::risk;
  /// StopRule::risk: the noise level, absolute (mesh units, standard deviation along the
  /// normals); unset: estimate_noise_sigma() of the input. >= 0, finite (0: the input is clean,
  /// and smoothing stops at once).
  std::optional<double> noise_sigma;
  /// StopRule::back_ratio: smoothing ends after the first iteration whose back step moves the
  /// vertices back by more than stop_ratio of what it could, b > stop_ratio * back_step * f (f, b:
  /// mean vertex displacement of the forward and of the back step), or whose forward step moves
  /// nothing; `iterations` is then a maximum. Why: the back step applies the same weights W to
  /// the forward result, so it undoes the low frequencies of the forward step and not the high
  /// ones; while noise (high frequency) is being removed b << back_step * f, and b/(back_step f)
  /// tends to 1 once only the shape itself is moving (which is then eroded). Self-normalised: no
  /// length, curvature or noise level enters. Needs back_step > 0 (else never fires). Weakest at
  /// low noise on coarse scans (stops late) and on CAD at high noise (early), which is why
  /// StopRule::risk is the default. Dimensionless, in [0, 1]; 0: off (always `iterations`).
  double stop_ratio = kDefaultStopRatio;
  /// StopRule::risk: after the iteration stops, a normal-filtering stage (normal_filter.hpp:
  /// face normals of the result filtered bilaterally, the vertices fitted to them by
  /// kDefaultVertexIterations fit iterations), its count of normal iterations chosen by the same
  /// risk estimate: the counts 1, 2, 4, 8, 16, 32, ... (up to this maximum, which is tried
  /// last) are tried in turn and the last one before the risk rises is kept, 0 (no stage) if the
  /// first already raises it. Why: PSM's weights average the noise on the flat faces next to a
  /// sharp edge with little regard to which side they are on, which leaves normal noise there
  /// that the range weight of a normal filter removes (fandisk at 0.3 e: 4.43 -> 2.37 degrees,
  /// tests/normal_filter_test.cpp); on scans the filter would flatten fine detail, which the
  /// risk sees and declines. The stage's divergence is the tracker's probe pushed through it by
  /// a finite difference (one more run of the stage on the result perturbed by 0.05 sigma along
  /// the probe). Cost: each candidate is two filter runs and two fits (docs/PERFORMANCE.md).
  /// In [0, 200]; 0: off. Other stop rules run no stage.
  int normal_filter_max = kDefaultNormalFilterMax;
  /// The stage's range scale on normal differences (NormalFilterParams::sigma_s); > 0, finite.
  double normal_sigma_s = kDefaultNormalSigmaS;
  /// Memory-locality renumbering while smoothing. A renumbered run sums each ring in another
  /// order, so its result differs from a run without in the last bits (it stays independent of
  /// the thread count: the decision depends on the mesh only).
  Reorder reorder = Reorder::automatic;
  /// Optional per-vertex mask, empty or #V entries: a nonzero entry pins the vertex (it keeps its
  /// position; it still serves as a neighbour of others). Not copied: must outlive the call.
  Span<const std::uint8_t> pinned;
  /// Called on the calling thread after each iteration with the number of iterations done (1..n)
  /// and the seconds elapsed since smooth() started. Optional.
  std::function<void(int iteration, double elapsed_seconds)> progress;
  /// Polled on the calling thread before each iteration; returning true stops smoothing: smooth()
  /// then throws psm::Cancelled, with out_x/y/z holding the positions of the last completed
  /// iteration (the input if none). Optional.
  std::function<bool()> cancel;
};

/// The parameters `psm smooth` runs by default: Variant::robust, at most
/// kDefaultRobustMaxIterations iterations, stopped by the risk estimate, then the
/// normal-filtering stage (SmoothParams{} is the paper's method with its 8 iterations).
inline SmoothParams robust_params() {
  SmoothParams p;
  p.variant = Variant::robust;
  p.iterations = kDefaultRobustMaxIterations;
  return p;
}

/// What smooth() did.
struct SmoothStats {
  int iterations_run = 0;
  double max_displacement = 0;  ///< max over vertices of |out - in|, mesh units
  double seconds = 0;           ///< wall time of smooth() (validation included)
  double mean_edge = 0;         ///< e, mean edge length of the input
  double tau = 0;               ///< absolute tau used
  double lambda = 0;            ///< absolute lambda used
  /// Kept by rule: isolated, boundary or non-manifold (under fixed), pinned.
  Index fixed_vertices = 0;
  /// Vertex-iterations in which a vertex kept its position because its estimate was unusable
  /// (no ring area, zero normal, non-finite curvature, metric or result).
  std::uint64_t unusable = 0;
  /// Variant::robust: lambda of the last iteration (absolute, 1 / mesh length); `lambda` above
  /// is then that of the first. 0 for Variant::paper.
  double last_lambda = 0;
  /// Variant::robust: true if the stop rule ended smoothing before `iterations` (StopRule::risk:
  /// iterations_run is then the iterate returned, one before the one whose risk rose).
  bool stopped = false;
  /// Variant::robust with StopRule::risk: the noise level used (params.noise_sigma or the
  /// estimate), mesh units; 0 otherwise.
  double noise_sigma = 0;
  /// Variant::robust with StopRule::risk: the normal iterations of the normal-filtering stage
  /// (0: the stage declined, or it is off).
  int normal_iterations = 0;
  /// The input's interior edges whose two faces are wound the same way (orientation.hpp);
  /// smooth() worked on consistent_orientation(), which reversed `reoriented_faces` faces and
  /// found `nonorientable_parts` patches with no consistent winding. Positions only come back:
  /// the caller's faces stay as given.
  Index misoriented_edges = 0;
  Index reoriented_faces = 0;
  Index nonorientable_parts = 0;
};

/// Smooths the mesh at its positions mesh.x/y/z, writing the result to out_x/out_y/out_z
/// (#V each, caller-allocated; they must not overlap each other or mesh.x/y/z). Every vertex and
/// face keeps its index; isolated vertices stay where they are; nothing non-finite is written.
/// A mesh without faces or with zero mean edge length is copied unchanged.
/// Time O(iterations * (V + F)); extra memory about 275 bytes per vertex on a closed manifold
/// mesh (64 per face, 64 + 32 + 16 per vertex, 4 per CSR entry, one 12-byte position buffer);
/// Variant::robust keeps no metric records of its own (32 per vertex less: they live in the
/// frames' storage once the curvature is done, its forward result in the face records', or in
/// 28 bytes per vertex of its own on a mesh of fewer than 0.44 faces per vertex) and adds
/// 48 per vertex (curvature records, |k| samples, self weights), with StopRule::risk its tracker
/// and normal-filtering stage (peak of `psm smooth` on a 1.2M-vertex scan, everything included:
/// about 545 bytes per vertex, docs/PERFORMANCE.md). Faces wound against their neighbours
/// (misoriented_edges, orientation.hpp) are smoothed as consistent_orientation() winds them: a
/// second Mesh of that winding (about 190 bytes per vertex more) for the run; counting them is
/// one O(V + E) pass (about 5 ms at 1.2M vertices, 2 threads).
/// Parallel (TBB); the result does not depend on the thread count.
/// \throws InvalidInput before any work if a parameter is out of range, an output or the pinned
///         mask has the wrong size, an output overlaps the input, or the view is inconsistent.
/// \throws Cancelled if params.cancel returned true (see SmoothParams::cancel).
SmoothStats smooth(const MeshView& mesh, const SmoothParams& params, Span<Real> out_x,
                   Span<Real> out_y, Span<Real> out_z);

// ---- lower level: one iteration with explicit inputs -----------------------------------------

/// Absolute parameters of one iteration (what SmoothParams resolves to for a given mean edge).
struct StepParams {
  double tau = 0;        ///< > 0; length^2 (heat) or length^4 (paper)
  double lambda = 0;     ///< > 0; 1 / length
  double mean_edge = 0;  ///< > 0; e of the input: sets the kernels' internal length unit (a power
                         ///< of two near e, so float arithmetic is scale-free); keep it fixed
                         ///< across the iterations of one smoothing
  Variant variant = Variant::paper;
  Kernel kernel = Kernel::heat;
  Conductance conductance = Conductance::printed;
  Boundary boundary = Boundary::fixed;
  // Variant::robust (see SmoothParams): lambda above is used only if lambda_factor is 0.
  double lambda_factor = kDefaultLambdaFactor;  ///< >= 0 (0: the fixed lambda above)
  double back_step = kDefaultBackStep;          ///< [0, 1)
  int mollify = kDefaultMollify;                ///< [0, 10]
};

/// tau and lambda for mean edge length `mean_edge` (> 0).
/// \throws InvalidInput if the parameters are out of range (same checks as smooth()).
StepParams resolve_step_params(const SmoothParams& params, double mean_edge);

/// Scratch of psm_step for one mesh: face records, frames, metric, packed positions, alpha. Sized
/// on first use and reused (no allocation in later steps of the same mesh). Not thread-safe: one
/// per caller.
class StepWorkspace {
public:
  StepWorkspace();
  ~StepWorkspace();
  StepWorkspace(StepWorkspace&&) noexcept;
  StepWorkspace& operator=(StepWorkspace&&) noexcept;
  struct Impl;
  Impl& impl() { return *impl_; }

private:
  std::unique_ptr<Impl> impl_;
};

/// Counts of one step.
struct StepStats {
  Index unusable = 0;  ///< vertices kept because their estimate was unusable (see SmoothStats)
  /// Variant::robust: the lambda this step used (absolute, 1 / mesh length) and the mean over
  /// vertices of |o - v| (mesh units; summed in fixed chunks in order: thread-count independent).
  /// 0 for Variant::paper (not computed there).
  double lambda = 0;
  double mean_displacement = 0;
  /// Mean vertex displacement of the forward step and of the back step (mesh units; both 0
  /// without a back step): the automatic stop's inputs.
  double forward_displacement = 0, back_displacement = 0;
};

/// Whether StopRule::back_ratio of Variant::robust ends smoothing after a step with these stats
/// (`mean_edge`: e of the input). Always false for Variant::paper, another rule or
/// stop_ratio == 0. (StopRule::risk needs the history of the run: RiskTracker, risk.hpp.)
bool auto_stop(const SmoothParams& params, const StepStats& step, double mean_edge);

/// One PSM iteration (Algorithm 1, one pass of the outer loop): reads x, y, z (#V each, the
/// positions of iteration k; topo.x/y/z are not read), writes ox, oy, oz (#V each, iteration k+1;
/// must not overlap x, y, z). `pinned`: empty or #V entries (nonzero: vertex kept).
/// A partition of a distributed mesh runs this on its local mesh (its own vertices and a halo),
/// with the halo's vertices pinned, then takes its own vertices' results. What an own vertex's
/// result reads: Variant::paper, positions up to 2 rings away (its ring's positions and areas,
/// the vertex normals of its faces' corners for its curvature), so a halo of 2 rings gives the
/// single-domain result (to the last bits: the local numbering orders each ring's sums).
/// Variant::robust's back step also reads the forward results of
/// its ring, which a pinned vertex does not move: a halo of 3 + mollify rings (each mollifying
/// umbrella step reads one ring more), of which the first ring is not pinned (its forward
/// results computed too), gives it; and its lambda is a median over
/// the whole mesh, which a partition estimates from its own vertices only (pass the global value
/// through lambda_factor 0 and lambda to reproduce it). StepStats means count every local vertex,
/// halo included.
/// Variant::robust: one robust iteration (lambda from this step's own curvature field, forward
/// and back step); the automatic stop is the caller's (auto_stop() on the returned stats). The
/// faces' winding as given (smooth() makes it consistent first: orientation.hpp).
/// \throws InvalidInput on wrong sizes or non-positive tau / lambda / mean_edge (O(1) checks).
StepStats psm_step(const MeshView& topo, const StepParams& params,
                   Span<const std::uint8_t> pinned, Span<const Real> x, Span<const Real> y,
                   Span<const Real> z, Span<Real> ox, Span<Real> oy, Span<Real> oz,
                   StepWorkspace& ws);

/// Normalised weights of eq. 13 at the mesh's own positions (the first iteration of smooth()
/// with these parameters), for every vertex's closed ring.
struct RingWeights {
  std::vector<Real> self;      ///< #V: w_ii
  std::vector<Real> neighbor;  ///< #E2, CSR slot s of mesh.vv (ring of i: vv_offsets[i..i+1))
};
/// A kept vertex (isolated, boundary or non-manifold under `fixed`, pinned, unusable estimate) has
/// w_ii = 1 and zero neighbour weights. Otherwise every weight is >= 0, w_ii > 0, and they sum
/// to 1 (to float rounding). O(V + F). The mesh's winding as given: smooth() first winds faces
/// reversed against their neighbours consistently (orientation.hpp), which this and psm_step
/// leave to the caller (oriented_triangles(consistent_orientation(mesh))).
/// \throws InvalidInput as smooth() (iterations is ignored).
RingWeights ring_weights(const MeshView& mesh, const SmoothParams& params);

}  // namespace psm
