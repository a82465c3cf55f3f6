#pragma once
// A z-buffered software rasteriser for triangle meshes: flat or smooth (Phong-interpolated)
// shading with a headlight, an optional wireframe overlay, an optional colour map of a
// per-vertex scalar, and supersampling for antialiasing. No GPU or window needed.

#include "engine/mesh.hpp"
#include "engine/types.hpp"
#include "render/camera.hpp"
#include "render/colormap.hpp"
#include "render/image.hpp"

#include <array>
#include <cstdint>

namespace psm::render {

enum class Shading {
  flat,    ///< one normal per face: every facet shows, as the normal-error metric sees the mesh
  smooth,  ///< area-weighted vertex normals interpolated across faces and renormalised per sample
};

struct RenderParams {
  Shading shading = Shading::flat;
  bool wireframe = false;   ///< draw the triangle edges over the shaded surface
  double wire_width = 1.0;  ///< wireframe line width in output pixels, (0, 8]
  Rgb wire_color{40, 40, 40};
  Rgb surface_color{205, 205, 210};  ///< used when no scalar field is given
  Rgb background = kWhite;
  int supersample = 2;  ///< samples per pixel along each axis (2: 4 samples per pixel), [1, 4]

  /// Headlight: a directional light that moves with the camera, lighting both sides of a face.
  /// Its direction l is the view direction tilted by light_offset (fractions of the camera's
  /// right and up vectors: l = normalise(back + ox right + oy up)); a light exactly along the
  /// view would give two faces symmetric about it the same shade and hide the crease between
  /// them. colour = base * (ambient + diffuse |n.l|) + 255 * specular |n.h|^shininess, clamped,
  /// h the half vector of l and the view direction. ambient + diffuse = 1 and light_offset
  /// {0, 0} give the base colour exactly where the surface faces the camera.
  std::array<double, 2> light_offset{-0.3, 0.45};  ///< (ox, oy), each in [-4, 4]
  double ambient = 0.3;    ///< [0, 1]
  double diffuse = 0.7;    ///< [0, 1]
  double specular = 0.12;  ///< [0, 1]; keep small with colour maps so the colours read true
  double shininess = 40;   ///< Blinn-Phong exponent, [1, 1000]

  /// With a scalar field: value range_min maps to the map's start, range_max to its end
  /// (clamped outside). Model units of the field; range_min < range_max, both finite.
  ColorMap color_map = ColorMap::viridis;
  double range_min = 0, range_max = 1;
};

/// What render_mesh did (for tests and reports).
struct RenderStats {
  std::uint64_t covered_pixels = 0;  ///< output pixels where at least one sample hit a face
  Index drawn_faces = 0;             ///< faces rasterised (not skipped as below)
  /// Faces skipped because a corner is nearer than camera.near (perspective), farther than
  /// 2^21 samples from the image (an extreme zoom), or the face has zero area in the model
  /// (collinear or coincident corners) or on screen (seen edge-on).
  Index skipped_faces = 0;
};

/// Checks the fields of `params`. \throws InvalidInput naming the field, value and range.
void validate(const RenderParams& params);

/// Rasterises the triangles of `mesh` as seen by `camera` into a camera.width x camera.height
/// image: a z-buffer per sample (the nearest face wins; among equally near faces the one with the
/// smaller index, so the result is exact and repeatable), deferred shading of the visible face,
/// then a box filter over each pixel's supersample x supersample samples. Faces are two-sided.
/// Coverage follows the top-left rule on a grid of 1/256 sample, so faces sharing an edge leave
/// no gaps and cover no sample twice.
/// field: #V per-vertex scalars, or empty for the plain surface colour; interpolated across each
/// face (perspective-correct), then colour-mapped. NaN values show as kNoDataColor.
/// Parallel over bands of image rows (tbb::parallel_for); each band owns its pixels and reads only
/// shared read-only data, so the image is identical for any thread count.
/// O(V + F x bands + W H supersample^2); about 24 bytes per sample of a band in flight per thread.
/// Smooth shading needs the vertex-face adjacency of the view (build_mesh provides it).
/// \throws InvalidInput if the camera or params are invalid, field has neither 0 nor #V
///         entries, a triangle index is out of range, or smooth shading lacks the adjacency.
Image render_mesh(const MeshView& mesh, const Camera& camera, const RenderParams& params,
                  Span<const double> field = {}, RenderStats* stats = nullptr);

}  // namespace psm::render
