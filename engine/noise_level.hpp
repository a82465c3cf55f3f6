#pragma once
// How noisy is a mesh? An estimate of the standard deviation of per-vertex noise along the
// normals, from the mesh alone (no clean reference): what Variant::robust's risk-based stop
// (risk.hpp) needs, and what a user may want to know before choosing parameters.

#include "engine/mesh.hpp"

namespace psm {

/// Estimated sigma (mesh units) of independent per-vertex noise along the normals.
///
/// Method: r_i = n_i . (v_i - mean of the ring of i) (the normal part of the umbrella vector,
/// n_i the unit area-weighted normal of the mesh as given), then the second difference
/// s_i = r_i - mean over the ring of r_j. A smoothly curved surface gives a slowly varying r,
/// which s cancels; noise does not cancel. sigma = median |s| / M, where M is what median |s|
/// would be for unit Gaussian noise along the normals of this mesh: the same operator maps
/// independent N(0, 1) noise at each vertex to a Gaussian of a variance that is the sum of the
/// squares of its coefficients over the vertex's two-ring (computed from the normals and the
/// valences; a neighbour of over 256 ring vertices enters without the overlap of its ring with
/// the rest, under 1% of the variance), and M is the median of |t| under the mixture of those
/// Gaussians (solved for by bisection, the standard deviations binned 256 to an octave). The
/// calibration absorbs valence and sampling, so the estimate is scale-free, needs no constant
/// and has no random part: it does not depend on how the vertices are numbered (to the rounding
/// of sums in another order; the planarity sample below is drawn by position, per cell of
/// e / 16, so it follows the vertices too, and moving or scaling the mesh keeps it). The medians
/// ignore the minority of vertices on sharp features and fine detail. Only interior manifold
/// vertices with a normal enter (boundary rings are one-sided).
///
/// Accuracy, measured on the nine meshes of docs/QUALITY.md with Gaussian noise of sigma = level
/// * e along the normals: 1.02-1.31 sigma at 0.1 e (coarse sampling of curved detail and sharp
/// edges read as noise), 0.97-1.03 at 0.3 e, 0.87-0.97 at 0.5 e (the normals are read on the
/// noisy mesh).
/// A mesh without noise gives what its sampling cannot resolve (0 for a plane). When over 90% of
/// the vertices that enter (judged on a sample of about a thousand) are exactly piecewise planar
/// (two of their incident faces lie in one plane, to the rounding of float coordinates: the flat,
/// crease and corner vertices of a clean tessellation of planes), the estimate is 0: a clean CAD
/// export, where nearly every vertex is on a crease or a corner, would otherwise read its creases
/// as noise (0.45 mean edges on a cube of 12 triangles). On a noisy mesh such vertices are a chance
/// few; noise within a few float spacings of the coordinates, or a heightfield quantised to
/// terraces, can also read as 0.
///
/// Returns 0 if no vertex qualifies (no faces, all boundary). Non-finite positions are skipped.
/// O(V + F), parallel; the result does not depend on the thread count.
/// \throws InvalidInput if the view is inconsistent (sizes).
double estimate_noise_sigma(const MeshView& mesh);

}  // namespace psm
