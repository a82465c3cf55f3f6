#pragma once
// Smoothing quality against a clean reference mesh (SPEC section 3): Ev of Belyaev and Ohtake,
// mean face-normal error, two-sided Hausdorff distance (sampled over the surfaces), relative
// volume change, max displacement.

#include <array>
#include <limits>
#include <memory>

#include "engine/mesh.hpp"
#include "engine/types.hpp"

namespace psm {

/// All metrics of one candidate against one reference. Lengths are in model units. A metric that
/// is undefined for the pair (see each field) is NaN, never an exception, so that a remeshed
/// candidate still gets the metrics that make sense for it.
struct QualityReport {
  static constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

  double mean_edge_ref = 0;  ///< e, mean edge length of the reference (mean_edge_length())

  /// Ev (Belyaev and Ohtake 2003): sqrt( sum_v A(v) d(v)^2 / sum_v A(v) ) over the candidate's
  /// vertices v, d(v) the exact distance from v to the closest point of the reference's
  /// triangles, A(v) one third of the area of the candidate's faces incident to v (the
  /// barycentric vertex area; isolated vertices weigh 0; the whole incident area would give the
  /// same Ev, the factor cancels). NaN if every candidate face has zero area.
  double ev = kNaN;
  double ev_rel = kNaN;  ///< ev / e (NaN if e == 0)

  /// Mean over faces, matched by index, of the angle between the candidate's and the reference's
  /// face normals, in degrees [0, 180]. Faces of zero area in either mesh are skipped (counted in
  /// normal_skipped_faces). NaN if the face counts differ, if any face f has other vertices in
  /// the candidate than in the reference (in any order: a flipped face matches; a reordered face
  /// list does not, counted in normal_faces_unmatched), or if no face is left to compare.
  /// Matching by index is what a smoother's output allows: the same faces, moved vertices.
  double normal_error_deg = kNaN;
  Index normal_faces = 0;            ///< faces in that mean
  Index normal_skipped_faces = 0;    ///< faces skipped for zero area (either mesh)
  Index normal_faces_unmatched = 0;  ///< faces whose vertices differ between the two meshes

  /// Hausdorff distances: the max over points of the candidate's surface of their distance to
  /// the reference surface, and the max over points of the reference's surface of their
  /// distance to the candidate surface (exact point-surface distances), taken over the samples
  /// of EvalOptions::hausdorff_sampling: by default the vertices (isolated ones skipped), points
  /// along every edge and inside every face at most hausdorff_spacing apart, so that a face
  /// spanning a hole or a bump of the other mesh is seen (vertices alone would miss it). Each
  /// sampled max is a lower bound of the exact one. hausdorff is the larger of the two.
  /// hausdorff_ref_to_cand is NaN (and hausdorff the one-sided value) when
  /// EvalOptions::two_sided_hausdorff is false.
  double hausdorff = kNaN;
  double hausdorff_cand_to_ref = kNaN;
  double hausdorff_ref_to_cand = kNaN;
  /// The spacing of the surface samples, model units: the larger of the directions sampled (see
  /// EvalOptions); NaN where no surface was sampled: HausdorffSampling::vertices, neither mesh
  /// with an edge of positive length, or a spacing_rel so large that the spacing overflows.
  double hausdorff_spacing = kNaN;

  /// Signed volumes by the divergence theorem, sum over faces of (a-o).((b-o) x (c-o)) / 6, with
  /// the same origin o (the reference's bounding-box centre) for both meshes. For closed,
  /// consistently oriented meshes this is the enclosed volume and does not depend on o; for open
  /// meshes it is the volume of the cone from o over the surface: still comparable between two
  /// meshes with the same boundary, but not a volume. `closed` says which case holds.
  double volume_ref = kNaN;
  double volume_cand = kNaN;
  /// (volume_cand - volume_ref) / |volume_ref|; NaN if |volume_ref| <= 1e-12 * bbox diagonal^3
  /// (a flat or empty-volume reference).
  double volume_change = kNaN;
  bool closed = false;  ///< both meshes have no boundary and no non-manifold vertex

