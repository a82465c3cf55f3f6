// PSM smoothing: parameter validation, the per-iteration pipeline and its parallel driver.
//
// Based on: A. F. El Ouafdi, D. Ziou, H. Krim, "A smart stochastic approach for manifolds
// smoothing", SGP 2008, Algorithm 1: per iteration, the diffusion tensor of eq. (3) from the
// principal curvatures (conductance eq. 15), the transition weights of eq. (13) with the area
// weights of eq. (10), and the update of eq. (14). Curvature: S. Rusinkiewicz, "Estimating
// Curvatures and Their Derivatives on Triangle Meshes", 3DPVT 2004 (see curvature.cpp). As fixed
// by SPEC sections 1 and 2; where SPEC and paper differ, SPEC is followed (noted at the code).
//
// One iteration = five passes, each a tbb::parallel_for over blocked ranges with its own reused
// affinity_partitioner (the same ranges land on the same threads every iteration, so their data
// stay in that core's cache):
//   0. positions packed          (vertices; curvature_kernels::pack_range) for the gathers of 1, 4
//   1. vertex normals and frames (vertices; curvature_kernels)
//   2. face records              (faces;    curvature_kernels, vectorised over blocks of faces)
//   3. curvature, metric, alpha  (vertices; psm_kernels::metric_range)
//   4. Jacobi update             (vertices; psm_kernels::update_range), run on each chunk right
//                                after pass 3 on the same chunk (one parallel loop for both)
// Each pass reads the previous passes and iteration k's positions and writes only its own slots,
// so the result is bitwise identical for any thread count and equal to the serial reference,
// which calls the same range functions once over the whole range.
#include "engine/psm.hpp"

#include "engine/reorder.hpp"

#include "engine/buffer.hpp"
#include "engine/detail/curvature_kernels.hpp"
#include "engine/detail/median.hpp"
#include "engine/detail/psm_kernels.hpp"
#include "engine/detail/psm_robust_kernels.hpp"
#include "engine/noise_level.hpp"
#include "engine/normal_filter.hpp"
#include "engine/orientation.hpp"
#include "engine/risk.hpp"
#include "engine/smoother.hpp"  // detail::check_view, detail::check_outputs (shared checks)

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>
#include <tbb/partitioner.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

namespace psm {

struct StepWorkspace::Impl {
  // Buffer: no zero fill, huge pages (buffer.hpp); every entry is written by its pass.
  Buffer<detail::VertexFrame> frames;   // #V: position, normal, tangent u
  Buffer<detail::FaceRecord> faces;     // #F
  Buffer<detail::VertexMetric> metric;  // #V
  Buffer<detail::Point4> packed;        // #V: the update's (and the frames') positions, packed
  Buffer<Real> alpha;                   // #E2 (robust: then the normalised slot weights)
  tbb::affinity_partitioner ap_pack, ap_frames, ap_faces, ap_metric;
  // Variant::robust only (sized on its first step).
  Buffer<detail::RobustVertex> robust;  // #V
  Buffer<float> kabs;                   // #V: max |k| sample (-1: not sampled)
  Buffer<float> w_self;                 // #V
  Buffer<Real> front;                   // 3 #V: positions after the forward step, and
  Buffer<detail::Point4> front_packed;  // #V: the same packed for the back step, when `faces`
                                        // cannot hold them (robust_step)
  Buffer<Real> moll;                    // 6 #V: two mollified copies (ping-pong)
  Buffer<detail::Point4> frames_packed;  // #V: the mollified positions, packed for the frames
  bool last_robust = false;             // the last step was robust: alpha holds its weights

  // `metric`: the paper's step only (a robust step keeps its metric records in `frames`).
  void size_for(const MeshView& m, bool with_metric) {
    frames.resize(m.num_vertices());
    faces.resize(m.num_faces());
    if (with_metric) metric.resize(m.num_vertices());
    packed.resize(m.num_vertices());
    alpha.resize(m.vv.size());
  }

