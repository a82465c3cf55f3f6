// Range functions of one PSM iteration: the metric / area-weight pass and the Jacobi update.
//
// Based on: A. F. El Ouafdi, D. Ziou, H. Krim, "A smart stochastic approach for manifolds
// smoothing", SGP 2008: diffusion tensor eq. (3) and its inverse as the metric, area weights
// alpha of eq. (10), transition weights eq. (13), update eq. (14), Cauchy conductance eq. (15);
// as fixed by SPEC section 1 (kernel, boundary and degenerate-input rules).
// No TBB here: the callers split the ranges.
#include "engine/detail/psm_kernels.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>

namespace psm::detail {

StepConsts step_consts(const StepParams& p) {
  StepConsts c;
  c.paper_kernel = p.kernel == Kernel::paper;
  c.s = length_scale(p.mean_edge);
  const double s2 = double(c.s) * c.s;
  // Kernel heat: exp(-Q/(4 tau)) = exp(-d_s^T (Q / (4 tau s^2)) d_s). Kernel paper:
  // exp(-Q^2/(4 tau)) = exp(-(d_s^T (Q / (2 sqrt(tau) s^2)) d_s)^2). Either way the time scale goes
  // into the stored metric. In scaled units these are O(1) for relative parameters.
  c.scale = float(c.paper_kernel ? 1.0 / (2.0 * std::sqrt(p.tau) * s2) : 1.0 / (4.0 * p.tau * s2));
  c.inv_lambda = float(double(c.s) / p.lambda);
  c.continuous = p.conductance == Conductance::continuous;
  c.free_boundary = p.boundary == Boundary::free;
  return c;
}

namespace {

// The metric pass runs over blocks of vertices: a scalar loop gathers each vertex's incident
// corners (the sums of vertex_curvature and the alpha slots), a branch-free loop over the block
// that the compiler vectorises diagonalises the tensors and forms the metrics, and a scalar loop
// applies the keep rules. The per-vertex arithmetic is that of vertex_curvature() and of the
// metric formula, operation for operation (branches become selects of values computed with the
// same operations), so the result is bitwise that of a plain per-vertex loop.
// SPEC 1.3 (the metric) for block vertex j, from its principal frame (block_curvature).
[[gnu::always_inline]] inline void vertex_metric(CurvatureBlock& B, float (&m)[6][kVertexBlock],
                                                 int j, float inv_lambda, Mask printed,
                                                 float scale) {
  float e1[3], e2[3], k1, k2;
  block_curvature(B, j, e1, e2, k1, k2);
  // conductance_excess() without branches.
  const float r1 = k1 * inv_lambda, r2 = k2 * inv_lambda;
  const float t1 = r1 * r1, t2 = r2 * r2;
  const Mask flat1 = printed & -Mask((bits(r1) & 0x7fffffff) <= bits(1.0f));  // |r1| <= 1
  const Mask flat2 = printed & -Mask((bits(r2) & 0x7fffffff) <= bits(1.0f));
  const float g1 = sel(flat1, 0.0f, sel(-Mask(bits(t1) < bits(1e12f)), t1, 1e12f));  // t >= 0
  const float g2 = sel(flat2, 0.0f, sel(-Mask(bits(t2) < bits(1e12f)), t2, 1e12f));
  const float* a = e1;
  const float* b = e2;
  m[0][j] = scale * (1.0f + (g1 * a[0] * a[0] + g2 * b[0] * b[0]));
  m[1][j] = scale * (0.0f + (g1 * a[0] * a[1] + g2 * b[0] * b[1]));
  m[2][j] = scale * (0.0f + (g1 * a[0] * a[2] + g2 * b[0] * b[2]));
  m[3][j] = scale * (1.0f + (g1 * a[1] * a[1] + g2 * b[1] * b[1]));
  m[4][j] = scale * (0.0f + (g1 * a[1] * a[2] + g2 * b[1] * b[2]));
  m[5][j] = scale * (1.0f + (g1 * a[2] * a[2] + g2 * b[2] * b[2]));
}

}  // namespace

PSM_VECTOR_CLONES
Index metric_range(const MeshView& topo, const StepConsts& c, const std::uint8_t* pinned,
                   Frames fr, const FaceRecord* faces, Index begin, Index end,
                   VertexMetric* metric, Real* alpha) {
  const Index* vvo = topo.vv_offsets.data();
  const Index* vfo = topo.vf_offsets.data();
  const std::uint8_t* vflags = topo.vertex_flags.data();
  Index unusable = 0;
  CurvatureBlock B;
  alignas(64) float M[6][kVertexBlock];  // the metrics of the block
  enum : std::uint8_t { kCompute, kRule, kNoRingArea, kIsotropic };
  std::uint8_t mode[kVertexBlock];
  float ring_area[kVertexBlock];
  const Index q_last = vfo[end] > vfo[begin] ? vfo[end] - 1 : vfo[begin];
  for (Index i0 = begin; i0 < end; i0 += kVertexBlock) {
    const int nb = int(std::min<Index>(kVertexBlock, end - i0));
    // The block's rings are contiguous in CSR order: one fill. Zeroed for kept vertices too: the
    // update's block gather reads every slot of a block.
    std::fill(alpha + vvo[i0], alpha + vvo[i0 + Index(nb)], Real(0));
    for (int j = 0; j < nb; ++j) {  // gather (scalar, through the vf index)
      const Index i = i0 + Index(j);
      const std::uint8_t fl = vflags[i];
      B.P[j] = 1, B.ku[j] = B.kuv[j] = B.kv[j] = 0;  // harmless stand-in for skipped lanes
      for (int d = 0; d < 3; ++d) B.n[d][j] = B.u[d][j] = 0;
      // Kept by rule (SPEC 1): isolated, boundary under `fixed`, pinned. No estimate needed.
      if ((fl & kIsolated) || (!c.free_boundary && (fl & kBoundary)) || (pinned && pinned[i])) {
        mode[j] = kRule;
        continue;
      }
      const float ai = gather_corners<true>(B, j, topo, fr, faces, i, q_last, alpha);
      ring_area[j] = ai;
      if (!(ai > 0) || !std::isfinite(ai)) {  // no ring area: keep (SPEC 1, degenerate input)
        mode[j] = kNoRingArea;
        continue;
      }
      // `free`: isotropic metric at the boundary (no curvature needed).
      mode[j] = (c.free_boundary && (fl & kBoundary)) ? kIsotropic : kCompute;
    }
    for (int j = 0; j < nb; ++j)  // vectorised
      vertex_metric(B, M, j, c.inv_lambda, c.continuous ? Mask(0) : Mask(-1), c.scale);
    for (int j = 0; j < nb; ++j) {  // keep rules, store
      VertexMetric& out = metric[i0 + Index(j)];
      out = VertexMetric{};
      if (mode[j] == kRule) {
        out.keep = 1;
        continue;
      }
      if (mode[j] == kNoRingArea || (mode[j] == kCompute && B.bad[j])) {
        out.keep = 1;  // no ring area, normal or curvature, or not finite: keep (SPEC 1)
        ++unusable;
        continue;
      }
      out.alpha = ring_area[j];
      // Metric Q (SPEC 1.3, inverse of eq. 3): e1 e1^T / G(k1) + e2 e2^T / G(k2) + N N^T. With
      // the orthonormal frame, e1 e1^T + e2 e2^T + N N^T = I, so Q = I + g1 e1 e1^T + g2 e2 e2^T
      // with g = 1/G - 1: the same matrix, exactly the identity where no feature is detected.
      const float iso[6] = {1, 0, 0, 1, 0, 1};
      bool ok = true;
      for (int k = 0; k < 6; ++k) {
        out.m[k] = mode[j] == kIsotropic ? c.scale * iso[k] : M[k][j];
        ok = ok && std::isfinite(out.m[k]);
      }
      if (!ok) {
        out = VertexMetric{};
        out.keep = 1;
        ++unusable;
      }
    }
  }
  return unusable;
}

// Four vertices at a time: three loads, a 4 x 4 transpose of (x, y, z, 1) by six shuffles, four
// stores (the plain loop compiled to scalar inserts and stores).
void pack_range(const Coords& p, Index begin, Index end, Point4* out) {
  Index i = begin;
  const F4 one = {1, 1, 1, 1};
  for (; i + 4 <= end; i += 4) {
    F4 x, y, z;
    std::memcpy(&x, p.x + i, sizeof x);
    std::memcpy(&y, p.y + i, sizeof y);
    std::memcpy(&z, p.z + i, sizeof z);
    const F4 xy0 = __builtin_shufflevector(x, y, 0, 4, 1, 5);    // x0 y0 x1 y1
    const F4 xy1 = __builtin_shufflevector(x, y, 2, 6, 3, 7);    // x2 y2 x3 y3
    const F4 z10 = __builtin_shufflevector(z, one, 0, 4, 1, 5);  // z0 1 z1 1
    const F4 z11 = __builtin_shufflevector(z, one, 2, 6, 3, 7);  // z2 1 z3 1
    const F4 r[4] = {__builtin_shufflevector(xy0, z10, 0, 1, 4, 5),
                     __builtin_shufflevector(xy0, z10, 2, 3, 6, 7),
                     __builtin_shufflevector(xy1, z11, 0, 1, 4, 5),
                     __builtin_shufflevector(xy1, z11, 2, 3, 6, 7)};
    std::memcpy(out + i, r, sizeof r);
  }
  for (; i < end; ++i) out[i] = Point4{p.x[i], p.y[i], p.z[i], 1.0f};
}

namespace {

// The update runs over blocks of whole rings: gather each CSR slot's offset d = v_j - v_i (one
// vector load and subtraction per slot from the packed positions) and its centre's metric into
// a small block, compute all the weights of the block in one branch-free loop that the compiler
// vectorises (quadratic form and exp_neg), then sum each ring in CSR order. The sums, and so the
// result, are exactly those of a plain per-vertex loop: the per-slot arithmetic is the same
// function of the same inputs, and each ring is summed serially in slot order.
constexpr Index kSlots = 512;
// A ring of at most kFill slots gets its centre's metric by whole-vector stores of kFill (or,
// for most rings, kFill / 2) copies; the next ring's fill overwrites the excess: six vector
// stores per vertex instead of six scalar stores per slot, the largest part of the gather (perf,
// 1M-vertex scan: the scalar gather was 54% of the pass).
constexpr Index kFill = 16;

struct SlotBlock {
  alignas(64) float d[kSlots][4];  ///< per slot: dx, dy, dz, 1 (v_j - v_i of the packed points)
  alignas(64) float m[6][kSlots + kFill];
  alignas(64) float w[kSlots];
};

// Weights of block slots [0, n); a = the alpha slots of the block (contiguous in CSR order).
template <bool PaperKernel>
[[gnu::always_inline]] inline void slot_weights(SlotBlock& b, const Real* a, Index n, float s) {
  for (Index t = 0; t < n; ++t) {
    const float x = b.d[t][0] * s, y = b.d[t][1] * s, z = b.d[t][2] * s;
    float q = x * (b.m[0][t] * x + b.m[1][t] * y + b.m[2][t] * z) +
              y * (b.m[1][t] * x + b.m[3][t] * y + b.m[4][t] * z) +
              z * (b.m[2][t] * x + b.m[4][t] * y + b.m[5][t] * z);
    if constexpr (PaperKernel) q = q * q;
    b.w[t] = a[t] * exp_neg(q);
  }
}

// Where a step puts its normalised weights: nowhere (the paper's update), or per CSR slot and
// per vertex (Variant::robust, whose back step and risk estimate reuse them).
struct WeightSink {
  Real* slot = nullptr;   ///< #E2: w_ij / sum (may be the alpha slots it reads: each slot is
                          ///< read by its own ring's gather, before that ring stores)
  float* self = nullptr;  ///< #V: w_ii / sum
  Point4* packed = nullptr;  ///< #V: the result packed as well (w = 1), or nullptr
  Index bad = 0;          ///< vertices kept because their sum or result was not finite
};

// Always inlined into update_range: the work must be compiled inside each target clone (an
// out-of-line helper is compiled once, for the default target, and both clones would call it).
// Store: also write the normalised weights into `sink` (the robust variant's forward step); the
// positions it writes are the same function of the same inputs either way.
template <bool PaperKernel, bool Store>
[[gnu::always_inline]] inline void update_impl(const MeshView& topo, const StepConsts& c,
                                               const VertexMetric* metric, const Real* alpha,
                                               const Point4* p, Index begin, Index end, Real* ox,
                                               Real* oy, Real* oz, WeightSink& sink) {
  const Index* vvo = topo.vv_offsets.data();
  const Index* vv = topo.vv.data();
  SlotBlock b;
  const float s = c.s;
  const Index k_last = vvo[end] > vvo[begin] ? vvo[end] - 1 : vvo[begin];
  auto load = [&](Index v) { return load4(p, v); };
  // Gathers slots [k0, k1) of centre v into the block from position t0.
  auto gather = [&](Index v, Index k0, Index k1, Index t0) {
    const VertexMetric& vm = metric[v];
    if (k1 - k0 <= kFill / 2) {  // most rings: half-width stores (measured 2-4% faster)
      for (int q = 0; q < 6; ++q) {
        const float mq = vm.m[q];
        float* dst = b.m[q] + t0;
        for (Index u = 0; u < kFill / 2; ++u) dst[u] = mq;
      }
    } else if (k1 - k0 <= kFill) {
      for (int q = 0; q < 6; ++q) {
        const float mq = vm.m[q];
        float* dst = b.m[q] + t0;
        for (Index u = 0; u < kFill; ++u) dst[u] = mq;
      }
    } else {
      for (int q = 0; q < 6; ++q)
        for (Index t = t0; t < t0 + (k1 - k0); ++t) b.m[q][t] = vm.m[q];
    }
    F4 ci = load(v);
    ci[3] = 0.0f;  // so that each offset's last lane is 1 - 0 = 1
    // The neighbour kPrefetchAhead slots ahead is requested at each slot (a poorly ordered mesh
    // otherwise waits on every position in turn). In the gather loop rather than a loop of its
    // own: measured faster on a well-ordered mesh, where the prefetches fill this loop's idle
    // slots. Pointers and 64-bit counts, and the clamp to the range's last slot only in the
    // range's last rings: 13 instructions per slot instead of 17.
    const Index* nb = vv + k0;
    float(*dst)[4] = b.d + t0;
    const std::size_t n = k1 - k0;
    if (std::size_t(k1) + kPrefetchAhead <= k_last) {
      const Index* ahead = nb + kPrefetchAhead;
      for (std::size_t u = 0; u < n; ++u) {
        __builtin_prefetch(p + ahead[u]);
        const F4 d = load(nb[u]) - ci;
        std::memcpy(dst[u], &d, sizeof d);
      }
    } else {
      for (std::size_t u = 0; u < n; ++u) {
        __builtin_prefetch(p + vv[std::min<std::size_t>(k0 + u + kPrefetchAhead, k_last)]);
        const F4 d = load(nb[u]) - ci;
        std::memcpy(dst[u], &d, sizeof d);
      }
    }
  };
  // Closed ring V_i*: the self term has Q_ii = 0, weight alpha_i and displacement 0, so the sums
  // start at (0, 0, 0; alpha_i). Differences rather than absolute positions: no digits lost to a
  // far-away origin. Float accumulation in slot order: a few dozen positive terms.
  // The four sums side by side, w (dx, dy, dz, 1) per slot: one 4-wide multiply and add, each
  // lane still summed in slot order (w * 1 = w exactly).
  auto accumulate = [&](F4& acc, Index t0, Index t1) {
    for (Index t = t0; t < t1; ++t) {
      F4 d;
      std::memcpy(&d, b.d[t], sizeof d);
      acc += b.w[t] * d;
    }
  };
  // Writes v's new position; returns 1 / sum if v moved (its weights are then usable), else -1.
  // 4-wide: lanes 0-2 are x, y, z (lane 3, 1 + sum w / sum, is not used).
  auto finish = [&](Index v, const F4& a) {
    const F4 pv = load(v);
    F4 o = pv;
    float moved = -1;
    if (!metric[v].keep) {
      const float inv = 1.0f / a[3];  // a[3] >= alpha_i > 0 (SPEC 1.5: never underflows)
      const F4 t = pv + a * inv;
      // Nothing non-finite leaves: a NaN weight (overflowing quadratic form) keeps the vertex.
      if (finite_xyz(t) && (!Store || std::isfinite(inv)))
        o = t, moved = inv;
      else if (Store)
        ++sink.bad;
    }
    ox[v] = o[0], oy[v] = o[1], oz[v] = o[2];
    if constexpr (Store)
      if (sink.packed) {
        o[3] = 1;
        std::memcpy(sink.packed + v, &o, sizeof o);
      }
    return moved;
  };
  // Store: slots [k0, k1) of v from block positions from t0, scaled by inv (-1: kept: zero
  // slots, self weight 1).
  auto store = [&](Index v, Index k0, Index k1, Index t0, float inv) {
    if constexpr (Store) {
      for (Index k = k0; k < k1; ++k) sink.slot[k] = inv >= 0 ? b.w[t0 + (k - k0)] * inv : 0;
      sink.self[v] = inv >= 0 ? metric[v].alpha * inv : 1.0f;
    }
  };
  Index i = begin;
  while (i < end) {
    const Index s0 = vvo[i];
    if (vvo[i + 1] - s0 > kSlots) {  // one ring larger than a block: in pieces, same order
      F4 a = {0, 0, 0, metric[i].alpha};
      for (Index k0 = s0; k0 < vvo[i + 1]; k0 += kSlots) {
        const Index k1 = std::min(vvo[i + 1], k0 + kSlots);
        gather(i, k0, k1, 0);
        slot_weights<PaperKernel>(b, alpha + k0, k1 - k0, s);
        accumulate(a, 0, k1 - k0);
      }
      const float inv = finish(i, a);
      if constexpr (Store)  // the weights again, piece by piece (each piece reads its own slots)
        for (Index k0 = s0; k0 < vvo[i + 1]; k0 += kSlots) {
          const Index k1 = std::min(vvo[i + 1], k0 + kSlots);
          gather(i, k0, k1, 0);
          slot_weights<PaperKernel>(b, alpha + k0, k1 - k0, s);
          store(i, k0, k1, 0, inv);
        }
      ++i;
      continue;
    }
    Index i1 = i + 1;  // whole rings [i, i1), at most kSlots slots
    while (i1 < end && vvo[i1 + 1] - s0 <= kSlots) ++i1;
    for (Index v = i; v < i1; ++v) gather(v, vvo[v], vvo[v + 1], vvo[v] - s0);
    slot_weights<PaperKernel>(b, alpha + s0, vvo[i1] - s0, s);  // vectorised
    for (Index v = i; v < i1; ++v) {
      F4 a = {0, 0, 0, metric[v].alpha};
      accumulate(a, vvo[v] - s0, vvo[v + 1] - s0);
      const float inv = finish(v, a);
      store(v, vvo[v], vvo[v + 1], vvo[v] - s0, inv);
    }
    i = i1;
  }
}

}  // namespace

PSM_VECTOR_CLONES
void update_range(const MeshView& topo, const StepConsts& c, const VertexMetric* metric,
                  const Real* alpha, const Point4* p, Index begin, Index end, Real* ox, Real* oy,
                  Real* oz) {
  WeightSink none;
  if (c.paper_kernel)
    update_impl<true, false>(topo, c, metric, alpha, p, begin, end, ox, oy, oz, none);
  else
    update_impl<false, false>(topo, c, metric, alpha, p, begin, end, ox, oy, oz, none);
}

PSM_VECTOR_CLONES
Index robust_update_range(const MeshView& topo, const StepConsts& c, const VertexMetric* metric,
                          Real* alpha_to_w, float* w_self, const Point4* p, Index begin,
                          Index end, Real* ox, Real* oy, Real* oz, Point4* po) {
  WeightSink sink{alpha_to_w, w_self, po, 0};
  update_impl<false, true>(topo, c, metric, alpha_to_w, p, begin, end, ox, oy, oz, sink);
  return sink.bad;
}

}  // namespace psm::detail
