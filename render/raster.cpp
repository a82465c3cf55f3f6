// Software rasterisation of triangle meshes. This work is based on:
//  - Pineda, "A parallel algorithm for polygon rasterization", SIGGRAPH 1988: edge functions
//    evaluated per sample, here exactly in 64-bit integers on a 1/256-sample grid, with the
//    top-left fill rule of Direct3D so shared edges are neither missed nor drawn twice.
//  - Heckbert and Moreton, "Interpolation for polygon texture mapping and shading", 1991:
//    depth keys affine in screen space and perspective-correct barycentrics (weights 1/depth).
//  - Baerentzen, Nielsen, Gjoel and Larsen, "Single-pass wireframe rendering", SIGGRAPH 2006
//    sketch: the wireframe is every sample whose distance to its face's edges is below half the
//    line width, so hidden edges stay hidden by the same z-buffer.
//  - Phong, "Illumination for computer generated pictures", CACM 1975 (per-sample normals);
//    Blinn, "Models of light reflection...", SIGGRAPH 1977 (the highlight; with a headlight the
//    half vector is the view direction).
// Deferred shading: the z-buffer pass stores only (face, barycentrics) per sample, so each
// visible sample is shaded once however many faces cover it.
#include "render/raster.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cassert>
#include <cmath>
#include <limits>
#include <string>
#include <vector>

namespace psm::render {
namespace {

constexpr std::int64_t kSub = 256;        // sub-sample grid steps per sample
constexpr std::int64_t kHalf = kSub / 2;  // sample centres sit at half steps
// Coordinates beyond this many samples could overflow the int64 edge functions (products of
// two differences of 2^30), so faces reaching there are skipped (only extreme zooms do).
constexpr double kGuard = double(1 << 21);
constexpr int kBandRows = 8;  // output rows per parallel task
constexpr Index kNoFace = std::numeric_limits<Index>::max();

// Per-vertex projection, in samples (fixed point) and depth.
struct Vertices {
  std::vector<std::int64_t> sx, sy;  // position on the 1/256-sample grid
  std::vector<double> key;           // depth key, affine in screen space; smaller is nearer
  std::vector<double> weight;        // perspective weight 1/depth (1 for orthographic)
  std::vector<std::uint8_t> ok;      // in front of the near plane and inside the guard band
};

// Per-face data shared by all bands.
struct Faces {
  std::vector<double> cx, cy, cz;  // (b - a) x (c - a) in model space: normal times 2 area
  std::vector<int> row0, row1;     // sample rows whose centres the face's box spans; empty if
                                   // row0 > row1
  std::vector<std::uint8_t> skipped;
};

struct Sample {
  double key = std::numeric_limits<double>::infinity();
  Index face = kNoFace;
  float b1 = 0, b2 = 0;   // perspective-correct barycentrics of corners 1 and 2 of the face
  std::uint8_t wire = 0;  // within half a line width of one of the face's edges
};

struct Context {
  Context(const MeshView& m, const Camera& c, const RenderParams& params, Span<const double> values)
      : mesh(m),
        cam(c),
        p(params),
        field(values),
        ss(params.supersample),
        sw(c.width * params.supersample),
        sh(c.height * params.supersample) {}

