// PSM smoothing: parameter validation, the per-iteration pipeline and its parallel driver.
//
// Based on: A. F. El Ouafdi, D. Ziou, H. Krim, "A smart stochastic approach for manifolds
// smoothing", SGP 2008, Algorithm 1: per iteration, the diffusion tensor of eq. (3) from the
// principal curvatures (conductance eq. 15), the transition weights of eq. (13) with the area
// weights of eq. (10), and the update of eq. (14). Curvature: S. Rusinkiewicz, "Estimating
// Curvatures and Their Derivatives on Triangle Meshes", 3DPVT 2004 (see curvature.cpp). As fixed
// by SPEC sections 1 and 2; where SPEC and paper differ, SPEC is followed (noted at the code).
//
// One iteration = four passes, each a tbb::parallel_for over blocked ranges with its own reused
// affinity_partitioner (the same ranges land on the same threads every iteration, so their data
// stay in that core's cache):
//   1. vertex normals and frames (vertices; curvature_kernels)
//   2. face records              (faces;    curvature_kernels, vectorised over blocks of faces)
//   3. curvature, metric, alpha  (vertices; psm_kernels::metric_range)
//   4. Jacobi update             (vertices; psm_kernels::update_range), run on each chunk right
//                                after pass 3 on the same chunk (one parallel loop for both)
// Each pass reads the previous passes and iteration k's positions and writes only its own slots,
// so the result is bitwise identical for any thread count and equal to the serial reference,
// which calls the same range functions once over the whole range.
#include "engine/psm.hpp"

#include "engine/buffer.hpp"
#include "engine/detail/curvature_kernels.hpp"
#include "engine/detail/psm_kernels.hpp"
#include "engine/smoother.hpp"  // detail::check_view, detail::check_outputs (shared checks)

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>
#include <tbb/partitioner.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

namespace psm {

struct StepWorkspace::Impl {
  // Buffer: no zero fill, huge pages (buffer.hpp); every entry is written by its pass.
  Buffer<detail::VertexFrame> frames;   // #V: position, normal, tangent u
  Buffer<detail::FaceRecord> faces;     // #F
  Buffer<detail::VertexMetric> metric;  // #V
  Buffer<Real> alpha;                   // #E2
  tbb::affinity_partitioner ap_frames, ap_faces, ap_metric;

