// Non-iterative, feature-preserving mesh smoothing.
//
// Based on: T. R. Jones, F. Durand, M. Desbrun, "Non-iterative, feature-preserving mesh
// smoothing", SIGGRAPH 2003 (ACM TOG 22(3)):
//  - eq. (1)/(2): p' = (1/k(p)) sum_q P_q(p) a_q f(|c_q - p|) g(|P_q(p) - p|), k(p) the sum of
//    the weights, f and g Gaussians, P_q the projection onto the plane of triangle q;
//  - section 3.2, mollification: the normals used by P_q are those of a mesh smoothed by one
//    non-robust pass (no influence weight, P_q(p) := c_q) with spatial width sigma_f / 2;
//  - the spatial support is cut at 2 sigma_f (SPEC 4), found with a kd-tree over the centroids.
// Written in the displacement form p' = p - sum_q w_q s_q n_q / sum_q w_q, s_q = (p - c_q).n_q,
// which is the same sum (P_q(p) = p - s_q n_q and |P_q(p) - p| = |s_q|) without the cancellation
// of summing absolute coordinates.
//
// Jacobi: a pass reads the positions of pass k (centroids, areas, normals and the tree are built
// from them) and writes pass k + 1. The tree returns hits sorted by face index, so every sum has
// a fixed order and the result does not depend on the thread count.
#include "engine/nim.hpp"

#include "engine/buffer.hpp"
#include "engine/neighbors.hpp"

#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

namespace psm {
namespace {

constexpr Index kGrain = 1024;  // vertices per task (each runs a kd-tree query)

struct Faces {  // Buffer: huge pages, no zero fill (every entry is written by a face pass)
  Buffer<Real> cx, cy, cz;  // #F centroids
  Buffer<Real> area;        // #F
  Buffer<Real> nx, ny, nz;  // #F unit normals (mollified or own), 0 when undefined

