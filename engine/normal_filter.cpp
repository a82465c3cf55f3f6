// Normal filtering (normal_filter.hpp): the face filter and the vertex fit, Jacobi both, each
// output element a function of the inputs alone (any chunking gives the same bits). Sums run in
// double over each face's or vertex's own neighbours in CSR order.
#include "engine/normal_filter.hpp"

#include "engine/buffer.hpp"
#include "engine/risk.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <string>

namespace psm {
namespace {

constexpr Index kGrain = 4096;
constexpr Index kChunk = 8192;  // fixed chunks for the one reduction (sigma_c): same sum always

template <class F>
void parallel_range(Index n, F&& f) {
  tbb::parallel_for(tbb::blocked_range<Index>(0, n, kGrain),
                    [&](const tbb::blocked_range<Index>& r) { f(r.begin(), r.end()); });
}

inline bool has_vertex(const Index* t, Index v) { return t[0] == v || t[1] == v || t[2] == v; }

// Calls g(face) once for every face != f sharing a vertex with f: all faces around corner 0,
// those around corner 1 without corner 0, those around corner 2 without corners 0 and 1.
template <class G>
inline void for_each_neighbour_face(const MeshView& m, Index f, G&& g) {
  const Index* t = &m.triangles[3 * std::size_t(f)];
  for (int c = 0; c < 3; ++c) {
    const Index v = t[c];
    for (Index k = m.vf_offsets[v]; k < m.vf_offsets[v + 1]; ++k) {
      const Index h = m.vf[k] / 3;
      if (h == f) continue;
      const Index* u = &m.triangles[3 * std::size_t(h)];
      if (c >= 1 && has_vertex(u, t[0])) continue;
      if (c == 2 && has_vertex(u, t[1])) continue;
      g(h);
    }
  }
}

}  // namespace

namespace detail {

void filter_normals_range(const MeshView& m, const float* centroid, const float* area,
                          const float* in, double sigma_c, double sigma_s, Index fb, Index fe,
                          float* out) {
  const double ic = 1.0 / (2.0 * sigma_c * sigma_c), is = 1.0 / (2.0 * sigma_s * sigma_s);
  for (Index f = fb; f < fe; ++f) {
    const float* cf = centroid + 3 * std::size_t(f);
    const float* nf = in + 3 * std::size_t(f);
    double s[3] = {area[f] * double(nf[0]), area[f] * double(nf[1]), area[f] * double(nf[2])};
    for_each_neighbour_face(m, f, [&](Index g) {
      const float* cg = centroid + 3 * std::size_t(g);
      const float* ng = in + 3 * std::size_t(g);
      const double dc0 = double(cf[0]) - cg[0], dc1 = double(cf[1]) - cg[1],
                   dc2 = double(cf[2]) - cg[2];
      const double dn0 = double(nf[0]) - ng[0], dn1 = double(nf[1]) - ng[1],
                   dn2 = double(nf[2]) - ng[2];
      const double w = area[g] * std::exp(-(dc0 * dc0 + dc1 * dc1 + dc2 * dc2) * ic -
                                          (dn0 * dn0 + dn1 * dn1 + dn2 * dn2) * is);
      s[0] += w * ng[0], s[1] += w * ng[1], s[2] += w * ng[2];
    });
    const double l = std::sqrt(s[0] * s[0] + s[1] * s[1] + s[2] * s[2]);
    float* o = out + 3 * std::size_t(f);
    if (l > 0 && std::isfinite(l))
      o[0] = float(s[0] / l), o[1] = float(s[1] / l), o[2] = float(s[2] / l);
    else
      o[0] = nf[0], o[1] = nf[1], o[2] = nf[2];
  }
}

void fit_vertices_range(const MeshView& m, const float* normal, const std::uint8_t* keep,
                        const Real* px, const Real* py, const Real* pz, Index vb, Index ve,
                        Real* ox, Real* oy, Real* oz) {
  for (Index v = vb; v < ve; ++v) {
    ox[v] = px[v], oy[v] = py[v], oz[v] = pz[v];
    if (keep && keep[v]) continue;
    double d[3] = {0, 0, 0};
    int used = 0;
    for (Index k = m.vf_offsets[v]; k < m.vf_offsets[v + 1]; ++k) {
      const Index f = m.vf[k] / 3;
      const float* n = normal + 3 * std::size_t(f);
      if (n[0] == 0 && n[1] == 0 && n[2] == 0) continue;
      const Index* t = &m.triangles[3 * std::size_t(f)];
      // c_f - x_v on differences (small next to the coordinates: little cancellation).
      double e[3] = {0, 0, 0};
      for (int c = 0; c < 3; ++c) {
        e[0] += double(px[t[c]]) - px[v];
        e[1] += double(py[t[c]]) - py[v];
        e[2] += double(pz[t[c]]) - pz[v];
      }
      const double h = (n[0] * e[0] + n[1] * e[1] + n[2] * e[2]) / 3.0;
      d[0] += h * n[0], d[1] += h * n[1], d[2] += h * n[2];
      ++used;
    }
    if (used == 0) continue;
    const double nx = px[v] + d[0] / used, ny = py[v] + d[1] / used, nz = pz[v] + d[2] / used;
    if (std::isfinite(nx) && std::isfinite(ny) && std::isfinite(nz))
      ox[v] = Real(nx), oy[v] = Real(ny), oz[v] = Real(nz);
  }
}

}  // namespace detail

NormalFilter::NormalFilter(const MeshView& mesh, Span<const Real> x, Span<const Real> y,
                           Span<const Real> z, double sigma_s)
    : mesh_(mesh), sigma_s_(sigma_s) {
  const char* who = "NormalFilter";
  detail::check_view(who, mesh);
  detail::check_positive(who, "sigma_s", sigma_s);
  const Index nv = mesh.num_vertices(), nf = mesh.num_faces();
  if (x.size() != nv || y.size() != nv || z.size() != nv)
    throw InvalidInput(std::string(who) + ": positions have " + std::to_string(x.size()) +
                       " entries, the mesh " + std::to_string(nv) + " vertices");
  centroid_.assign(3 * std::size_t(nf), 0.0f);
  area_.assign(nf, 0.0f);
  normal_.assign(3 * std::size_t(nf), 0.0f);
  next_.assign(3 * std::size_t(nf), 0.0f);
  parallel_range(nf, [&](Index b, Index e) {
    for (Index f = b; f < e; ++f) {
      const Index* t = &mesh.triangles[3 * std::size_t(f)];
      const double a[3] = {x[t[0]], y[t[0]], z[t[0]]};
      const double u[3] = {double(x[t[1]]) - a[0], double(y[t[1]]) - a[1], double(z[t[1]]) - a[2]};
      const double w[3] = {double(x[t[2]]) - a[0], double(y[t[2]]) - a[1], double(z[t[2]]) - a[2]};
      const double c[3] = {u[1] * w[2] - u[2] * w[1], u[2] * w[0] - u[0] * w[2],
                           u[0] * w[1] - u[1] * w[0]};
      const double l = std::sqrt(c[0] * c[0] + c[1] * c[1] + c[2] * c[2]);
      float* cf = &centroid_[3 * std::size_t(f)];
      for (int d = 0; d < 3; ++d) cf[d] = float(a[d] + (u[d] + w[d]) / 3.0);
      if (l > 0 && std::isfinite(l)) {
        area_[f] = float(0.5 * l);
        for (int d = 0; d < 3; ++d) normal_[3 * std::size_t(f) + d] = float(c[d] / l);
      }
    }
  });
  // sigma_c: mean centroid distance over neighbouring face pairs, in fixed chunks.
  const Index chunks = (nf + kChunk - 1) / kChunk;
  std::vector<std::array<double, 2>> part(chunks, {0.0, 0.0});
  tbb::parallel_for(Index(0), chunks, [&](Index ch) {
    double s = 0, cnt = 0;
    for (Index f = ch * kChunk, fe = std::min(nf, (ch + 1) * kChunk); f < fe; ++f) {
      const float* cf = &centroid_[3 * std::size_t(f)];
      for_each_neighbour_face(mesh, f, [&](Index g) {
        const float* cg = &centroid_[3 * std::size_t(g)];
        const double d0 = double(cf[0]) - cg[0], d1 = double(cf[1]) - cg[1],
                     d2 = double(cf[2]) - cg[2];
        s += std::sqrt(d0 * d0 + d1 * d1 + d2 * d2);
        cnt += 1;
      });
    }
    part[ch] = {s, cnt};
  });
  double s = 0, cnt = 0;
  for (const auto& p : part) s += p[0], cnt += p[1];
  sigma_c_ = cnt > 0 ? s / cnt : 0.0;
}

void NormalFilter::filter(int count) {
  if (count < 0) throw InvalidInput("NormalFilter::filter: count is negative");
  // All centroids coincide (no length): nothing to filter against; the normals are all zero.
  if (!(sigma_c_ > 0)) {
    done_ += count;
    return;
  }
  const Index nf = mesh_.num_faces();
  for (int k = 0; k < count; ++k) {
    parallel_range(nf, [&](Index b, Index e) {
      detail::filter_normals_range(mesh_, centroid_.data(), area_.data(), normal_.data(),
                                   sigma_c_, sigma_s_, b, e, next_.data());
    });
    normal_.swap(next_);
    ++done_;
  }
}

void NormalFilter::fit(int iterations, Span<const std::uint8_t> keep, Span<const Real> x0,
                       Span<const Real> y0, Span<const Real> z0, Span<Real> ox, Span<Real> oy,
                       Span<Real> oz, Span<Real> tx, Span<Real> ty, Span<Real> tz) const {
  const char* who = "NormalFilter::fit";
  const Index nv = mesh_.num_vertices();
  if (iterations < 0) throw InvalidInput(std::string(who) + ": iterations is negative");
  if (!keep.empty() && keep.size() != nv)
    throw InvalidInput(std::string(who) + ": keep has " + std::to_string(keep.size()) +
                       " entries, expected 0 or " + std::to_string(nv));
  detail::check_outputs(who, nv, x0, y0, z0, ox, oy, oz);
  detail::check_outputs(who, nv, x0, y0, z0, tx, ty, tz);
  detail::check_outputs(who, nv, Span<const Real>(ox.data(), nv), Span<const Real>(oy.data(), nv),
                        Span<const Real>(oz.data(), nv), tx, ty, tz);
  std::copy(x0.begin(), x0.end(), ox.begin());
  std::copy(y0.begin(), y0.end(), oy.begin());
  std::copy(z0.begin(), z0.end(), oz.begin());
  const std::uint8_t* kp = keep.empty() ? nullptr : keep.data();
  // Double buffering between out and scratch; the parity puts the last iteration into out.
  const Real *cx = x0.data(), *cy = y0.data(), *cz = z0.data();
  for (int k = 0; k < iterations; ++k) {
    const bool to_out = ((iterations - k) % 2) == 1;
    Real* wx = to_out ? ox.data() : tx.data();
    Real* wy = to_out ? oy.data() : ty.data();
    Real* wz = to_out ? oz.data() : tz.data();
    parallel_range(nv, [&](Index b, Index e) {
      detail::fit_vertices_range(mesh_, normal_.data(), kp, cx, cy, cz, b, e, wx, wy, wz);
    });
    cx = wx, cy = wy, cz = wz;
  }
}

int normal_filter_stage(const MeshView& mesh, const SmoothParams& params, const RiskTracker& risk,
                        double r0, Span<Real> out_x, Span<Real> out_y, Span<Real> out_z) {
  static constexpr int kSchedule[] = {1, 2, 3, 5, 8, 12, 20, 30, 40, 60, 80, 100, 130, 160, 200};
  const Index nv = mesh.num_vertices();
  const std::size_t n = nv;
  const char* who = "normal_filter_stage";
  detail::check_view(who, mesh);
  if (out_x.size() != n || out_y.size() != n || out_z.size() != n || risk.probe().size() != 3 * n)
    throw InvalidInput(std::string(who) + ": the iterate or the tracker does not match the " +
                       std::to_string(nv) + " vertices of the mesh");
  if (!(params.normal_filter_max >= 0 && params.normal_filter_max <= 200))
    throw InvalidInput(std::string(who) + ": normal_filter_max must be in [0, 200], got " +
                       std::to_string(params.normal_filter_max));
  if (!params.pinned.empty() && params.pinned.size() != n)
    throw InvalidInput(std::string(who) + ": pinned has " + std::to_string(params.pinned.size()) +
                       " entries, expected 0 or " + std::to_string(nv));
  // No noise (or no stage asked for, or nothing to filter): the iterate stays.
  if (params.normal_filter_max == 0 || !(risk.sigma() > 0) || mesh.num_faces() == 0) return 0;
  std::vector<std::uint8_t> keep(n, 0);
  for (Index i = 0; i < nv; ++i) {
    const std::uint8_t f = mesh.vertex_flags[i];
    keep[i] = (f & kIsolated) || (params.boundary == Boundary::fixed && (f & kBoundary)) ||
              (!params.pinned.empty() && params.pinned[i]);
  }
  // Five position buffers: the stage's input b and its perturbed copy b2 = b + eps J p, the
  // candidate q, its perturbed twin q2 (then the finite difference), fit scratch t.
  Buffer<Real> buf(15 * n);
  const auto part = [&](int k) { return Span<Real>(buf.data() + k * n, n); };
  const Span<Real> bx = part(0), by = part(1), bz = part(2), b2x = part(3), b2y = part(4),
                   b2z = part(5), qx = part(6), qy = part(7), qz = part(8), q2x = part(9),
                   q2y = part(10), q2z = part(11), tx = part(12), ty = part(13), tz = part(14);
  // Perturbation 0.05 sigma along the probe: small enough for the filter's range weights to
  // stay in their linear regime, large enough over float rounding of the coordinates.
  const double eps = 0.05 * risk.sigma();
  const Span<const Real> jp = risk.probe();
  std::copy(out_x.begin(), out_x.end(), bx.begin());
  std::copy(out_y.begin(), out_y.end(), by.begin());
  std::copy(out_z.begin(), out_z.end(), bz.begin());
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 8192),
                    [&](const tbb::blocked_range<std::size_t>& r) {
                      for (std::size_t i = r.begin(); i < r.end(); ++i) {
                        b2x[i] = Real(bx[i] + eps * jp[i]);
                        b2y[i] = Real(by[i] + eps * jp[n + i]);
                        b2z[i] = Real(bz[i] + eps * jp[2 * n + i]);
                      }
                    });
  NormalFilter f1(mesh, bx, by, bz, params.normal_sigma_s);
  NormalFilter f2(mesh, b2x, b2y, b2z, params.normal_sigma_s);
  double best = r0;
  int kept = 0;
  std::vector<Real> diff(3 * n);
  for (const int count : kSchedule) {
    const int target = std::min(count, params.normal_filter_max);
    if (target <= kept || target <= f1.normal_iterations()) break;
    if (params.cancel && params.cancel()) throw Cancelled();  // out holds the best so far
    f1.filter(target - f1.normal_iterations());
    f2.filter(target - f2.normal_iterations());
    f1.fit(kDefaultVertexIterations, keep, bx, by, bz, qx, qy, qz, tx, ty, tz);
    f2.fit(kDefaultVertexIterations, keep, b2x, b2y, b2z, q2x, q2y, q2z, tx, ty, tz);
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 8192),
                      [&](const tbb::blocked_range<std::size_t>& r) {
                        for (std::size_t i = r.begin(); i < r.end(); ++i) {
                          diff[i] = Real((double(q2x[i]) - qx[i]) / eps);
                          diff[n + i] = Real((double(q2y[i]) - qy[i]) / eps);
                          diff[2 * n + i] = Real((double(q2z[i]) - qz[i]) / eps);
                        }
                      });
    const double r = risk.risk(qx, qy, qz, diff);
    if (!(r < best)) break;
    best = r;
    kept = target;
    std::copy(qx.begin(), qx.end(), out_x.begin());
    std::copy(qy.begin(), qy.end(), out_y.begin());
    std::copy(qz.begin(), qz.end(), out_z.begin());
  }
  return kept;
}