  void size_for(const MeshView& m) {
    frames.resize(m.num_vertices());
    faces.resize(m.num_faces());
    metric.resize(m.num_vertices());
    alpha.resize(m.vv.size());
  }
};

StepWorkspace::StepWorkspace() : impl_(std::make_unique<Impl>()) {}
StepWorkspace::~StepWorkspace() = default;
StepWorkspace::StepWorkspace(StepWorkspace&&) noexcept = default;
StepWorkspace& StepWorkspace::operator=(StepWorkspace&&) noexcept = default;

namespace {

// Vertices (or faces) per task. Large enough to amortise scheduling, small enough for balance
// on a few cores and for the affinity partitioner to have chunks to place.
constexpr Index kGrain = 4096;

std::string num(double v) {
  std::string s = std::to_string(v);
  return s;
}

void check_positive(const char* who, const char* name, double v) {
  if (!(v > 0) || !std::isfinite(v))
    throw InvalidInput(std::string(who) + ": " + name + " must be > 0 and finite, got " + num(v));
}

// Runs f(begin, end) over [0, n): one call (serial reference) or TBB chunks.
template <class F>
void for_range(bool parallel, Index n, tbb::affinity_partitioner& ap, F&& f) {
  if (!parallel) {
    f(Index(0), n);
    return;
  }
  tbb::parallel_for(tbb::blocked_range<Index>(0, n, kGrain),
                    [&](const tbb::blocked_range<Index>& r) { f(r.begin(), r.end()); }, ap);
}

// Integer sum of f over chunks: exact, so the order does not matter.
template <class F>
Index sum_range(bool parallel, Index n, tbb::affinity_partitioner& ap, F&& f) {
  if (!parallel) return f(Index(0), n);
  return tbb::parallel_reduce(
      tbb::blocked_range<Index>(0, n, kGrain), Index(0),
      [&](const tbb::blocked_range<Index>& r, Index acc) { return acc + f(r.begin(), r.end()); },
      [](Index a, Index b) { return a + b; }, ap);
}

// Passes 1-2 (frames, face records) at positions p.
void prepare_faces(const MeshView& topo, const detail::StepConsts& c, const detail::Coords& p,
                   StepWorkspace::Impl& w, bool parallel) {
  const Index nv = topo.num_vertices(), nf = topo.num_faces();
  w.size_for(topo);
  detail::FramesOut fo = w.frames.data();
  const detail::Frames fr = w.frames.data();
  for_range(parallel, nv, w.ap_frames,
            [&](Index b, Index e) { detail::frames_range(topo, p, c.s, b, e, fo); });
  detail::FaceRecord* faces = w.faces.data();
  for_range(parallel, nf, w.ap_faces,
            [&](Index b, Index e) { detail::faces_range(topo, fr, c.s, b, e, faces); });
}

// Passes 1-3 (everything the update needs) at positions p.
Index prepare(const MeshView& topo, const detail::StepConsts& c, const std::uint8_t* pinned,
              const detail::Coords& p, StepWorkspace::Impl& w, bool parallel) {
  prepare_faces(topo, c, p, w, parallel);
  const detail::Frames fr = w.frames.data();
  const detail::FaceRecord* faces = w.faces.data();
  detail::VertexMetric* metric = w.metric.data();
  Real* alpha = w.alpha.data();
  return sum_range(parallel, topo.num_vertices(), w.ap_metric, [&](Index b, Index e) {
    return detail::metric_range(topo, c, pinned, fr, faces, b, e, metric, alpha);
  });
}

StepStats step(const MeshView& topo, const StepParams& params, Span<const std::uint8_t> pinned,
               Span<const Real> x, Span<const Real> y, Span<const Real> z, Span<Real> ox,
               Span<Real> oy, Span<Real> oz, StepWorkspace& ws, bool parallel) {
  StepWorkspace::Impl& w = ws.impl();
  const detail::StepConsts c = detail::step_consts(params);
  const detail::Coords p{x.data(), y.data(), z.data()};
  StepStats st;
  prepare_faces(topo, c, p, w, parallel);
  // Passes 3 and 4 fused per chunk: the update of vertex i reads only i's own metric record and
  // i's own ring of alpha slots, which metric_range writes for the same chunk just before, so
  // the chunk's metric and alpha are still in cache (no round trip through memory) and the
  // result is exactly that of two separate passes.
  const detail::Frames fr = w.frames.data();
  const detail::FaceRecord* faces = w.faces.data();
  detail::VertexMetric* metric = w.metric.data();
  Real* alpha = w.alpha.data();
  const std::uint8_t* pin = pinned.empty() ? nullptr : pinned.data();
  Real* px = ox.data();
  Real* py = oy.data();
  Real* pz = oz.data();
  st.unusable = sum_range(parallel, topo.num_vertices(), w.ap_metric, [&](Index b, Index e) {
    const Index u = detail::metric_range(topo, c, pin, fr, faces, b, e, metric, alpha);
    detail::update_range(topo, c, metric, alpha, p, b, e, px, py, pz);
    return u;
  });
  return st;
}

void check_step_args(const MeshView& topo, const StepParams& params,
                     Span<const std::uint8_t> pinned, Span<const Real> x, Span<const Real> y,
                     Span<const Real> z, Span<Real> ox, Span<Real> oy, Span<Real> oz) {
  const char* who = "psm_step";
  detail::check_view(who, topo);
  const std::size_t nv = topo.num_vertices();
  if (x.size() != nv || y.size() != nv || z.size() != nv)
    throw InvalidInput(std::string(who) + ": x, y, z have " + std::to_string(x.size()) + ", " +
                       std::to_string(y.size()) + ", " + std::to_string(z.size()) +
                       " elements, mesh has " + std::to_string(nv) + " vertices");
  if (!pinned.empty() && pinned.size() != nv)
    throw InvalidInput(std::string(who) + ": pinned has " + std::to_string(pinned.size()) +
                       " elements, expected 0 or " + std::to_string(nv));
  detail::check_outputs(who, nv, x, y, z, ox, oy, oz);
  check_positive(who, "tau", params.tau);
  check_positive(who, "lambda", params.lambda);
  check_positive(who, "mean_edge", params.mean_edge);
}

// Largest |a - b| over vertices, in double; max is order-free, so parallel is deterministic.
double max_displacement(Span<const Real> x, Span<const Real> y, Span<const Real> z,
                        Span<const Real> ox, Span<const Real> oy, Span<const Real> oz,
                        bool parallel) {
  auto f = [&](Index b, Index e, double acc) {
    for (Index i = b; i < e; ++i) {
      const double dx = double(ox[i]) - x[i], dy = double(oy[i]) - y[i], dz = double(oz[i]) - z[i];
      acc = std::max(acc, std::sqrt(dx * dx + dy * dy + dz * dz));
    }
    return acc;
  };
  const Index n = Index(x.size());
  if (!parallel) return f(0, n, 0.0);
  return tbb::parallel_reduce(
      tbb::blocked_range<Index>(0, n, kGrain), 0.0,
      [&](const tbb::blocked_range<Index>& r, double acc) { return f(r.begin(), r.end(), acc); },
      [](double a, double b) { return std::max(a, b); });
}

// Validation shared by smooth() and ring_weights(): everything before any work.
void check_smooth_args(const char* who, const MeshView& mesh, const SmoothParams& p) {
  detail::check_view(who, mesh);
  if (p.iterations < 0)
    throw InvalidInput(std::string(who) + ": iterations must be >= 0, got " +
                       std::to_string(p.iterations));
  if (p.tau) check_positive(who, "tau", *p.tau);
  else check_positive(who, "tau_rel", p.tau_rel);
  if (p.lambda) check_positive(who, "lambda", *p.lambda);
  else check_positive(who, "lambda_rel", p.lambda_rel);
  if (p.variant != Variant::paper)
    throw InvalidInput(std::string(who) + ": unknown variant " + std::to_string(int(p.variant)));
  if (p.kernel != Kernel::heat && p.kernel != Kernel::paper)
    throw InvalidInput(std::string(who) + ": unknown kernel " + std::to_string(int(p.kernel)));
  if (p.conductance != Conductance::printed && p.conductance != Conductance::continuous)
    throw InvalidInput(std::string(who) + ": unknown conductance " +
                       std::to_string(int(p.conductance)));
  if (p.boundary != Boundary::fixed && p.boundary != Boundary::free)
    throw InvalidInput(std::string(who) + ": unknown boundary rule " +
                       std::to_string(int(p.boundary)));
  const std::size_t nv = mesh.num_vertices();
  if (!p.pinned.empty() && p.pinned.size() != nv)
    throw InvalidInput(std::string(who) + ": pinned has " + std::to_string(p.pinned.size()) +
                       " elements, expected 0 or " + std::to_string(nv) + " (one per vertex)");
  // The view may not come from build_mesh: the positions must be finite (O(V), once).
  for (std::size_t i = 0; i < nv; ++i)
    if (!std::isfinite(mesh.x[i]) || !std::isfinite(mesh.y[i]) || !std::isfinite(mesh.z[i]))
      throw InvalidInput(std::string(who) + ": vertex " + std::to_string(i) +
                         " has a non-finite coordinate");
}

Index count_fixed(const MeshView& m, const SmoothParams& p) {
  Index n = 0;
  for (Index i = 0; i < m.num_vertices(); ++i) {
    const std::uint8_t f = m.vertex_flags[i];
    if ((f & kIsolated) || (p.boundary == Boundary::fixed && (f & kBoundary)) ||
        (!p.pinned.empty() && p.pinned[i]))
      ++n;
  }
  return n;
}

SmoothStats smooth_impl(const MeshView& mesh, const SmoothParams& params, Span<Real> out_x,
                        Span<Real> out_y, Span<Real> out_z, bool parallel) {
  using clock = std::chrono::steady_clock;
  const auto t0 = clock::now();
  const char* who = "smooth";
  check_smooth_args(who, mesh, params);
  detail::check_outputs(who, mesh.num_vertices(), mesh.x, mesh.y, mesh.z, out_x, out_y, out_z);

  SmoothStats st;
  const Index nv = mesh.num_vertices();
  std::copy(mesh.x.begin(), mesh.x.end(), out_x.begin());
  std::copy(mesh.y.begin(), mesh.y.end(), out_y.begin());
  std::copy(mesh.z.begin(), mesh.z.end(), out_z.begin());
  st.mean_edge = mean_edge_length(mesh);
  const auto elapsed = [&] { return std::chrono::duration<double>(clock::now() - t0).count(); };
  // Nothing can move without faces or without length (all vertices coincide): the copy is the
  // result. Checked before resolving the relative parameters, which would be 0 or infinite.
  if (mesh.num_faces() == 0 || !(st.mean_edge > 0) || params.iterations == 0) {
    if (st.mean_edge > 0) {
      const StepParams sp = resolve_step_params(params, st.mean_edge);
      st.tau = sp.tau, st.lambda = sp.lambda;
    }
    st.fixed_vertices = count_fixed(mesh, params);
    st.seconds = elapsed();
    return st;
  }
  const StepParams sp = resolve_step_params(params, st.mean_edge);
  st.tau = sp.tau, st.lambda = sp.lambda;
  st.fixed_vertices = count_fixed(mesh, params);

  // Double buffering (Jacobi): iteration k reads `cur`, writes `nxt`. The first target is chosen
  // so that the last iteration writes into the caller's output: out if n is odd, scratch if even.
  Buffer<Real> scratch(3 * std::size_t(nv));
  const Span<Real> sx(scratch.data(), nv), sy(scratch.data() + nv, nv),
      sz(scratch.data() + 2 * std::size_t(nv), nv);
  const int n = params.iterations;
  Span<const Real> cx = mesh.x, cy = mesh.y, cz = mesh.z;
  StepWorkspace ws;
  for (int k = 0; k < n; ++k) {
    if (params.cancel && params.cancel()) {
      if (cx.data() != out_x.data()) {  // leave the last completed iteration in out
        std::copy(cx.begin(), cx.end(), out_x.begin());
        std::copy(cy.begin(), cy.end(), out_y.begin());
        std::copy(cz.begin(), cz.end(), out_z.begin());
      }
      throw Cancelled();
    }
    const bool to_out = ((n - k) % 2) == 1;  // the remaining count decides the parity
    const Span<Real> tx = to_out ? out_x : sx, ty = to_out ? out_y : sy, tz = to_out ? out_z : sz;
    const StepStats s = step(mesh, sp, params.pinned, cx, cy, cz, tx, ty, tz, ws, parallel);
    st.unusable += s.unusable;
    cx = tx, cy = ty, cz = tz;
    st.iterations_run = k + 1;
    if (params.progress) params.progress(k + 1, elapsed());
  }
  st.max_displacement = max_displacement(mesh.x, mesh.y, mesh.z, out_x, out_y, out_z, parallel);
  st.seconds = elapsed();
  return st;
}

}  // namespace

StepParams resolve_step_params(const SmoothParams& p, double mean_edge) {
  const char* who = "resolve_step_params";
  check_positive(who, "mean_edge", mean_edge);
  StepParams s;
  s.mean_edge = mean_edge;
  s.variant = p.variant;
  s.kernel = p.kernel;
  s.conductance = p.conductance;
  s.boundary = p.boundary;
  // Relative units (SPEC 1): tau = tau_rel e^2, lambda = lambda_rel / e. With kernel paper, tau
  // has units length^4 (eq. 13 squares Q), so tau_rel scales with e^4 to stay scale-free.
  const double e2 = mean_edge * mean_edge;
  s.tau = p.tau ? *p.tau : p.tau_rel * (p.kernel == Kernel::paper ? e2 * e2 : e2);
  s.lambda = p.lambda ? *p.lambda : p.lambda_rel / mean_edge;
  check_positive(who, "tau", s.tau);
  check_positive(who, "lambda", s.lambda);
  return s;
}

StepStats psm_step(const MeshView& topo, const StepParams& params,
                   Span<const std::uint8_t> pinned, Span<const Real> x, Span<const Real> y,
                   Span<const Real> z, Span<Real> ox, Span<Real> oy, Span<Real> oz,
                   StepWorkspace& ws) {
  check_step_args(topo, params, pinned, x, y, z, ox, oy, oz);
  return step(topo, params, pinned, x, y, z, ox, oy, oz, ws, true);
}

SmoothStats smooth(const MeshView& mesh, const SmoothParams& params, Span<Real> out_x,
                   Span<Real> out_y, Span<Real> out_z) {
  return smooth_impl(mesh, params, out_x, out_y, out_z, true);
}

RingWeights ring_weights(const MeshView& mesh, const SmoothParams& params) {
  check_smooth_args("ring_weights", mesh, params);
  const Index nv = mesh.num_vertices();
  RingWeights rw;
  rw.self.assign(nv, Real(1));
  rw.neighbor.assign(mesh.vv.size(), Real(0));
  const double e = mean_edge_length(mesh);
  if (mesh.num_faces() == 0 || !(e > 0)) return rw;
  const StepParams sp = resolve_step_params(params, e);
  const detail::StepConsts c = detail::step_consts(sp);
  StepWorkspace ws;
  StepWorkspace::Impl& w = ws.impl();
  const detail::Coords p{mesh.x.data(), mesh.y.data(), mesh.z.data()};
  prepare(mesh, c, params.pinned.empty() ? nullptr : params.pinned.data(), p, w, true);
  // The same weight function as update_range, normalised over the closed ring (eq. 13).
  for (Index i = 0; i < nv; ++i) {
    const detail::VertexMetric& vm = w.metric[i];
    if (vm.keep) continue;
    float wsum = vm.alpha;
    for (Index s = mesh.vv_offsets[i]; s < mesh.vv_offsets[i + 1]; ++s) {
      const Index j = mesh.vv[s];
      const float dx = (mesh.x[j] - mesh.x[i]) * c.s, dy = (mesh.y[j] - mesh.y[i]) * c.s,
                  dz = (mesh.z[j] - mesh.z[i]) * c.s;
      const float wj = c.paper_kernel
                           ? detail::edge_weight<true>(vm, w.alpha[s], dx, dy, dz)
                           : detail::edge_weight<false>(vm, w.alpha[s], dx, dy, dz);
      rw.neighbor[s] = wj;
      wsum += wj;
    }
    const float inv = 1.0f / wsum;
    rw.self[i] = vm.alpha * inv;
    for (Index s = mesh.vv_offsets[i]; s < mesh.vv_offsets[i + 1]; ++s) rw.neighbor[s] *= inv;
  }
  return rw;
}

namespace detail {

StepStats psm_step_reference(const MeshView& topo, const StepParams& params,
                             Span<const std::uint8_t> pinned, Span<const Real> x,
                             Span<const Real> y, Span<const Real> z, Span<Real> ox, Span<Real> oy,
                             Span<Real> oz, StepWorkspace& ws) {
  check_step_args(topo, params, pinned, x, y, z, ox, oy, oz);
  return step(topo, params, pinned, x, y, z, ox, oy, oz, ws, false);
}

SmoothStats smooth_reference(const MeshView& mesh, const SmoothParams& params, Span<Real> out_x,
                             Span<Real> out_y, Span<Real> out_z) {
  return smooth_impl(mesh, params, out_x, out_y, out_z, false);
}

}  // namespace detail

}  // namespace psm