  // A robust step reads the frames and the face records only up to its curvature pass; after
  // it their storage holds what the rest of the step (and the risk tracker's advance(), before
  // the next step) needs: the metric records in `frames`, the forward result and other scratch
  // in `faces` (records of trivially copyable floats; every use writes before it reads).
  detail::VertexMetric* robust_metric() {
    static_assert(sizeof(detail::VertexFrame) >= sizeof(detail::VertexMetric) &&
                  alignof(detail::VertexFrame) >= alignof(detail::VertexMetric));
    return reinterpret_cast<detail::VertexMetric*>(frames.data());
  }
  void* robust_scratch(std::size_t bytes) {
    return faces.size() * sizeof(detail::FaceRecord) >= bytes ? static_cast<void*>(faces.data())
                                                               : nullptr;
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

using detail::num;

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

// Passes 1-2 (frames, face records) at positions p, after packing the positions: p for the
// frames pass's gather, and pu, which the update will read (p itself, or the unmollified
// positions of a robust step).
void prepare_faces(const MeshView& topo, const detail::StepConsts& c, const detail::Coords& p,
                   const detail::Coords& pu, StepWorkspace::Impl& w, bool parallel,
                   bool with_metric) {
  const Index nv = topo.num_vertices(), nf = topo.num_faces();
  w.size_for(topo, with_metric);
  detail::FramesOut fo = w.frames.data();
  const detail::Frames fr = w.frames.data();
  // A mesh whose records outgrow the caches: they are written by non-temporal stores.
  const bool stream = detail::stream_curvature_records(nv, nf);
  detail::Point4* packed = w.packed.data();
  const bool same = p.x == pu.x && p.y == pu.y && p.z == pu.z;
  if (!same) w.frames_packed.resize(nv);
  detail::Point4* pk = same ? packed : w.frames_packed.data();
  for_range(parallel, nv, w.ap_pack, [&](Index b, Index e) {
    // Ordinary stores: the frames pass reads them next, from the cache where they fit.
    detail::pack_range(pu, b, e, packed, false);
    if (!same) detail::pack_range(p, b, e, pk, false);
  });
  for_range(parallel, nv, w.ap_frames,
            [&](Index b, Index e) { detail::frames_range(topo, p, pk, c.s, b, e, fo, stream); });
  detail::FaceRecord* faces = w.faces.data();
  for_range(parallel, nf, w.ap_faces,
            [&](Index b, Index e) { detail::faces_range(topo, fr, c.s, b, e, faces, stream); });
}

// Passes 1-3 (everything the update needs) at positions p.
Index prepare(const MeshView& topo, const detail::StepConsts& c, const std::uint8_t* pinned,
              const detail::Coords& p, StepWorkspace::Impl& w, bool parallel) {
  prepare_faces(topo, c, p, p, w, parallel, true);
  const detail::Frames fr = w.frames.data();
  const detail::FaceRecord* faces = w.faces.data();
  detail::VertexMetric* metric = w.metric.data();
  Real* alpha = w.alpha.data();
  return sum_range(parallel, topo.num_vertices(), w.ap_metric, [&](Index b, Index e) {
    return detail::metric_range(topo, c, pinned, fr, faces, b, e, metric, alpha);
  });
}

StepStats robust_step(const MeshView& topo, const StepParams& params,
                      Span<const std::uint8_t> pinned, Span<const Real> x, Span<const Real> y,
                      Span<const Real> z, Span<Real> ox, Span<Real> oy, Span<Real> oz,
                      StepWorkspace& ws, bool parallel);

StepStats step(const MeshView& topo, const StepParams& params, Span<const std::uint8_t> pinned,
               Span<const Real> x, Span<const Real> y, Span<const Real> z, Span<Real> ox,
               Span<Real> oy, Span<Real> oz, StepWorkspace& ws, bool parallel) {
  if (params.variant == Variant::robust)
    return robust_step(topo, params, pinned, x, y, z, ox, oy, oz, ws, parallel);
  StepWorkspace::Impl& w = ws.impl();
  const detail::StepConsts c = detail::step_consts(params);
  const detail::Coords p{x.data(), y.data(), z.data()};
  StepStats st;
  w.last_robust = false;
  prepare_faces(topo, c, p, p, w, parallel, true);
  // Passes 3 and 4 fused per chunk: the update of vertex i reads only i's own metric record and
  // i's own ring of alpha slots, which metric_range writes for the same chunk just before, so
  // the chunk's metric and alpha are still in cache (no round trip through memory) and the
  // result is exactly that of two separate passes.
  const detail::Frames fr = w.frames.data();
  const detail::FaceRecord* faces = w.faces.data();
  detail::VertexMetric* metric = w.metric.data();
  Real* alpha = w.alpha.data();
  const detail::Point4* packed = w.packed.data();
  const std::uint8_t* pin = pinned.empty() ? nullptr : pinned.data();
  Real* px = ox.data();
  Real* py = oy.data();
  Real* pz = oz.data();
  st.unusable = sum_range(parallel, topo.num_vertices(), w.ap_metric, [&](Index b, Index e) {
    const Index u = detail::metric_range(topo, c, pin, fr, faces, b, e, metric, alpha);
    detail::update_range(topo, c, metric, alpha, packed, b, e, px, py, pz);
    return u;
  });
  return st;
}


// Means over vertices of |o - v| in double: fixed chunks summed serially, the chunk sums added
// in order (as mean_edge_length), so any thread count gives the same bits. `Pairs` displacement
// means in one pass over the vertices (each with its own sums: fusing changes no bit), pair k
// from a[k] to o[k].
template <int Pairs>
std::array<double, Pairs> mean_displacements(const std::array<detail::Coords, Pairs>& a,
                                             const std::array<detail::Coords, Pairs>& o, Index n,
                                             bool parallel) {
  std::array<double, Pairs> out{};
  if (n == 0) return out;
  constexpr Index kChunk = 8192;
  const Index chunks = (n + kChunk - 1) / kChunk;
  std::vector<std::array<double, Pairs>> part(chunks);
  auto f = [&](Index c) {
    std::array<double, Pairs> s{};
    const Index end = std::min(n, (c + 1) * kChunk);
    for (Index i = c * kChunk; i < end; ++i)
      for (int k = 0; k < Pairs; ++k) {
        const double dx = double(o[k].x[i]) - a[k].x[i], dy = double(o[k].y[i]) - a[k].y[i],
                     dz = double(o[k].z[i]) - a[k].z[i];
        s[k] += std::sqrt(dx * dx + dy * dy + dz * dz);
      }
    part[c] = s;
  };
  if (parallel) tbb::parallel_for(Index(0), chunks, f);
  else
    for (Index c = 0; c < chunks; ++c) f(c);
  for (const auto& v : part)
    for (int k = 0; k < Pairs; ++k) out[k] += v[k];
  for (double& v : out) v /= double(n);
  return out;
}

// One Variant::robust iteration (psm.hpp): [mollify] -> frames, faces -> curvature + alpha ->
// lambda from the median |k| -> weights + forward step -> [back step]. Each pass reads only
// what earlier passes completed, so the result is that of the serial reference.
StepStats robust_step(const MeshView& topo, const StepParams& params,
                      Span<const std::uint8_t> pinned, Span<const Real> x, Span<const Real> y,
                      Span<const Real> z, Span<Real> ox, Span<Real> oy, Span<Real> oz,
                      StepWorkspace& ws, bool parallel) {
  StepWorkspace::Impl& w = ws.impl();
  const detail::StepConsts c = detail::step_consts(params);
  const Index nv = topo.num_vertices();
  const detail::Coords p{x.data(), y.data(), z.data()};
  StepStats st;
  w.last_robust = false;  // until its weights are complete
  // (c) Curvature on a mollified copy: umbrella steps ping-ponging between two buffers.
  detail::Coords pc = p;
  if (params.mollify > 0) {
    w.moll.resize(6 * std::size_t(nv));
    for (int m = 0; m < params.mollify; ++m) {
      Real* d = w.moll.data() + std::size_t(m % 2) * 3 * nv;
      Real *dx = d, *dy = d + nv, *dz = d + 2 * std::size_t(nv);
      const detail::Coords src = pc;
      for_range(parallel, nv, w.ap_frames,
                [&](Index b, Index e) { detail::mollify_range(topo, src, b, e, dx, dy, dz); });
      pc = detail::Coords{dx, dy, dz};
    }
  }
  prepare_faces(topo, c, pc, p, w, parallel, false);
  w.robust.resize(nv), w.kabs.resize(nv), w.w_self.resize(nv);
  const detail::Frames fr = w.frames.data();
  const detail::FaceRecord* faces = w.faces.data();
  detail::RobustVertex* rec = w.robust.data();
  Real* alpha = w.alpha.data();
  float* kabs = w.kabs.data();
  const std::uint8_t* pin = pinned.empty() ? nullptr : pinned.data();
  st.unusable = sum_range(parallel, nv, w.ap_metric, [&](Index b, Index e) {
    return detail::robust_curvature_range(topo, c.free_boundary, pin, fr, faces, b, e, rec,
                                          alpha, kabs);
  });
  // (a) lambda from the median of the sampled |k| (the lower median: a value of the sample, the
  // same for any order of selection; median.hpp). Floored at 1e-3 / e: a plane has median 0.
  const float mk = detail::lower_median_nonnegative(Span<const float>(kabs, nv), parallel);
  const double med = mk >= 0 ? double(mk) * c.s : 0.0;  // scaled curvature back to 1 / length
  st.lambda = params.lambda_factor > 0
                  ? std::max(params.lambda_factor * med, 1e-3 / params.mean_edge)
                  : params.lambda;  // data-driven lambda off: the paper's fixed lambda
  detail::RobustConsts rc;
  rc.s = c.s, rc.scale = c.scale, rc.continuous = c.continuous;
  rc.free_boundary = c.free_boundary;
  rc.inv_lambda = float(double(c.s) / st.lambda);
  // Forward step into `front` (and packed, for the back step's gather) when a back step
  // follows, else straight into the output.
  const bool back = params.back_step > 0;
  Real *fx = ox.data(), *fy = oy.data(), *fz = oz.data();
  detail::Point4* fp = nullptr;
  if (back) {
    // The forward result, packed then SoA, where the face records were (dead from here on).
    const std::size_t bytes = std::size_t(nv) * (sizeof(detail::Point4) + 3 * sizeof(Real));
    if (void* at = w.robust_scratch(bytes)) {
      w.front = Buffer<Real>(), w.front_packed = Buffer<detail::Point4>();
      fp = static_cast<detail::Point4*>(at);
      fx = reinterpret_cast<Real*>(fp + nv);
    } else {
      w.front.resize(3 * std::size_t(nv));
      w.front_packed.resize(nv);
      fx = w.front.data();
      fp = w.front_packed.data();
    }
    fy = fx + nv, fz = fx + 2 * std::size_t(nv);
  }
  float* wself = w.w_self.data();
  detail::VertexMetric* metric = w.robust_metric();
  st.unusable += sum_range(parallel, nv, w.ap_faces, [&](Index b, Index e) {
    return detail::robust_weights_range(topo, rc, rec, w.packed.data(), b, e, metric, alpha, wself,
                                        fx, fy, fz, fp);
  });
  if (back) {
    // (b) The same weights applied to the forward result, with a negative factor.
    const float mu = float(-params.back_step);
    Real *px = ox.data(), *py = oy.data(), *pz = oz.data();
    for_range(parallel, nv, w.ap_frames, [&](Index b, Index e) {
      detail::back_step_range(topo, mu, alpha, fp, b, e, px, py, pz, nullptr);
    });
  }
  w.last_robust = true;
  const detail::Coords o{ox.data(), oy.data(), oz.data()};
  if (back) {
    const detail::Coords f{fx, fy, fz};
    const auto d = mean_displacements<3>({p, p, f}, {o, f, o}, nv, parallel);
    st.mean_displacement = d[0], st.forward_displacement = d[1], st.back_displacement = d[2];
  } else {
    st.mean_displacement = mean_displacements<1>({p}, {o}, nv, parallel)[0];
  }
  return st;
}

void check_robust(const char* who, double lambda_factor, double back_step, int mollify) {
  if (!(lambda_factor >= 0) || !std::isfinite(lambda_factor))
    throw InvalidInput(std::string(who) + ": lambda_factor must be >= 0 and finite, got " +
                       num(lambda_factor));
  if (!(back_step >= 0 && back_step < 1))
    throw InvalidInput(std::string(who) + ": back_step must be in [0, 1), got " + num(back_step));
  if (mollify < 0 || mollify > 10)
    throw InvalidInput(std::string(who) + ": mollify must be in [0, 10], got " +
                       std::to_string(mollify));
}

// The option enumerations smooth() and psm_step share: each a value it names.
void check_enums(const char* who, Kernel kernel, Conductance conductance, Boundary boundary) {
  if (kernel != Kernel::heat && kernel != Kernel::paper)
    throw InvalidInput(std::string(who) + ": unknown kernel " + std::to_string(int(kernel)));
  if (conductance != Conductance::printed && conductance != Conductance::continuous)
    throw InvalidInput(std::string(who) + ": unknown conductance " +
                       std::to_string(int(conductance)));
  if (boundary != Boundary::fixed && boundary != Boundary::free)
    throw InvalidInput(std::string(who) + ": unknown boundary rule " +
                       std::to_string(int(boundary)));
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
  if (params.variant != Variant::paper && params.variant != Variant::robust)
    throw InvalidInput(std::string(who) + ": unknown variant " + std::to_string(int(params.variant)));
  check_enums(who, params.kernel, params.conductance, params.boundary);
  if (params.variant == Variant::robust) {
    if (params.kernel != Kernel::heat)
      throw InvalidInput(std::string(who) + ": variant robust needs kernel heat");
    check_robust(who, params.lambda_factor, params.back_step, params.mollify);
  }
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
  if (p.variant != Variant::paper && p.variant != Variant::robust)
    throw InvalidInput(std::string(who) + ": unknown variant " + std::to_string(int(p.variant)));
  if (p.variant == Variant::robust) {
    if (p.kernel != Kernel::heat)
      throw InvalidInput(std::string(who) + ": variant robust needs kernel heat");
    check_robust(who, p.lambda_factor, p.back_step, p.mollify);
    if (!(p.stop_ratio >= 0 && p.stop_ratio <= 1))
      throw InvalidInput(std::string(who) + ": stop_ratio must be in [0, 1], got " +
                         num(p.stop_ratio));
    if (p.stop != StopRule::risk && p.stop != StopRule::back_ratio && p.stop != StopRule::none)
      throw InvalidInput(std::string(who) + ": unknown stop rule " + std::to_string(int(p.stop)));
    if (!(p.normal_filter_max >= 0 && p.normal_filter_max <= 200))
      throw InvalidInput(std::string(who) + ": normal_filter_max must be in [0, 200], got " +
                         std::to_string(p.normal_filter_max));
    if (!(p.normal_sigma_s > 0) || !std::isfinite(p.normal_sigma_s))
      throw InvalidInput(std::string(who) + ": normal_sigma_s must be > 0 and finite, got " +
                         num(p.normal_sigma_s));
    if (p.noise_sigma && !(*p.noise_sigma >= 0 && std::isfinite(*p.noise_sigma)))
      throw InvalidInput(std::string(who) + ": noise_sigma must be >= 0 and finite, got " +
                         num(*p.noise_sigma));
  }
  check_enums(who, p.kernel, p.conductance, p.boundary);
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
    if ((f & kIsolated) || (p.boundary == Boundary::fixed && (f & kFixedByBoundaryRule)) ||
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
  // StopRule::risk: the estimated error of each iterate; the first rise returns the iterate
  // before it (still in `cx` when the rise is seen: double buffering keeps it).
  std::optional<RiskTracker> risk;
  double last_risk = 0;
  if (params.variant == Variant::robust && params.stop == StopRule::risk) {
    st.noise_sigma = params.noise_sigma ? *params.noise_sigma : estimate_noise_sigma(mesh);
    risk.emplace(mesh, st.noise_sigma);
    last_risk = risk->initial_risk();
  }
  const auto result_in = [&](Span<const Real> rx, Span<const Real> ry, Span<const Real> rz) {
    if (rx.data() == out_x.data()) return;
    std::copy(rx.begin(), rx.end(), out_x.begin());
    std::copy(ry.begin(), ry.end(), out_y.begin());
    std::copy(rz.begin(), rz.end(), out_z.begin());
  };
  for (int k = 0; k < n; ++k) {
    if (params.cancel && params.cancel()) {
      result_in(cx, cy, cz);  // leave the last completed iteration in out
      throw Cancelled();
    }
    const bool to_out = ((n - k) % 2) == 1;  // the remaining count decides the parity
    const Span<Real> tx = to_out ? out_x : sx, ty = to_out ? out_y : sy, tz = to_out ? out_z : sz;
    const StepStats s = step(mesh, sp, params.pinned, cx, cy, cz, tx, ty, tz, ws, parallel);
    if (params.variant == Variant::robust) {
      if (k == 0) st.lambda = s.lambda;
      st.last_lambda = s.lambda;
    }
    if (risk) {
      const double r = risk->advance(ws, sp.back_step, tx, ty, tz);
      if (!(r <= last_risk)) {  // worse than the iterate before (or not a number): that one
        st.stopped = true;
        risk->undo_last();
        result_in(cx, cy, cz);
        if (params.progress) params.progress(k + 1, elapsed());
        break;
      }
      last_risk = r;
    }
    st.unusable += s.unusable;
    cx = tx, cy = ty, cz = tz;
    st.iterations_run = k + 1;
    if (params.progress) params.progress(k + 1, elapsed());
    if (k + 1 < n && auto_stop(params, s, st.mean_edge)) {
      st.stopped = true;
      result_in(cx, cy, cz);  // stopped with the result perhaps in scratch
      break;
    }
  }
  if (risk && params.normal_filter_max > 0 && st.noise_sigma > 0 && st.iterations_run > 0) {
    // The iteration's buffers are done with (the result is in out): the stage reuses the memory.
    ws = StepWorkspace{};
    scratch = Buffer<Real>();
    risk->release_scratch();
    st.normal_iterations = normal_filter_stage(mesh, params, *risk, last_risk, out_x, out_y, out_z);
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
  s.lambda_factor = p.lambda_factor;
  s.back_step = p.back_step;
  s.mollify = p.mollify;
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

bool auto_stop(const SmoothParams& params, const StepStats& step, double mean_edge) {
  // Why: the back step reuses the forward step's weights, so it gives back what the forward step
  // took from the low frequencies (shape) and not from the high ones (noise). Once it gives back
  // nearly all (the ratio tends to 1), the noise is gone and further iterations only erode the
  // shape; the error curves (docs/QUALITY.md) have their minimum about there (see SmoothParams).
  if (params.variant != Variant::robust || params.stop != StopRule::back_ratio ||
      !(params.stop_ratio > 0) || !(params.back_step > 0))
    return false;
  if (!(step.forward_displacement > 1e-9 * mean_edge)) return true;  // nothing moves any more
  return step.back_displacement > params.stop_ratio * params.back_step * step.forward_displacement;
}

namespace {

bool wants_reorder(const MeshView& mesh, const SmoothParams& p) {
  if (p.reorder == Reorder::never || p.iterations == 0 || mesh.num_faces() == 0) return false;
  if (p.reorder == Reorder::always) return true;
  // Below ~64k vertices everything fits in L2 anyway; above, a poor order costs ~4x per
  // iteration (bench_psm order:1 vs order:0), the renumbering about one iteration.
  return mesh.num_vertices() >= (1u << 16) && far_neighbour_fraction(mesh) > 0.2;
}

// smooth() on a Morton-renumbered copy (engine/reorder.hpp); the result goes back to the
// caller's numbering, also when cancelled.
SmoothStats smooth_reordered(const MeshView& mesh, const SmoothParams& params, Span<Real> out_x,
                             Span<Real> out_y, Span<Real> out_z) {
  const auto t0 = std::chrono::steady_clock::now();
  check_smooth_args("smooth", mesh, params);
  detail::check_outputs("smooth", mesh.num_vertices(), mesh.x, mesh.y, mesh.z, out_x, out_y,
                        out_z);
  const Reordered r = reorder(mesh, spatial_order(mesh.x, mesh.y, mesh.z));
  const Index nv = mesh.num_vertices();
  std::vector<std::uint8_t> pinned;
  SmoothParams p = params;
  p.reorder = Reorder::never;
  if (!params.pinned.empty()) {
    pinned.resize(nv);
    for (Index n = 0; n < nv; ++n) pinned[n] = params.pinned[r.order[n]];
    p.pinned = pinned;
  }
  Buffer<Real> o(3 * std::size_t(nv));
  const Span<Real> ox(o.data(), nv), oy(o.data() + nv, nv), oz(o.data() + 2 * std::size_t(nv), nv);
  auto scatter = [&] {
    tbb::parallel_for(tbb::blocked_range<Index>(0, nv, 1 << 14),
                      [&](const tbb::blocked_range<Index>& b) {
                        for (Index n = b.begin(); n != b.end(); ++n) {
                          const Index i = r.order[n];
                          out_x[i] = ox[n], out_y[i] = oy[n], out_z[i] = oz[n];
                        }
                      });
  };
  SmoothStats st;
  try {
    st = smooth_impl(view(r.mesh), p, ox, oy, oz, true);
  } catch (const Cancelled&) {
    scatter();  // the last completed iteration, as without renumbering
    throw;
  }
  scatter();
  st.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return st;
}

SmoothStats smooth_wound(const MeshView& mesh, const SmoothParams& params, Span<Real> out_x,
                         Span<Real> out_y, Span<Real> out_z) {
  if (wants_reorder(mesh, params)) return smooth_reordered(mesh, params, out_x, out_y, out_z);
  return smooth_impl(mesh, params, out_x, out_y, out_z, true);
}

}  // namespace

SmoothStats smooth(const MeshView& mesh, const SmoothParams& params, Span<Real> out_x,
                   Span<Real> out_y, Span<Real> out_z) {
  const auto t0 = std::chrono::steady_clock::now();
  check_smooth_args("smooth", mesh, params);
  // A consistent winding (orientation.hpp): faces reversed in the file are smoothed as if not.
  const Orientation o = consistent_orientation(mesh);
  SmoothStats st;
  if (o.flipped == 0) {
    st = smooth_wound(mesh, params, out_x, out_y, out_z);
  } else {
    detail::check_outputs("smooth", mesh.num_vertices(), mesh.x, mesh.y, mesh.z, out_x, out_y,
                          out_z);
    const Mesh wound = build_mesh(mesh.x, mesh.y, mesh.z, oriented_triangles(mesh, o));
    st = smooth_wound(view(wound), params, out_x, out_y, out_z);
  }
  st.misoriented_edges = o.misoriented_edges;
  st.reoriented_faces = o.flipped;
  st.nonorientable_parts = o.nonorientable;
  st.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return st;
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
  if (params.variant == Variant::robust) {
    // The forward step's weights, as robust_step leaves them (the back step reuses them).
    std::vector<Real> o(3 * std::size_t(nv));
    const Span<Real> ox(o.data(), nv), oy(o.data() + nv, nv), oz(o.data() + 2 * std::size_t(nv), nv);
    robust_step(mesh, sp, params.pinned, mesh.x, mesh.y, mesh.z, ox, oy, oz, ws, true);
    for (Index i = 0; i < nv; ++i) rw.self[i] = w.w_self[i];
    std::copy(w.alpha.data(), w.alpha.data() + mesh.vv.size(), rw.neighbor.begin());
    return rw;
  }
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

const Real* robust_slot_weights(StepWorkspace& ws, const MeshView& mesh) {
  const StepWorkspace::Impl& w = ws.impl();
  if (!w.last_robust || w.alpha.size() != mesh.vv.size() ||
      w.w_self.size() != std::size_t(mesh.num_vertices()))
    return nullptr;
  return w.alpha.data();
}

void* robust_step_scratch(StepWorkspace& ws, const MeshView& mesh, std::size_t bytes) {
  StepWorkspace::Impl& w = ws.impl();
  if (!robust_slot_weights(ws, mesh) || w.faces.size() != std::size_t(mesh.num_faces()))
    return nullptr;
  return w.robust_scratch(bytes);
}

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