BaselineStats normal_filter_smooth(const MeshView& mesh, const NormalFilterParams& params,
                                   Span<Real> out_x, Span<Real> out_y, Span<Real> out_z) {
  using clock = std::chrono::steady_clock;
  const auto t0 = clock::now();
  const char* who = "normal_filter_smooth";
  detail::check_common(who, mesh, params.normal_iterations, params);
  detail::check_range(who, "vertex_iterations", params.vertex_iterations, 0, 1e6);
  detail::check_positive(who, "sigma_s", params.sigma_s);
  detail::check_outputs(who, mesh, out_x, out_y, out_z);
  BaselineStats st;
  st.mean_edge = mean_edge_length(mesh);
  const std::vector<std::uint8_t> keep = detail::keep_mask(mesh, params, st.fixed_vertices);
  NormalFilter nf(mesh, mesh.x, mesh.y, mesh.z, params.sigma_s);
  for (int k = 0; k < params.normal_iterations; ++k) {
    if (params.cancel && params.cancel()) {
      std::copy(mesh.x.begin(), mesh.x.end(), out_x.begin());
      std::copy(mesh.y.begin(), mesh.y.end(), out_y.begin());
      std::copy(mesh.z.begin(), mesh.z.end(), out_z.begin());
      throw Cancelled();
    }
    nf.filter(1);
    st.iterations_run = k + 1;
    if (params.progress)
      params.progress(k + 1, std::chrono::duration<double>(clock::now() - t0).count());
  }
  const std::size_t nv = mesh.num_vertices();
  Buffer<Real> scratch(3 * nv);
  const int fit_iterations = params.normal_iterations > 0 ? params.vertex_iterations : 0;
  nf.fit(fit_iterations, keep, mesh.x, mesh.y, mesh.z, out_x, out_y, out_z,
         Span<Real>(scratch.data(), nv), Span<Real>(scratch.data() + nv, nv),
         Span<Real>(scratch.data() + 2 * nv, nv));
  double md = 0;
  for (std::size_t i = 0; i < nv; ++i) {
    const double a = double(out_x[i]) - mesh.x[i], b = double(out_y[i]) - mesh.y[i],
                 c = double(out_z[i]) - mesh.z[i];
    md = std::max(md, std::sqrt(a * a + b * b + c * c));
  }
  st.max_displacement = md;
  st.seconds = std::chrono::duration<double>(clock::now() - t0).count();
  return st;
}

}  // namespace psm
