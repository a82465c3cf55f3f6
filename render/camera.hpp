#pragma once
// Cameras for the software rasteriser: a view direction (azimuth/elevation around an up axis, or
// a named view), orthographic or perspective projection, fitted automatically to the meshes'
// vertices or set by a zoom (a centre point and a width in model units).

#include "engine/mesh.hpp"
#include "engine/types.hpp"

#include <array>
#include <optional>
#include <string_view>

namespace psm::render {

using Vec3 = std::array<double, 3>;

enum class Projection {
  orthographic,  ///< parallel rays: sizes do not depend on depth (the default; honest for figures)
  perspective,   ///< pinhole camera with a vertical field of view CameraParams::fov_deg
};

/// The world axis drawn pointing up in the image.
enum class UpAxis { x, y, z };

/// Where the camera looks from, in degrees. Azimuth turns the eye around the up axis, from the
/// "front" (eye on +z for y-up, on -y for z-up, on +y for x-up) towards the right; elevation
/// lifts it towards the up axis (90: looking straight down).
struct ViewAngles {
  double azimuth_deg = 0;
  double elevation_deg = 0;
};

/// The named views: front, back, left, right, top, bottom, iso (azimuth 35, elevation 30).
/// Returns nullopt for any other name.
std::optional<ViewAngles> named_view(std::string_view name);

/// A named view, or "AZ,EL" in degrees (elevation within [-90, 90]).
/// \throws InvalidInput naming the text and listing the accepted forms.
ViewAngles parse_view(std::string_view text);

/// A crop: the image is centred on `center` and `width` model units wide (its height follows
/// the aspect ratio). For perspective the eye is placed so that the plane through `center`
/// facing the camera is `width` wide.
struct Zoom {
  Vec3 center{0, 0, 0};
  double width = 1;  ///< model units, > 0
};

struct CameraParams {
  int width = 800;          ///< image width in pixels, [1, kMaxImageSide]
  int height = 600;         ///< image height in pixels, [1, kMaxImageSide]
  ViewAngles view{35, 30};  ///< the "iso" view
  UpAxis up = UpAxis::y;
  Projection projection = Projection::orthographic;
  double fov_deg = 30;   ///< perspective only: vertical field of view in degrees, (0, 160]
  double margin = 0.04;  ///< automatic fit: fraction of the width/height left free on each side,
                         ///< [0, 0.45]
  std::optional<Zoom> zoom;  ///< when set, replaces the automatic fit
};

inline constexpr int kMaxImageSide = 16384;

/// A fitted camera. Image coordinates: x to the right, y down, pixel (i, j) covers
/// [i, i+1) x [j, j+1), so its centre is (i + 0.5, j + 0.5).
struct Camera {
  int width = 0, height = 0;
  Projection projection = Projection::orthographic;
  Vec3 right{1, 0, 0}, up{0, 1, 0}, back{0, 0, 1};  ///< orthonormal; back points at the eye
  Vec3 center{0, 0, 0};  ///< orthographic: the model point drawn at the image centre
  double scale = 1;      ///< orthographic: pixels per model unit
  Vec3 eye{0, 0, 1};     ///< perspective: the eye point
  double focal = 1;      ///< perspective: pixels per unit of (lateral offset / depth)
  double near = 1e-6;    ///< perspective: points closer than this (model units) are not drawn

  /// A point in image coordinates plus its depth along the view direction (model units, larger
  /// is farther; for orthographic the depth is relative to `center`). in_front is false for
  /// perspective points closer than `near` (or behind the eye); x, y are then meaningless.
  struct Projected {
    double x = 0, y = 0, depth = 0;
    bool in_front = true;
  };
  Projected project(const Vec3& p) const;
};

/// Checks the fields of `params` (image size, angles, fov, margin, zoom width).
/// \throws InvalidInput naming the field, its value and the valid range.
void validate(const CameraParams& params);

/// A camera looking from params.view, fitted so that every vertex of every mesh in `meshes` is in
/// the image with params.margin left free (orthographic: the tight extent of the vertices seen
/// from that direction; perspective: their bounding sphere), or set by params.zoom. The same
/// camera for several meshes is what makes the panels of a strip comparable. Meshes without
/// vertices are skipped; with none at all, the camera looks at the origin at 1 pixel per unit.
/// O(total vertices).
/// \throws InvalidInput as validate().
Camera fit_camera(Span<const MeshView> meshes, const CameraParams& params);

/// fit_camera for one mesh.
Camera fit_camera(const MeshView& mesh, const CameraParams& params);

}  // namespace psm::render