  const MeshView& mesh;
  const Camera& cam;
  const RenderParams& p;
  Span<const double> field;
  int ss;                                            // supersampling factor
  int sw, sh;                                        // image size in samples
  double light[3] = {0, 0, 1}, half[3] = {0, 0, 1};  // unit light direction, Blinn half vector
  Vertices v;
  Faces f;
  std::vector<float> nx, ny, nz;  // unit vertex normals (smooth shading only)
};

void normalise(double* v) {
  const double len = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
  for (int k = 0; k < 3; ++k) v[k] = len > 0 ? v[k] / len : 0.0;
}

// The headlight in model space (see RenderParams::light_offset) and the Blinn half vector.
void set_lights(Context& c) {
  const Camera& cam = c.cam;
  for (std::size_t k = 0; k < 3; ++k) {
    c.light[k] = cam.back[k] + c.p.light_offset[0] * cam.right[k] + c.p.light_offset[1] * cam.up[k];
    c.half[k] = 0;
  }
  normalise(c.light);
  for (std::size_t k = 0; k < 3; ++k) c.half[k] = c.light[k] + cam.back[k];
  normalise(c.half);
}

std::int64_t edge(std::int64_t ax, std::int64_t ay, std::int64_t bx, std::int64_t by,
                  std::int64_t px, std::int64_t py) {
  return (bx - ax) * (py - ay) - (by - ay) * (px - ax);
}

// Top-left rule for an edge a -> b of a face with positive area (y down): a left edge goes up,
// a top edge is horizontal going right. Samples exactly on such an edge belong to the face.
std::int64_t top_left_bias(std::int64_t ax, std::int64_t ay, std::int64_t bx, std::int64_t by) {
  const std::int64_t dy = by - ay, dx = bx - ax;
  return (dy < 0 || (dy == 0 && dx > 0)) ? 1 : 0;
}

void project_vertices(Context& c) {
  const Index n = c.mesh.num_vertices();
  c.v.sx.resize(n);
  c.v.sy.resize(n);
  c.v.key.resize(n);
  c.v.weight.resize(n);
  c.v.ok.resize(n);
  const bool persp = c.cam.projection == Projection::perspective;
  tbb::parallel_for(tbb::blocked_range<Index>(0, n, 4096), [&](const auto& r) {
    for (Index i = r.begin(); i < r.end(); ++i) {
      const Camera::Projected q = c.cam.project({c.mesh.x[i], c.mesh.y[i], c.mesh.z[i]});
      const double x = q.x * c.ss, y = q.y * c.ss;
      const bool ok = q.in_front && std::abs(x) < kGuard && std::abs(y) < kGuard;
      c.v.ok[i] = ok ? 1 : 0;
      c.v.sx[i] = ok ? std::llround(x * double(kSub)) : 0;
      c.v.sy[i] = ok ? std::llround(y * double(kSub)) : 0;
      c.v.key[i] = persp ? (q.in_front ? -1.0 / q.depth : 0.0) : q.depth;
      c.v.weight[i] = persp ? (q.in_front ? 1.0 / q.depth : 0.0) : 1.0;
    }
  });
}

// Sample index range [lo, hi] whose centres (k * kSub + kHalf) lie in [a, b], clipped to [0, n).
void centre_range(std::int64_t a, std::int64_t b, int n, int& lo, int& hi) {
  lo = int(std::max<double>(0.0, std::ceil(double(a - kHalf) / double(kSub))));
  hi = int(std::min<double>(n - 1, std::floor(double(b - kHalf) / double(kSub))));
}

void setup_faces(Context& c) {
  const Index nf = c.mesh.num_faces();
  c.f.cx.resize(nf);
  c.f.cy.resize(nf);
  c.f.cz.resize(nf);
  c.f.row0.resize(nf);
  c.f.row1.resize(nf);
  c.f.skipped.resize(nf);
  const auto& t = c.mesh.triangles;
  tbb::parallel_for(tbb::blocked_range<Index>(0, nf, 4096), [&](const auto& r) {
    for (Index fi = r.begin(); fi < r.end(); ++fi) {
      const Index a = t[3 * fi], b = t[3 * fi + 1], d = t[3 * fi + 2];
      const double ux = double(c.mesh.x[b]) - c.mesh.x[a], uy = double(c.mesh.y[b]) - c.mesh.y[a],
                   uz = double(c.mesh.z[b]) - c.mesh.z[a];
      const double vx = double(c.mesh.x[d]) - c.mesh.x[a], vy = double(c.mesh.y[d]) - c.mesh.y[a],
                   vz = double(c.mesh.z[d]) - c.mesh.z[a];
      c.f.cx[fi] = uy * vz - uz * vy;
      c.f.cy[fi] = uz * vx - ux * vz;
      c.f.cz[fi] = ux * vy - uy * vx;
      c.f.row0[fi] = 1;
      c.f.row1[fi] = 0;
      const auto& v = c.v;
      // Degenerate in the model (exactly zero cross product) or on the grid: nothing to draw.
      // The first test matters: rounding to the grid can give a collinear face a sliver of area.
      const bool flat = c.f.cx[fi] == 0 && c.f.cy[fi] == 0 && c.f.cz[fi] == 0;
      const bool ok = !flat && v.ok[a] && v.ok[b] && v.ok[d] &&
                      edge(v.sx[a], v.sy[a], v.sx[b], v.sy[b], v.sx[d], v.sy[d]) != 0;
      c.f.skipped[fi] = ok ? 0 : 1;
      if (!ok) continue;
      int lo = 0, hi = 0;
      centre_range(std::min({v.sy[a], v.sy[b], v.sy[d]}), std::max({v.sy[a], v.sy[b], v.sy[d]}),
                   c.sh, lo, hi);
      c.f.row0[fi] = lo;
      c.f.row1[fi] = hi;
    }
  });
}

// Area-weighted vertex normals: the sum of the incident faces' cross products in the sorted
// vertex-face order, so the result does not depend on the thread count.
void vertex_normals(Context& c) {
  const Index n = c.mesh.num_vertices();
  c.nx.assign(n, 0.f);
  c.ny.assign(n, 0.f);
  c.nz.assign(n, 0.f);
  tbb::parallel_for(tbb::blocked_range<Index>(0, n, 4096), [&](const auto& r) {
    for (Index i = r.begin(); i < r.end(); ++i) {
      double sx = 0, sy = 0, sz = 0;
      for (Index k = c.mesh.vf_offsets[i]; k < c.mesh.vf_offsets[i + 1]; ++k) {
        const Index fi = c.mesh.vf[k] / 3;
        sx += c.f.cx[fi];
        sy += c.f.cy[fi];
        sz += c.f.cz[fi];
      }
      const double len = std::sqrt(sx * sx + sy * sy + sz * sz);
      if (len > 0) {
        c.nx[i] = float(sx / len);
        c.ny[i] = float(sy / len);
        c.nz[i] = float(sz / len);
      }
    }
  });
}

// Z-buffer pass of one face over sample rows [y0, y1] of a band whose first row is band_y.
void raster_face(const Context& c, Index fi, int y0, int y1, int band_y, Sample* samples) {
  const auto& v = c.v;
  Index corner[3] = {c.mesh.triangles[3 * fi], c.mesh.triangles[3 * fi + 1],
                     c.mesh.triangles[3 * fi + 2]};
  int slot[3] = {0, 1, 2};  // which corner of the face each of corner[] is
  if (edge(v.sx[corner[0]], v.sy[corner[0]], v.sx[corner[1]], v.sy[corner[1]], v.sx[corner[2]],
           v.sy[corner[2]]) < 0) {
    std::swap(corner[1], corner[2]);
    std::swap(slot[1], slot[2]);
  }
  std::int64_t X[3], Y[3];
  double key[3], wt[3];
  for (int k = 0; k < 3; ++k) {
    X[k] = v.sx[corner[k]];
    Y[k] = v.sy[corner[k]];
    key[k] = v.key[corner[k]];
    wt[k] = v.weight[corner[k]];
  }
  const double area = double(edge(X[0], Y[0], X[1], Y[1], X[2], Y[2]));
  assert(area > 0);
  int x0 = 0, x1 = 0;
  centre_range(std::min({X[0], X[1], X[2]}), std::max({X[0], X[1], X[2]}), c.sw, x0, x1);
  if (x0 > x1) return;

  // Edge k is opposite corner k: from corner k+1 to corner k+2.
  std::int64_t bias[3], step[3];
  double inv_len[3];
  for (int k = 0; k < 3; ++k) {
    const int a = (k + 1) % 3, b = (k + 2) % 3;
    bias[k] = top_left_bias(X[a], Y[a], X[b], Y[b]);
    step[k] = -(Y[b] - Y[a]) * kSub;
    const double len = std::hypot(double(X[b] - X[a]), double(Y[b] - Y[a]));
    inv_len[k] = 1.0 / len;
  }
  // Wire test: edge function / edge length is the distance in grid steps.
  const double half_wire = c.p.wireframe ? 0.5 * c.p.wire_width * c.ss * double(kSub) : -1.0;

  for (int y = y0; y <= y1; ++y) {
    const std::int64_t py = std::int64_t(y) * kSub + kHalf, px = std::int64_t(x0) * kSub + kHalf;
    std::int64_t w[3];
    for (int k = 0; k < 3; ++k) {
      const int a = (k + 1) % 3, b = (k + 2) % 3;
      w[k] = edge(X[a], Y[a], X[b], Y[b], px, py);
    }
    Sample* row = samples + std::size_t(y - band_y) * std::size_t(c.sw);
    for (int x = x0; x <= x1; ++x, w[0] += step[0], w[1] += step[1], w[2] += step[2]) {
      if (w[0] + bias[0] <= 0 || w[1] + bias[1] <= 0 || w[2] + bias[2] <= 0) continue;
      const double l[3] = {double(w[0]) / area, double(w[1]) / area, double(w[2]) / area};
      const double z = l[0] * key[0] + l[1] * key[1] + l[2] * key[2];
      Sample& s = row[x];
      if (!(z < s.key)) continue;
      const double q[3] = {l[0] * wt[0], l[1] * wt[1], l[2] * wt[2]};
      const double qs = q[0] + q[1] + q[2];
      double b[3];
      for (int k = 0; k < 3; ++k) b[slot[k]] = q[k] / qs;
      s.key = z;
      s.face = fi;
      s.b1 = float(b[1]);
      s.b2 = float(b[2]);
      s.wire = std::min({double(w[0]) * inv_len[0], double(w[1]) * inv_len[1],
                         double(w[2]) * inv_len[2]}) < half_wire
                   ? 1
                   : 0;
    }
  }
}

std::uint8_t channel(double base, double light, double highlight) {
  return std::uint8_t(std::lround(std::clamp(base * light + highlight, 0.0, 255.0)));
}

Rgb shade(const Context& c, const Sample& s) {
  const RenderParams& p = c.p;
  if (s.wire) return p.wire_color;
  const Index fi = s.face;
  const Index a = c.mesh.triangles[3 * fi], b = c.mesh.triangles[3 * fi + 1],
              d = c.mesh.triangles[3 * fi + 2];
  const double b1 = s.b1, b2 = s.b2, b0 = 1.0 - b1 - b2;
  double n[3] = {c.f.cx[fi], c.f.cy[fi], c.f.cz[fi]};
  if (p.shading == Shading::smooth) {
    const double m[3] = {b0 * c.nx[a] + b1 * c.nx[b] + b2 * c.nx[d],
                         b0 * c.ny[a] + b1 * c.ny[b] + b2 * c.ny[d],
                         b0 * c.nz[a] + b1 * c.nz[b] + b2 * c.nz[d]};
    if (m[0] != 0 || m[1] != 0 || m[2] != 0) std::copy(m, m + 3, n);  // else: the face normal
  }
  const double len = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
  auto cosine = [&](const double* dir) {
    return len > 0 ? std::min(1.0, std::abs(n[0] * dir[0] + n[1] * dir[1] + n[2] * dir[2]) / len)
                   : 0.0;
  };
  const double ndl = cosine(c.light);
  Rgb base = p.surface_color;
  if (!c.field.empty()) {
    const double value = b0 * c.field[a] + b1 * c.field[b] + b2 * c.field[d];
    base = map_color(p.color_map, (value - p.range_min) / (p.range_max - p.range_min));
  }
  const double light = p.ambient + p.diffuse * ndl;
  const double highlight =
      p.specular > 0 ? 255.0 * p.specular * std::pow(cosine(c.half), p.shininess) : 0;
  return {channel(base.r, light, highlight), channel(base.g, light, highlight),
          channel(base.b, light, highlight)};
}

// One band of output rows [oy0, oy1): z-buffer, shade, downsample into `out`.
std::uint64_t render_band(const Context& c, int oy0, int oy1, std::vector<Sample>& samples,
                          std::vector<Rgb>& colours, Image& out) {
  const int ss = c.ss, sy0 = oy0 * ss, sy1 = oy1 * ss;  // sample rows [sy0, sy1)
  const std::size_t count = std::size_t(sy1 - sy0) * std::size_t(c.sw);
  samples.assign(count, Sample{});
  colours.resize(count);
  const Index nf = c.mesh.num_faces();
  for (Index fi = 0; fi < nf; ++fi) {
    const int r0 = std::max(c.f.row0[fi], sy0), r1 = std::min(c.f.row1[fi], sy1 - 1);
    if (r0 <= r1) raster_face(c, fi, r0, r1, sy0, samples.data());
  }
  for (std::size_t i = 0; i < count; ++i)
    colours[i] = samples[i].face == kNoFace ? c.p.background : shade(c, samples[i]);

  std::uint64_t covered = 0;
  const int n = ss * ss;
  for (int oy = oy0; oy < oy1; ++oy) {
    for (int ox = 0; ox < c.cam.width; ++ox) {
      int r = 0, g = 0, b = 0;
      bool hit = false;
      for (int j = 0; j < ss; ++j) {
        const std::size_t base =
            std::size_t((oy - oy0) * ss + j) * std::size_t(c.sw) + std::size_t(ox * ss);
        for (int i = 0; i < ss; ++i) {
          const Rgb& col = colours[base + std::size_t(i)];
          r += col.r;
          g += col.g;
          b += col.b;
          hit = hit || samples[base + std::size_t(i)].face != kNoFace;
        }
      }
      covered += hit ? 1 : 0;
      out.set(ox, oy,
              {std::uint8_t((r + n / 2) / n), std::uint8_t((g + n / 2) / n),
               std::uint8_t((b + n / 2) / n)});
    }
  }
  return covered;
}

}  // namespace

void validate(const RenderParams& p) {
  auto bad = [](const std::string& what) { throw InvalidInput("render: " + what); };
  auto unit = [&](double v, const char* name) {
    if (!(v >= 0 && v <= 1)) bad(std::string(name) + " " + std::to_string(v) + ", expected [0, 1]");
  };
  if (!(p.wire_width > 0 && p.wire_width <= 8))
    bad("wire_width " + std::to_string(p.wire_width) + ", expected (0, 8] pixels");
  if (p.supersample < 1 || p.supersample > 4)
    bad("supersample " + std::to_string(p.supersample) + ", expected 1..4");
  unit(p.ambient, "ambient");
  unit(p.diffuse, "diffuse");
  unit(p.specular, "specular");
  for (const double o : p.light_offset)
    if (!(std::abs(o) <= 4)) bad("light_offset " + std::to_string(o) + ", expected [-4, 4]");
  if (!(p.shininess >= 1 && p.shininess <= 1000))
    bad("shininess " + std::to_string(p.shininess) + ", expected [1, 1000]");
  // The width too: max - min overflows for a range such as [-1e308, 1e308].
  if (!(std::isfinite(p.range_min) && std::isfinite(p.range_max) && p.range_min < p.range_max &&
        std::isfinite(p.range_max - p.range_min)))
    bad("colour range [" + std::to_string(p.range_min) + ", " + std::to_string(p.range_max) +
        "], expected finite values with min < max and a finite width");
}

Image render_mesh(const MeshView& mesh, const Camera& camera, const RenderParams& params,
                  Span<const double> field, RenderStats* stats) {
  validate(params);
  if (camera.width < 1 || camera.width > kMaxImageSide || camera.height < 1 ||
      camera.height > kMaxImageSide)
    throw InvalidInput("render_mesh: camera image size " + std::to_string(camera.width) + "x" +
                       std::to_string(camera.height) + ", expected 1.." +
                       std::to_string(kMaxImageSide) + " pixels per side");
  const Index nv = mesh.num_vertices();
  if (mesh.y.size() != nv || mesh.z.size() != nv || mesh.triangles.size() % 3 != 0)
    throw InvalidInput("render_mesh: mesh has " + std::to_string(nv) + " x, " +
                       std::to_string(mesh.y.size()) + " y, " + std::to_string(mesh.z.size()) +
                       " z and " + std::to_string(mesh.triangles.size()) +
                       " triangle indices (expected #V each and a multiple of 3)");
  for (std::size_t k = 0; k < mesh.triangles.size(); ++k)
    if (mesh.triangles[k] >= nv)
      throw InvalidInput("render_mesh: face " + std::to_string(k / 3) + " uses vertex " +
                         std::to_string(mesh.triangles[k]) + ", mesh has " + std::to_string(nv));
  if (!field.empty() && field.size() != nv)
    throw InvalidInput("render_mesh: field has " + std::to_string(field.size()) +
                       " values, mesh has " + std::to_string(nv) + " vertices");
  if (params.shading == Shading::smooth &&
      (mesh.vf_offsets.size() != std::size_t(nv) + 1 || mesh.vf.size() != mesh.triangles.size()))
    throw InvalidInput(
        "render_mesh: smooth shading needs the vertex-face adjacency "
        "(a view of a mesh made by build_mesh)");

  Context c(mesh, camera, params, field);
  set_lights(c);
  project_vertices(c);
  setup_faces(c);
  if (params.shading == Shading::smooth) vertex_normals(c);

  Image out(camera.width, camera.height, params.background);
  const int bands = (camera.height + kBandRows - 1) / kBandRows;
  std::vector<std::uint64_t> covered(std::size_t(bands), 0);
  tbb::parallel_for(tbb::blocked_range<int>(0, bands, 1), [&](const auto& r) {
    std::vector<Sample> samples;
    std::vector<Rgb> colours;
    for (int band = r.begin(); band < r.end(); ++band) {
      const int oy0 = band * kBandRows, oy1 = std::min(oy0 + kBandRows, camera.height);
      covered[std::size_t(band)] = render_band(c, oy0, oy1, samples, colours, out);
    }
  });
  if (stats) {
    *stats = RenderStats{};
    for (const std::uint64_t n : covered) stats->covered_pixels += n;
    for (const std::uint8_t s : c.f.skipped) stats->skipped_faces += s;
    stats->drawn_faces = mesh.num_faces() - stats->skipped_faces;
  }
  return out;
}

}  // namespace psm::render
