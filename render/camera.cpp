// Camera placement for the rasteriser. The view basis is built from azimuth/elevation so that
// "right" stays horizontal (perpendicular to the up axis) at every elevation, including the
// poles, where a look-at construction with a fixed up vector would be undefined.
#include "render/camera.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <limits>
#include <numbers>
#include <string>

namespace psm::render {
namespace {

double dot(const Vec3& a, const Vec3& b) {
  return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}
Vec3 cross(const Vec3& a, const Vec3& b) {
  return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}
Vec3 axpy(double s, const Vec3& a, const Vec3& b) {
  return {s * a[0] + b[0], s * a[1] + b[1], s * a[2] + b[2]};
}
double radians(double deg) {
  return deg * std::numbers::pi / 180.0;
}

// The world frame of an up axis: U up, F the eye direction of the front view, R = U x F.
struct Frame {
  Vec3 u, f, r;
};
Frame frame(UpAxis up) {
  switch (up) {
    case UpAxis::x:
      return {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
    case UpAxis::z:
      return {{0, 0, 1}, {0, -1, 0}, {1, 0, 0}};
    case UpAxis::y:
      break;
  }
  return {{0, 1, 0}, {0, 0, 1}, {1, 0, 0}};
}

// Fills right/up/back from the view angles (see ViewAngles).
void set_basis(Camera& c, const CameraParams& p) {
  const Frame w = frame(p.up);
  const double az = radians(p.view.azimuth_deg), el = radians(p.view.elevation_deg);
  const double ca = std::cos(az), sa = std::sin(az), ce = std::cos(el), se = std::sin(el);
  for (int k = 0; k < 3; ++k) {
    c.back[std::size_t(k)] =
        ce * (ca * w.f[std::size_t(k)] + sa * w.r[std::size_t(k)]) + se * w.u[std::size_t(k)];
    c.right[std::size_t(k)] = ca * w.r[std::size_t(k)] - sa * w.f[std::size_t(k)];
  }
  c.up = cross(c.back, c.right);
}

bool finite3(const Vec3& v) {
  return std::isfinite(v[0]) && std::isfinite(v[1]) && std::isfinite(v[2]);
}

template <class F>
void for_each_vertex(Span<const MeshView> meshes, F&& f) {
  for (const MeshView& m : meshes)
    for (Index i = 0; i < m.num_vertices(); ++i) f(Vec3{m.x[i], m.y[i], m.z[i]});
}

}  // namespace

std::optional<ViewAngles> named_view(std::string_view name) {
  if (name == "front") return ViewAngles{0, 0};
  if (name == "back") return ViewAngles{180, 0};
  if (name == "right") return ViewAngles{90, 0};
  if (name == "left") return ViewAngles{-90, 0};
  if (name == "top") return ViewAngles{0, 90};
  if (name == "bottom") return ViewAngles{0, -90};
  if (name == "iso") return ViewAngles{35, 30};
  return std::nullopt;
}

ViewAngles parse_view(std::string_view text) {
  if (auto v = named_view(text)) return *v;
  const std::string msg =
      "view: expected front, back, left, right, top, bottom, iso or AZ,EL "
      "in degrees (EL in [-90, 90]), got \"" +
      std::string(text) + "\"";
  const std::size_t comma = text.find(',');
  if (comma == std::string_view::npos) throw InvalidInput(msg);
  ViewAngles v;
  const char* b = text.data();
  const char* e = text.data() + text.size();
  auto r1 = std::from_chars(b, b + comma, v.azimuth_deg);
  auto r2 = std::from_chars(b + comma + 1, e, v.elevation_deg);
  if (r1.ec != std::errc() || r1.ptr != b + comma || r2.ec != std::errc() || r2.ptr != e ||
      !std::isfinite(v.azimuth_deg) || !(std::abs(v.elevation_deg) <= 90))
    throw InvalidInput(msg);
  return v;
}

void validate(const CameraParams& p) {
  auto bad = [](const std::string& what) { throw InvalidInput("camera: " + what); };
  if (p.width < 1 || p.width > kMaxImageSide || p.height < 1 || p.height > kMaxImageSide)
    bad("image size " + std::to_string(p.width) + "x" + std::to_string(p.height) +
        ", expected 1.." + std::to_string(kMaxImageSide) + " pixels per side");
  if (!std::isfinite(p.view.azimuth_deg) || !(std::abs(p.view.elevation_deg) <= 90))
    bad("view azimuth " + std::to_string(p.view.azimuth_deg) + ", elevation " +
        std::to_string(p.view.elevation_deg) +
        ": expected a finite azimuth and elevation in "
        "[-90, 90] degrees");
  if (!(p.fov_deg > 0 && p.fov_deg <= 160))
    bad("fov_deg " + std::to_string(p.fov_deg) + ", expected (0, 160]");
  if (!(p.margin >= 0 && p.margin <= 0.45))
    bad("margin " + std::to_string(p.margin) + ", expected [0, 0.45]");
  if (p.zoom && !(finite3(p.zoom->center) && p.zoom->width > 0 && std::isfinite(p.zoom->width)))
    bad("zoom width " + std::to_string(p.zoom->width) +
        ", expected a finite centre and a width > 0 model units");
}

Camera::Projected Camera::project(const Vec3& p) const {
  Projected q;
  if (projection == Projection::orthographic) {
    const Vec3 d{p[0] - center[0], p[1] - center[1], p[2] - center[2]};
    q.x = 0.5 * width + dot(d, right) * scale;
    q.y = 0.5 * height - dot(d, up) * scale;
    q.depth = -dot(d, back);
    return q;
  }
  const Vec3 d{p[0] - eye[0], p[1] - eye[1], p[2] - eye[2]};
  q.depth = -dot(d, back);
  q.in_front = q.depth >= near;
  if (!q.in_front) return q;
  q.x = 0.5 * width + focal * dot(d, right) / q.depth;
  q.y = 0.5 * height - focal * dot(d, up) / q.depth;
  return q;
}

Camera fit_camera(Span<const MeshView> meshes, const CameraParams& p) {
  validate(p);
  for (const MeshView& m : meshes) check_view("fit_camera", m);
  Camera c;
  c.width = p.width;
  c.height = p.height;
  c.projection = p.projection;
  set_basis(c, p);
  const double tan_half_y = std::tan(0.5 * radians(p.fov_deg));
  const double tan_half_x = tan_half_y * p.width / p.height;
  c.focal = 0.5 * p.height / tan_half_y;

  if (p.zoom) {
    if (p.projection == Projection::orthographic) {
      c.center = p.zoom->center;
      c.scale = p.width / p.zoom->width;
    } else {
      const double d = 0.5 * p.zoom->width / tan_half_x;
      c.eye = axpy(d, c.back, p.zoom->center);
      c.near = 1e-6 * d;
    }
    return c;
  }

  constexpr double kInf = std::numeric_limits<double>::infinity();
  if (p.projection == Projection::orthographic) {
    // Tight extent of the vertices along right, up and back.
    double lo[3] = {kInf, kInf, kInf}, hi[3] = {-kInf, -kInf, -kInf};
    const Vec3* axes[3] = {&c.right, &c.up, &c.back};
    for_each_vertex(meshes, [&](const Vec3& v) {
      for (int k = 0; k < 3; ++k) {
        const double t = dot(v, *axes[k]);
        lo[k] = std::min(lo[k], t);
        hi[k] = std::max(hi[k], t);
      }
    });
    if (!(lo[0] <= hi[0])) return c;  // no vertices: origin, 1 pixel per unit
    c.center = {0, 0, 0};
    for (int k = 0; k < 3; ++k) c.center = axpy(0.5 * (lo[k] + hi[k]), *axes[k], c.center);
    const double ex = hi[0] - lo[0], ey = hi[1] - lo[1];
    const double free = 1 - 2 * p.margin;
    double s = kInf;
    if (ex > 0) s = std::min(s, free * p.width / ex);
    if (ey > 0) s = std::min(s, free * p.height / ey);
    c.scale = std::isfinite(s) ? s : 1.0;  // a single point: any scale shows it
    return c;
  }

  // Perspective: the bounding sphere (box centre, farthest vertex) fits the narrower half-angle.
  double lo[3] = {kInf, kInf, kInf}, hi[3] = {-kInf, -kInf, -kInf};
  for_each_vertex(meshes, [&](const Vec3& v) {
    for (std::size_t k = 0; k < 3; ++k) {
      lo[k] = std::min(lo[k], v[k]);
      hi[k] = std::max(hi[k], v[k]);
    }
  });
  Vec3 centre{0, 0, 0};
  double r2 = 0;
  if (lo[0] <= hi[0]) {
    for (std::size_t k = 0; k < 3; ++k) centre[k] = 0.5 * (lo[k] + hi[k]);
    for_each_vertex(meshes, [&](const Vec3& v) {
      const Vec3 d{v[0] - centre[0], v[1] - centre[1], v[2] - centre[2]};
      r2 = std::max(r2, dot(d, d));
    });
  }
  const double radius = std::sqrt(r2);
  const double half = std::atan((1 - 2 * p.margin) * std::min(tan_half_x, tan_half_y));
  const double d = radius > 0 ? radius / std::sin(half) : 1.0;
  c.eye = axpy(d, c.back, centre);
  // Every vertex is at least d - radius >= d (1 - sin(half)) from the eye.
  c.near = 1e-6 * d;
  return c;
}

Camera fit_camera(const MeshView& mesh, const CameraParams& params) {
  return fit_camera(Span<const MeshView>(&mesh, 1), params);
}

}  // namespace psm::render
