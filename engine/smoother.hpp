#pragma once
// What the baseline smoothers (laplacian.hpp, bilateral.hpp, nim.hpp, mcf.hpp) share: the
// controls every one of them takes (boundary rule, pinned mask, progress, cancellation), the
// statistics every one returns, and the entry-point checks and Jacobi driver they run on.
//
// Conventions, identical for every baseline and for psm::smooth (psm.hpp):
//  - Jacobi: iteration k reads only the positions of iteration k and writes a second buffer, sums
//    run in the fixed (sorted) CSR order and reductions are order-free, so results are bitwise
//    identical for any thread count.
//  - Lengths are relative to e, the mean edge length of the input (mean_edge_length()), computed
//    once before the first iteration; absolute values, when given, override the relative ones.
//  - Vertices kept in place by rule: isolated vertices (always), boundary and non-manifold
//    vertices under Boundary::fixed (the default; kFixedByBoundaryRule), and pinned vertices.
//    They still serve as neighbours.
//  - Every vertex and face keeps its index; nothing non-finite is ever written: a vertex whose
//    update is undefined (no neighbourhood, zero normal, non-finite result) keeps its position
//    and is counted in BaselineStats::unusable.

#include "engine/mesh.hpp"
#include "engine/psm.hpp"  // Boundary, shared with the PSM smoother
#include "engine/types.hpp"

#include <chrono>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

namespace psm {

/// Controls common to every baseline smoother (each method's parameter struct derives from it).
struct SmootherControl {
  /// Boundary::fixed (default): vertices on a boundary edge, and non-manifold ones, keep their
  /// positions.
  /// Boundary::free: they follow the method's update like interior vertices (over whatever
  /// neighbourhood they have, which pulls open boundaries inward).
  Boundary boundary = Boundary::fixed;
  /// Optional per-vertex mask, empty or #V entries: a nonzero entry pins the vertex (it keeps its
  /// position; it still serves as a neighbour of others). Not copied: must outlive the call.
  Span<const std::uint8_t> pinned;
  /// Called on the calling thread after each iteration with the number of iterations done (1..n)
  /// and the seconds elapsed since the call started. Optional.
  std::function<void(int iteration, double elapsed_seconds)> progress;
  /// Polled on the calling thread before each iteration; returning true stops: the function then
  /// throws psm::Cancelled, with the outputs holding the positions of the last completed
  /// iteration (the input if none). Optional.
  std::function<bool()> cancel;
};

/// What a baseline smoother did.
struct BaselineStats {
  int iterations_run = 0;
  double max_displacement = 0;  ///< max over vertices of |out - in|, mesh units
  double seconds = 0;           ///< wall time of the call (validation included)
  /// e, the mean edge length of the input, for the methods with length parameters (bilateral,
  /// nim, mcf); 0 for laplacian, taubin and hc, whose parameters are dimensionless.
  double mean_edge = 0;
  Index fixed_vertices = 0;  ///< kept by rule: isolated, boundary or non-manifold (fixed), pinned
  /// Vertex-iterations in which a movable vertex kept its position because its update was
  /// undefined (see each method: empty neighbourhood, zero normal, zero area, non-finite result).
  std::uint64_t unusable = 0;
};

namespace detail {

// ---- internal: the entry-point checks and the driver of the baselines ------------------------
// Not part of the user API (they are declared here so that every baseline .cpp shares one copy).

/// v in its shortest form that reads back as v ("0.5", "1e+30", "inf"), for messages (not
/// to_string's six fixed decimals).
std::string num(double v);
using psm::check_view;  // mesh.hpp
/// InvalidInput unless out_x/y/z have #V elements and overlap neither each other nor the input.
void check_outputs(const char* who, const MeshView& mesh, Span<Real> out_x, Span<Real> out_y,
                   Span<Real> out_z);
/// The same against explicit input positions x, y, z (psm_step reads positions other than the
/// view's): out_* have nv elements and overlap neither each other nor x, y, z.
void check_outputs(const char* who, std::size_t nv, Span<const Real> x, Span<const Real> y,
                   Span<const Real> z, Span<Real> out_x, Span<Real> out_y, Span<Real> out_z);
/// check_view, iterations >= 0, a known boundary rule, the pinned mask's size, and finite input
/// positions (O(V), parallel): everything common, before any work.
void check_common(const char* who, const MeshView& mesh, int iterations,
                  const SmootherControl& control);
/// InvalidInput unless v lies in the interval from lo to hi, each end closed unless marked open
/// (the message prints it as "[lo, hi)" etc.). NaN always fails.
void check_range(const char* who, const char* name, double v, double lo, double hi,
                 bool open_lo = false, bool open_hi = false);
/// InvalidInput unless v > 0 and finite.
void check_positive(const char* who, const char* name, double v);

/// max over vertices of |out - mesh position|, mesh units (parallel; max is order-free).
double max_displacement(const MeshView& mesh, Span<const Real> ox, Span<const Real> oy,
                        Span<const Real> oz);

/// #V flags, 1 for every vertex kept by rule (isolated, kFixedByBoundaryRule under fixed, pinned);
/// `fixed` receives their count.
std::vector<std::uint8_t> keep_mask(const MeshView& mesh, const SmootherControl& control,
                                    Index& fixed);

/// One Jacobi iteration: reads x, y, z (iteration k), writes ox, oy, oz (iteration k + 1; never
/// aliasing x, y, z). Returns the number of movable vertices it had to keep (unusable).
using JacobiStep = std::function<std::uint64_t(int k, const Real* x, const Real* y, const Real* z,
                                               Real* ox, Real* oy, Real* oz)>;

/// Runs `iterations` steps with double buffering so that the last one writes into out_x/y/z,
/// honouring control.cancel and control.progress, and fills iterations_run, unusable,
/// max_displacement and seconds of `stats` (t0: when the call started). iterations == 0 copies
/// the input.
void run_jacobi(const MeshView& mesh, int iterations, const SmootherControl& control,
                Span<Real> out_x, Span<Real> out_y, Span<Real> out_z, const JacobiStep& step,
                std::chrono::steady_clock::time_point t0, BaselineStats& stats);

}  // namespace detail
}  // namespace psm