  void resize(Index nf) {
    for (auto* v : {&cx, &cy, &cz, &area, &nx, &ny, &nz}) v->resize(nf);
  }
};

struct Scratch {
  std::vector<Index> hits;
  std::vector<double> expo;
};

// Centroid, area and (own) unit normal of faces [b, e) at positions x, y, z.
void faces_range(const MeshView& m, const Real* x, const Real* y, const Real* z, Faces& f, Index b,
                 Index e, bool normals) {
  const Index* tri = m.triangles.data();
  for (Index q = b; q < e; ++q) {
    const Index* t = tri + 3 * std::size_t(q);
    const double ax = x[t[0]], ay = y[t[0]], az = z[t[0]];
    const double ux = x[t[1]] - ax, uy = y[t[1]] - ay, uz = z[t[1]] - az;
    const double vx = x[t[2]] - ax, vy = y[t[2]] - ay, vz = z[t[2]] - az;
    f.cx[q] = Real(ax + (ux + vx) / 3);
    f.cy[q] = Real(ay + (uy + vy) / 3);
    f.cz[q] = Real(az + (uz + vz) / 3);
    const double nx = uy * vz - uz * vy, ny = uz * vx - ux * vz, nz = ux * vy - uy * vx;
    const double len = std::sqrt(nx * nx + ny * ny + nz * nz);
    const bool ok = len > 0 && std::isfinite(len);
    f.area[q] = ok ? Real(0.5 * len) : Real(0);
    if (normals) {
      f.nx[q] = ok ? Real(nx / len) : Real(0);
      f.ny[q] = ok ? Real(ny / len) : Real(0);
      f.nz[q] = ok ? Real(nz / len) : Real(0);
    }
  }
}

// Unit normals of faces [b, e) at the mollified positions mx, my, mz.
void mollified_normals_range(const MeshView& m, const Real* mx, const Real* my, const Real* mz,
                             Faces& f, Index b, Index e) {
  const Index* tri = m.triangles.data();
  for (Index q = b; q < e; ++q) {
    const Index* t = tri + 3 * std::size_t(q);
    const double ux = double(mx[t[1]]) - mx[t[0]], uy = double(my[t[1]]) - my[t[0]],
                 uz = double(mz[t[1]]) - mz[t[0]];
    const double vx = double(mx[t[2]]) - mx[t[0]], vy = double(my[t[2]]) - my[t[0]],
                 vz = double(mz[t[2]]) - mz[t[0]];
    const double nx = uy * vz - uz * vy, ny = uz * vx - ux * vz, nz = ux * vy - uy * vx;
    const double len = std::sqrt(nx * nx + ny * ny + nz * nz);
    const bool ok = len > 0 && std::isfinite(len);
    f.nx[q] = ok ? Real(nx / len) : Real(0);
    f.ny[q] = ok ? Real(ny / len) : Real(0);
    f.nz[q] = ok ? Real(nz / len) : Real(0);
  }
}

// Mollification pass at vertex p (section 3.2): sum_q a_q f_m(|c_q - p|) c_q / sum(...), f_m of
// sigma sigma_m over the centroids within radius. Written as p + mean offset. False if no face
// with area is in reach.
bool mollify_vertex(const Faces& f, const PointIndex& tree, double sigma_m, double radius,
                    const double p[3], Scratch& s, double o[3]) {
  tree.radius_search({p[0], p[1], p[2]}, radius, s.hits);
  const double inv = 1.0 / (2 * sigma_m * sigma_m);
  double sw = 0, sx = 0, sy = 0, sz = 0;
  for (Index q : s.hits) {
    const double dx = f.cx[q] - p[0], dy = f.cy[q] - p[1], dz = f.cz[q] - p[2];
    // Within radius = 2 sigma_m the exponent is at most 2: no underflow to guard against.
    const double w = double(f.area[q]) * std::exp(-(dx * dx + dy * dy + dz * dz) * inv);
    sw += w;
    sx += w * dx, sy += w * dy, sz += w * dz;
  }
  if (!(sw > 0)) return false;
  o[0] = p[0] + sx / sw, o[1] = p[1] + sy / sw, o[2] = p[2] + sz / sw;
  return true;
}

// The robust filter at vertex p (eq. 2), displacement form. False if no face contributes.
bool filter_vertex(const Faces& f, const PointIndex& tree, double sigma_f, double sigma_g,
                   double radius, const double p[3], Scratch& s, double o[3]) {
  tree.radius_search({p[0], p[1], p[2]}, radius, s.hits);
  const double inf = 1.0 / (2 * sigma_f * sigma_f), ing = 1.0 / (2 * sigma_g * sigma_g);
  s.expo.resize(s.hits.size());
  double emin = std::numeric_limits<double>::infinity();
  for (std::size_t k = 0; k < s.hits.size(); ++k) {
    const Index q = s.hits[k];
    double e = std::numeric_limits<double>::infinity();  // excluded
    if (f.area[q] > 0 && (f.nx[q] != 0 || f.ny[q] != 0 || f.nz[q] != 0)) {
      const double dx = p[0] - f.cx[q], dy = p[1] - f.cy[q], dz = p[2] - f.cz[q];
      const double sd = dx * f.nx[q] + dy * f.ny[q] + dz * f.nz[q];  // signed plane distance
      e = (dx * dx + dy * dy + dz * dz) * inf + sd * sd * ing;
    }
    s.expo[k] = e;
    emin = std::min(emin, e);
  }
  if (!std::isfinite(emin)) return false;
  // Shift by the smallest exponent: the largest weight is a_q, nothing underflows to 0/0.
  double sw = 0, sx = 0, sy = 0, sz = 0;
  for (std::size_t k = 0; k < s.hits.size(); ++k) {
    if (!std::isfinite(s.expo[k])) continue;
    const Index q = s.hits[k];
    const double dx = p[0] - f.cx[q], dy = p[1] - f.cy[q], dz = p[2] - f.cz[q];
    const double sd = dx * f.nx[q] + dy * f.ny[q] + dz * f.nz[q];
    const double w = double(f.area[q]) * std::exp(emin - s.expo[k]);
    sw += w;
    sx -= w * sd * f.nx[q], sy -= w * sd * f.ny[q], sz -= w * sd * f.nz[q];
  }
  if (!(sw > 0)) return false;
  o[0] = p[0] + sx / sw, o[1] = p[1] + sy / sw, o[2] = p[2] + sz / sw;
  return true;
}

}  // namespace

BaselineStats nim_smooth(const MeshView& mesh, const NimParams& params, Span<Real> out_x,
                         Span<Real> out_y, Span<Real> out_z) {
  using clock = std::chrono::steady_clock;
  const auto t0 = clock::now();
  const char* who = "nim_smooth";
  if (params.sigma_f)
    detail::check_positive(who, "sigma_f", *params.sigma_f);
  else
    detail::check_range(who, "sigma_f_rel", params.sigma_f_rel, 0, 8, true, false);
  if (params.sigma_g)
    detail::check_positive(who, "sigma_g", *params.sigma_g);
  else
    detail::check_positive(who, "sigma_g_rel", params.sigma_g_rel);
  detail::check_range(who, "support", params.support, 0, 8, true, false);
  detail::check_common(who, mesh, params.iterations, params);
  detail::check_outputs(who, mesh, out_x, out_y, out_z);

  BaselineStats st;
  const std::vector<std::uint8_t> keep_v = detail::keep_mask(mesh, params, st.fixed_vertices);
  const std::uint8_t* keep = keep_v.data();
  st.mean_edge = mean_edge_length(mesh);
  const double sigma_f = params.sigma_f ? *params.sigma_f : params.sigma_f_rel * st.mean_edge;
  if (params.sigma_f && st.mean_edge > 0 && *params.sigma_f > 8 * st.mean_edge)
    throw InvalidInput(std::string(who) + ": sigma_f is " + detail::num(*params.sigma_f) + ", " +
                       detail::num(*params.sigma_f / st.mean_edge) +
                       " mean edge lengths; at most 8 (sigma_f_rel's limit)");
  const double sigma_g = params.sigma_g ? *params.sigma_g : params.sigma_g_rel * st.mean_edge;
  // Relative sigmas of a mesh without length (e == 0) are 0: nothing can move.
  const bool frozen =
      !(sigma_f > 0 && std::isfinite(sigma_f) && sigma_g > 0 && std::isfinite(sigma_g));
  const double radius = params.support * sigma_f;
  const double sigma_m = sigma_f / 2;  // section 3.2: mollify with half the spatial width
  const double radius_m = params.support * sigma_m;

  const Index nv = mesh.num_vertices(), nf = mesh.num_faces();
  Faces faces;
  Buffer<Real> moll;  // 3 #V mollified positions
  tbb::enumerable_thread_specific<Scratch> scratch;
  detail::run_jacobi(
      mesh, params.iterations, params, out_x, out_y, out_z,
      [&](int, const Real* x, const Real* y, const Real* z, Real* ox, Real* oy, Real* oz) {
        if (frozen || nf == 0) {
          std::copy(x, x + nv, ox), std::copy(y, y + nv, oy), std::copy(z, z + nv, oz);
          return std::uint64_t(nv - st.fixed_vertices);
        }
        faces.resize(nf);
        tbb::parallel_for(tbb::blocked_range<Index>(0, nf, 4 * kGrain),
                          [&](const tbb::blocked_range<Index>& r) {
                            faces_range(mesh, x, y, z, faces, r.begin(), r.end(), !params.mollify);
                          });
        const PointIndex tree(faces.cx, faces.cy, faces.cz);
        if (params.mollify) {
          moll.resize(3 * std::size_t(nv));
          Real* mx = moll.data();
          Real *my = mx + nv, *mz = my + nv;
          tbb::parallel_for(tbb::blocked_range<Index>(0, nv, kGrain),
                            [&](const tbb::blocked_range<Index>& r) {
                              Scratch& s = scratch.local();
                              for (Index i = r.begin(); i < r.end(); ++i) {
                                const double p[3] = {x[i], y[i], z[i]};
                                double o[3] = {p[0], p[1], p[2]};
                                // Every vertex of a face shapes its normal: fixed ones too.
                                if (!(mesh.vertex_flags[i] & kIsolated))
                                  mollify_vertex(faces, tree, sigma_m, radius_m, p, s, o);
                                mx[i] = Real(o[0]), my[i] = Real(o[1]), mz[i] = Real(o[2]);
                              }
                            });
          tbb::parallel_for(tbb::blocked_range<Index>(0, nf, 4 * kGrain),
                            [&](const tbb::blocked_range<Index>& r) {
                              mollified_normals_range(mesh, mx, my, mz, faces, r.begin(), r.end());
                            });
        }
        return tbb::parallel_reduce(
            tbb::blocked_range<Index>(0, nv, kGrain), std::uint64_t(0),
            [&](const tbb::blocked_range<Index>& r, std::uint64_t bad) {
              Scratch& s = scratch.local();
              for (Index i = r.begin(); i < r.end(); ++i) {
                Real res[3] = {x[i], y[i], z[i]};
                if (!keep[i]) {
                  const double p[3] = {x[i], y[i], z[i]};
                  double o[3] = {0, 0, 0};
                  bool moved = filter_vertex(faces, tree, sigma_f, sigma_g, radius, p, s, o);
                  const Real q[3] = {Real(o[0]), Real(o[1]), Real(o[2])};
                  moved =
                      moved && std::isfinite(q[0]) && std::isfinite(q[1]) && std::isfinite(q[2]);
                  if (moved)
                    res[0] = q[0], res[1] = q[1], res[2] = q[2];
                  else
                    ++bad;
                }
                ox[i] = res[0], oy[i] = res[1], oz[i] = res[2];
              }
              return bad;
            },
            [](std::uint64_t a, std::uint64_t b) { return a + b; });
      },
      t0, st);
  return st;
}

}  // namespace psm
