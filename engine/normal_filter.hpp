#pragma once
// Normal filtering: bilateral filtering of the face normals, then the vertices fitted to the
// filtered normals. Variant::robust runs it after its iteration (the count of normal iterations
// chosen by the risk estimate, psm.hpp SmoothParams::normal_filter_max); it also runs alone.
//
// Based on: Zheng, Fu, Au, Tai, "Bilateral normal filtering for mesh denoising" (IEEE TVCG 2011),
// local iterative scheme; vertex update of Sun, Rosin, Martin, Langbein, "Fast and effective
// feature-preserving mesh denoising" (IEEE TVCG 2007) in its centroid form.
//   filter (per normal iteration, Jacobi), for face f with unit normal n_f, centroid c_f, area A_f
//   on the input positions (fixed during the filter), over the faces g != f sharing a vertex
//   with f:
//     n_f' = normalize(A_f n_f + sum_g A_g exp(-|c_f - c_g|^2 / (2 sigma_c^2))
//                                        exp(-|n_f - n_g|^2 / (2 sigma_s^2)) n_g)
//   sigma_c: the mean distance between the centroids of such neighbouring faces (one value for
//   the mesh); sigma_s: a dimensionless scale on normal differences (0 .. 2).
//   fit (per vertex iteration, Jacobi), for a movable vertex v over its faces f with a nonzero
//   filtered normal (m of them), c_f the centroid at the current positions:
//     x_v' = x_v + (1 / m) sum_f n_f (n_f . (c_f - x_v))
// The range weight keeps the normals of the two sides of a sharp edge apart, so the fitted
// surface keeps the edge; smooth detail whose normals differ by less than sigma_s between
// neighbouring faces is averaged away, which is why Variant::robust lets the risk estimate
// choose how many normal iterations a mesh gets (none on most scans).
//
// Kernels are functions of explicit inputs over a face or vertex range (a partition of a
// distributed mesh can run them unchanged, with its halo faces and vertices present).

#include "engine/buffer.hpp"
#include "engine/mesh.hpp"
#include "engine/psm.hpp"
#include "engine/smoother.hpp"
#include "engine/types.hpp"

#include <memory>
#include <utility>
#include <vector>

namespace psm {

// kDefaultNormalSigmaS, kDefaultVertexIterations: psm.hpp (SmoothParams uses them too).
/// Normal iterations of normal_filter_smooth() (the stage of Variant::robust chooses its own).
inline constexpr int kDefaultNormalIterations = 20;

struct NormalFilterParams : SmootherControl {
  /// Normal iterations (the filter above); >= 0 (0: positions unchanged).
  int normal_iterations = kDefaultNormalIterations;
  /// Vertex iterations fitting the positions to the filtered normals; >= 0.
  int vertex_iterations = kDefaultVertexIterations;
  /// Range scale on |n_f - n_g| (unit normals); > 0, finite.
  double sigma_s = kDefaultNormalSigmaS;
};

/// For every face, the other faces sharing a vertex with it (CSR; those around its first corner,
/// then around its second without the first, then around its third without the other two).
/// A vertex with more than 128 faces is no path: its fan would make every ring of the fan as
/// large as the fan (quadratic); faces across an edge are still reached through the edge's other
/// end.
/// About 52 bytes per face on a closed manifold mesh (resident; `faces` keeps the address space
/// of an upper bound, about 1.5 times that, whose pages past the rings are never touched).
/// Depends on the topology only: the filters of several position sets over one mesh share it.
struct FaceRings {
  Buffer<Index> offsets;  ///< #F + 1
  Buffer<Index> faces;    ///< offsets[#F]
};
/// O(F), parallel, deterministic; a scratch of a few MB while it runs (at most 100 MB, with
/// 128-face fans everywhere). \throws InvalidInput on an inconsistent view, or if the rings add
/// up to more than 2^32 entries.
FaceRings face_rings(const MeshView& mesh);

/// The filter state over one set of input positions: face centroids and areas (fixed), sigma_c,
/// and the current normals. About 40 bytes per face, plus its FaceRings (shared) and the fit's
/// work buffer. Copyable; no global state.
class NormalFilter {
public:
  /// `mesh` supplies the topology (must outlive the object); x, y, z (#V, finite) the positions
  /// the faces are measured on. O(V + F), parallel. \throws InvalidInput on a bad sigma_s or
  /// sizes that differ from the mesh.
  NormalFilter(const MeshView& mesh, Span<const Real> x, Span<const Real> y, Span<const Real> z,
               double sigma_s);
  /// The same with the face rings of `mesh` given (shared by other filters of the mesh).
  NormalFilter(const MeshView& mesh, std::shared_ptr<const FaceRings> rings, Span<const Real> x,
               Span<const Real> y, Span<const Real> z, double sigma_s);

  /// Runs `count` more normal iterations (>= 0).
  void filter(int count);
  int normal_iterations() const { return done_; }
  double sigma_c() const { return sigma_c_; }
  /// Unit filtered normal of face f (zero for a face of zero area whose neighbours have none).
  const float* normal(Index f) const { return normal_.data() + 3 * std::size_t(f); }