  /// max_i |candidate_i - reference_i| over vertices matched by index; NaN if the vertex or
  /// face counts differ or a face has other vertices (normal_faces_unmatched > 0: the vertices
  /// do not correspond by index then either).
  double max_displacement = kNaN;
};

/// Where the Hausdorff distances are sampled (QualityReport::hausdorff).
enum class HausdorffSampling {
  /// The vertices, and on each mesh's surface: along every edge, the points that divide it into
  /// m = max(2, ceil(length / h)) equal parts; inside every face, the interior points of its
  /// barycentric lattice of order n = max(3, ceil(longest edge / h)), (i a + j b + k c) / n with
  /// i, j, k >= 1 (the centroid when n = 3). h = EvalOptions::hausdorff_spacing_rel times the
  /// smaller mean edge of the two meshes (of those positive), made coarser for a direction whose
  /// samples would outnumber kHausdorffSampleBudget per vertex of the two meshes (a huge
  /// reference against a small candidate), down to the midpoints and centroids at most, which
  /// the budget does not cut (a soup of many more faces than vertices). On two meshes of one
  /// resolution: one or two points an edge and one a face, about 7 samples per vertex (those
  /// whose distance to a face near their corners is at most the max so far need no query: a
  /// 1.2M-vertex `psm eval` takes 5.7 s, against 3.5 s at the vertices).
  /// A mesh against itself reads 0 to rounding (~1e-16 of the coordinates).
  surface,
  /// The vertices only: blind to what lies inside faces (a face spanning a hole of the other
  /// mesh), close where both meshes have one connectivity and small displacements.
  vertices,
};
/// Most surface samples per direction, per vertex of the two meshes together (plus 65536).
inline constexpr double kHausdorffSampleBudget = 8;

struct EvalOptions {
  /// Also measure reference -> candidate distances. That direction needs a kd-tree over the
  /// candidate, about half the cost of evaluate(); false leaves hausdorff_ref_to_cand NaN.
  bool two_sided_hausdorff = true;
  HausdorffSampling hausdorff_sampling = HausdorffSampling::surface;
  /// Sample spacing of HausdorffSampling::surface in mean edges (of the finer mesh); > 0.
  double hausdorff_spacing_rel = 1.0;
};

/// Evaluates many candidates against one reference, building the reference's closest-point
/// structure once. Keeps `reference` as a view: the mesh it views must outlive the Evaluator and
/// stay unchanged. evaluate() is const and may be called from several threads.
class Evaluator {
public:
  /// O(F log F) for the reference's kd-tree.
  /// \throws InvalidInput if the reference has no faces or the view is inconsistent.
  explicit Evaluator(const MeshView& reference);
  ~Evaluator();
  Evaluator(Evaluator&&) noexcept;
  Evaluator& operator=(Evaluator&&) noexcept;
  Evaluator(const Evaluator&) = delete;
  Evaluator& operator=(const Evaluator&) = delete;

  /// All metrics of `candidate` (any vertex and face count). O((V + F) log F), parallel; every
  /// sum is taken over fixed chunks combined in order, so the report is bitwise identical for
  /// any thread count.
  /// \throws InvalidInput if the candidate has no faces, the view is inconsistent, a vertex
  ///         (not isolated) has a coordinate that is not finite, or
  ///         options.hausdorff_spacing_rel is not > 0 and finite.
  QualityReport evaluate(const MeshView& candidate, const EvalOptions& options = {}) const;

private:
  friend QualityReport evaluate(const MeshView&, const MeshView&, const EvalOptions&);
  class Impl;
  std::unique_ptr<Impl> impl_;
};

/// Evaluator(reference).evaluate(candidate, options), with the two kd-trees built concurrently.
QualityReport evaluate(const MeshView& reference, const MeshView& candidate,
                       const EvalOptions& options = {});

/// Signed volume of a mesh, sum over faces of (a-o).((b-o) x (c-o)) / 6 (see
/// QualityReport::volume_ref), in double; deterministic. Positive inside outward-facing closed
/// meshes.
double signed_volume(const MeshView& mesh, const std::array<double, 3>& origin = {0, 0, 0});

}  // namespace psm