  /// Fits positions to the current normals: `iterations` Jacobi vertex iterations starting from
  /// x0, y0, z0 (#V; the positions this object was built on, or others over the same mesh),
  /// result in ox, oy, oz (not overlapping the inputs or each other). A vertex with keep[v] != 0
  /// (keep empty or #V) or no face with a normal stays where it is. Uses a work buffer of 28
  /// bytes per vertex, kept for the next call, and the filter's scratch (3 floats per face).
  void fit(int iterations, Span<const std::uint8_t> keep, Span<const Real> x0,
           Span<const Real> y0, Span<const Real> z0, Span<Real> ox, Span<Real> oy, Span<Real> oz);
  /// Hands the scratch of filter() and fit() (12 bytes per face and 28 per vertex) to `other`
  /// of the same mesh (its own is freed; this one allocates again when next called): filters
  /// run in turn then hold one scratch between them, and pass it on without reallocating.
  void pass_scratch_to(NormalFilter& other) {
    other.next_ = std::move(next_), other.work_ = std::move(work_);
    next_ = Buffer<float>(), work_ = Buffer<float>();
  }

private:
  MeshView mesh_;
  std::shared_ptr<const FaceRings> rings_;
  double sigma_s_ = 0, sigma_c_ = 0;
  int done_ = 0;
  Buffer<float> centroid_, area_, normal_;  // 3 #F, #F, 3 #F
  Buffer<float> next_;  // 3 #F, sized on use: the filter's next normals, the fit's corner terms
  Buffer<float> work_;  // 7 #V: the fit's positions (interleaved, two), its 1 / face counts
};

class RiskTracker;

/// The normal-filtering stage of Variant::robust (SmoothParams::normal_filter_max and
/// normal_sigma_s; boundary, pinned and cancel as smooth() reads them). On entry x, y, z hold an
/// iterate of Variant::robust, `risk` is the tracker that followed it (its probe J p is that
/// iterate's) and `risk_in` its estimated risk; on return they hold the candidate of lowest
/// estimated risk along the schedule 1, 2, 4, 8, ..., 128, 200 normal iterations (each
/// followed by kDefaultVertexIterations fit iterations from the iterate), stopping at the first
/// candidate that does not lower it; unchanged if the first does not. Returns the normal
/// iterations kept. Each candidate's divergence: the filter run a second time on the iterate
/// plus 0.05 sigma times the probe, by finite difference. Extra memory about 68 bytes per face,
/// the face rings (4 bytes per face and per face sharing a vertex with it: about 52 per face at
/// valence 6) and about 77 bytes per vertex, freed on return. Deterministic for any thread
/// count.
/// \throws Cancelled if params.cancel says so between candidates (x, y, z then hold the best
///         candidate so far).
int normal_filter_stage(const MeshView& mesh, const SmoothParams& params, const RiskTracker& risk,
                        double risk_in, Span<Real> x, Span<Real> y, Span<Real> z);

namespace detail {
/// Kernel: one normal iteration for faces [fb, fe): reads the normals `in` (3 #F, interleaved),
/// centroids (3 #F) and areas (#F), writes `out` (3 #F).
void filter_normals_range(const FaceRings& rings, const float* centroid, const float* area,
                          const float* in, double sigma_c, double sigma_s, Index fb, Index fe,
                          float* out);
/// Kernel, first half of one fit iteration, faces [fb, fe): for each corner of a face with a
/// normal n, h = n . (3 centroid - 3 x) / 3 with x the corner's position; 0 for a face without
/// one. Positions p (3 #V, interleaved), normals (3 #F); writes h (3 #F, by corner).
void fit_faces_range(const MeshView& mesh, const float* normal, const float* p, Index fb,
                     Index fe, float* h);
/// Kernel, once per fit (the normals do not change during it), vertices [vb, ve): inv[v] =
/// 1 / (v's corners on faces with a normal), 0 if none.
void fit_counts_range(const MeshView& mesh, const float* normal, Index vb, Index ve, float* inv);
/// Kernel, second half of one fit iteration, vertices [vb, ve): x + inv[v] times the sum of
/// h n over the vertex's corners (the h of fit_faces_range on the same p); a vertex with
/// keep[v] (keep nullptr: none) or inv[v] = 0 stays. Writes o (3 #V, interleaved).
void fit_vertices_range(const MeshView& mesh, const float* normal, const float* h,
                        const float* inv, const std::uint8_t* keep, const float* p, Index vb,
                        Index ve, float* o);
}  // namespace detail

/// Normal filtering alone (no PSM): `normal_iterations` filter iterations on the input's face
/// normals, then `vertex_iterations` fit iterations from the input, into out_x/y/z (#V,
/// caller-allocated, not overlapping the input or each other). Boundary, pinned and isolated
/// vertices follow SmootherControl. Time O((normal_iterations + vertex_iterations) (V + F)),
/// parallel; extra memory about 40 bytes per face, the face rings and 28 bytes per vertex.
/// Deterministic for any thread count. \throws InvalidInput before any work on bad parameters,
/// sizes, overlap, an inconsistent view or non-finite input. \throws Cancelled
/// (SmootherControl::cancel, polled between iterations).
BaselineStats normal_filter_smooth(const MeshView& mesh, const NormalFilterParams& params,
                                   Span<Real> out_x, Span<Real> out_y, Span<Real> out_z);

}  // namespace psm
