// Range functions of one PSM iteration: the metric / area-weight pass and the Jacobi update.
//
// Based on: A. F. El Ouafdi, D. Ziou, H. Krim, "A smart stochastic approach for manifolds
// smoothing", SGP 2008: diffusion tensor eq. (3) and its inverse as the metric, area weights
// alpha of eq. (10), transition weights eq. (13), update eq. (14), Cauchy conductance eq. (15);
// as fixed by SPEC section 1 (kernel, boundary and degenerate-input rules).
// No TBB here: the callers split the ranges.
#include "engine/detail/psm_kernels.hpp"

#include "engine/detail/transpose.hpp"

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

namespace {
// Cloned without a declaration of its own (see PSM_VECTOR_CLONES); metric_range calls it.
PSM_VECTOR_CLONES
Index metric_range_kernel(const MeshView& topo, const StepConsts& c, const std::uint8_t* pinned,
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
  const std::size_t q_last = last_entry(vfo, begin, end);
  for (Index i0 = begin; i0 < end; i0 = next_block(i0, end, kVertexBlock)) {
    const int nb = int(std::min<Index>(kVertexBlock, end - i0));
    // The block's rings are contiguous in CSR order: one fill. Zeroed for kept vertices too: the
    // update's gather reads every slot of every ring.
    std::fill(alpha + vvo[i0], alpha + vvo[i0 + Index(nb)], Real(0));
    for (int j = 0; j < nb; ++j) {  // gather (scalar, through the vf index)
      const Index i = i0 + Index(j);
      const std::uint8_t fl = vflags[i];
      B.P[j] = 1, B.ku[j] = B.kuv[j] = B.kv[j] = 0;  // harmless stand-in for skipped lanes
      for (int d = 0; d < 3; ++d) B.n[d][j] = B.u[d][j] = 0;
      // Kept by rule (SPEC 1): isolated, boundary or non-manifold under `fixed`, pinned. No
      // estimate needed.
      if ((fl & kIsolated) || (!c.free_boundary && (fl & kFixedByBoundaryRule)) ||
          (pinned && pinned[i])) {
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
}  // namespace

Index metric_range(const MeshView& topo, const StepConsts& c, const std::uint8_t* pinned, Frames fr,
                   const FaceRecord* faces, Index begin, Index end, VertexMetric* metric,
                   Real* alpha) {
  return metric_range_kernel(topo, c, pinned, fr, faces, begin, end, metric, alpha);
}

namespace {

// The update runs kLanes vertices at a time (16 or 8, below), one per vector lane (every ring of
// at most kLaneSlots slots: almost all of a mesh). A scalar loop gathers each lane's offsets
// d = v_j - v_i (one vector load and subtraction per slot from the packed positions) and alphas
// into the block, slot t of the lanes side by side; per slot index t, a loop over the lanes that
// the compiler vectorises computes the weights (quadratic form and exp_neg) and also stores d
// deinterleaved (dx, dy, dz rows), and explicit lane vectors add w (d, 1) into each lane's sums,
// masked past the lane's ring (the compiler's own loop kept the sums in memory across t); the
// finish runs over the lanes at once. Each ring is still summed serially in slot order from the
// same start with the same per-slot arithmetic, so the result is bitwise that of a plain
// per-vertex loop, for either lane count. Against blocks of slots with a sum loop per ring:
// no metric fills (a lane holds its vertex's metric), one accumulate step for all lanes, the
// finish vectorised.
// A longer ring runs by itself through a block of slots, in pieces of kSlots, in the same order.
// Lanes per block: 16 on CPUs with AVX-512F (32 vector registers), 8 elsewhere: with 16 ymm
// registers the AVX2 clone spilled the weights loop's constants and the sums at 16 lanes.
// The sums once deinterleaved the 4-float offsets with 16-lane shuffles, which the AVX2 clone
// turned into one insert per float: reading the weights loop's dx, dy, dz rows instead, and the
// shift for the mask (below), took the AVX2 clone's update from 507 to 282 instructions per
// vertex (callgrind, one pass over igea's 134,345 vertices, 1 thread).
template <int Lanes>
struct LaneVectors;
template <>
struct LaneVectors<16> {
  using F = V16;
  using I = I16;
};
template <>
struct LaneVectors<8> {
  using F = float __attribute__((vector_size(32)));
  using I = std::int32_t __attribute__((vector_size(32)));
};
template <int Lanes>
using LaneF = typename LaneVectors<Lanes>::F;
template <int Lanes>
using LaneI = typename LaneVectors<Lanes>::I;
// dst = a where m is all ones (lane by lane). By reference: a vector passed by value would change
// the ABI between the clones.
template <int Lanes>
[[gnu::always_inline]] inline void select_into(LaneF<Lanes>& dst, const LaneI<Lanes>& m,
                                               const LaneF<Lanes>& a) {
  // Casts between vector types of one size reinterpret the bits (no memcpy through memory: with
  // it the AVX2 clone kept the sums on the stack).
  using I = LaneI<Lanes>;
  dst = LaneF<Lanes>((I(a) & m) | (I(dst) & ~m));
}
constexpr int kLaneSlots = 16;
constexpr Index kSlots = 512;

template <int kLanes>
struct LaneBlock {
  alignas(64) float d[kLaneSlots][kLanes][4];  ///< slot t of lane l: dx, dy, dz, 1
  alignas(64) float a[kLaneSlots][kLanes];     ///< slot t of lane l: alpha_j
  alignas(64) float w[kLaneSlots][kLanes];     ///< slot t of lane l: the weight
  alignas(64) float x[kLaneSlots][kLanes];     ///< slot t of lane l: dx (d deinterleaved by the
  alignas(64) float y[kLaneSlots][kLanes];     ///< weights loop for the sums), dy
  alignas(64) float z[kLaneSlots][kLanes];     ///< and dz
  alignas(64) float m[6][kLanes];              ///< each lane's metric
  alignas(64) float self[kLanes];              ///< alpha_i (1 in an unused lane)
  alignas(64) float p[3][kLanes];              ///< v_i
  alignas(64) float o[3][kLanes];              ///< the result
  alignas(64) float inv[kLanes];               ///< Store: 1 / sum if the vertex moved, else -1
  alignas(64) Mask ok[kLanes];                 ///< Store: all ones if the vertex moved
  alignas(64) Mask keep[kLanes];               ///< all ones: the vertex is copied (or unused)
  alignas(64) std::int32_t len[kLanes];        ///< ring length (0 in an unused lane)
};

struct SlotBlock {
  alignas(64) float d[kSlots][4];  ///< per slot: dx, dy, dz, 1 (v_j - v_i of the packed points)
  alignas(64) float m[6][kSlots];
  alignas(64) float w[kSlots];
};

// The weight of eq. 13 at unscaled offset (dx, dy, dz) under metric m (its six entries).
template <bool PaperKernel>
[[gnu::always_inline]] inline float slot_weight(float a, float dx, float dy, float dz,
                                                const float (&m)[6], float s) {
  const float x = dx * s, y = dy * s, z = dz * s;
  float q = x * (m[0] * x + m[1] * y + m[2] * z) + y * (m[1] * x + m[3] * y + m[4] * z) +
            z * (m[2] * x + m[4] * y + m[5] * z);
  if constexpr (PaperKernel) q = q * q;
  return a * exp_neg(q);
}

// Weights of block slots [0, n); a = the alpha slots of the block (contiguous in CSR order).
template <bool PaperKernel>
[[gnu::always_inline]] inline void slot_weights(SlotBlock& b, const Real* a, Index n, float s) {
  for (Index t = 0; t < n; ++t) {
    const float m[6] = {b.m[0][t], b.m[1][t], b.m[2][t], b.m[3][t], b.m[4][t], b.m[5][t]};
    b.w[t] = slot_weight<PaperKernel>(a[t], b.d[t][0], b.d[t][1], b.d[t][2], m, s);
  }
}

// Where a step puts its normalised weights: nowhere (the paper's update), or per CSR slot and
// per vertex (Variant::robust, whose back step and risk estimate reuse them).
struct WeightSink {
  Real* slot = nullptr;      ///< #E2: w_ij / sum (may be the alpha slots it reads: each slot is
                             ///< read by its own ring's gather, before that ring stores)
  float* self = nullptr;     ///< #V: w_ii / sum
  Point4* packed = nullptr;  ///< #V: the result packed as well (w = 1), or nullptr
  Index bad = 0;             ///< vertices kept because their sum or result was not finite
};

// Always inlined into update_range: the work must be compiled inside each target clone (an
// out-of-line helper is compiled once, for the default target, and both clones would call it).
// Store: also write the normalised weights into `sink` (the robust variant's forward step); the
// positions it writes are the same function of the same inputs either way.
template <bool PaperKernel, bool Store, int kLanes>
[[gnu::always_inline]] inline void update_impl(const MeshView& topo, const StepConsts& c,
                                               const VertexMetric* metric, const Real* alpha,
                                               const Point4* p, Index begin, Index end, Real* ox,
                                               Real* oy, Real* oz, WeightSink& sink) {
  const Index* vvo = topo.vv_offsets.data();
  const Index* vv = topo.vv.data();
  const float s = c.s;
  const std::size_t k_last = last_entry(vvo, begin, end);
  auto load = [&](Index v) { return load4(p, v); };
  // Slots [k0, k1) of centre v: put(u, d_u, k0 + u) with d_u = v_j - v_i as (dx, dy, dz, 1).
  // The neighbour kPrefetchAhead slots ahead is requested at each slot (a poorly ordered mesh
  // otherwise waits on every position in turn). In the gather loop rather than a loop of its
  // own: measured faster on a well-ordered mesh, where the prefetches fill this loop's idle
  // slots. 64-bit counts.
  auto gather = [&](Index v, Index k0, Index k1, auto&& put) __attribute__((always_inline)) {
    F4 ci = load(v);
    ci[3] = 0.0f;  // so that each offset's last lane is 1 - 0 = 1
    const Index* nb = vv + k0;
    const std::size_t n = k1 - k0;
    with_prefetch_clamp(k1, k_last, [&](auto clamp) __attribute__((always_inline)) {
      for (std::size_t u = 0; u < n; ++u) {
        __builtin_prefetch(p + vv[prefetch_entry(std::size_t(k0) + u, k_last, clamp)]);
        put(u, load(nb[u]) - ci, std::size_t(k0) + u);
      }
    });
  };
  // Writes v's new position from its sums (lanes 0-2: sum w d, lane 3: sum w; for a ring by
  // itself); returns 1 / sum if v moved (its weights are then usable), else -1.
  auto finish = [&](Index v, const F4& a) __attribute__((always_inline)) {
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

  // Either path sums the closed ring V_i*: the self term has Q_ii = 0, weight alpha_i and
  // displacement 0, so the sums start at (0, 0, 0; alpha_i). Differences rather than absolute
  // positions: no digits lost to a far-away origin. Float accumulation in slot order: positive
  // terms, a few dozen at most on a mesh of sane valences.
  // A ring longer than kLaneSlots: by itself, in pieces of kSlots. The four sums side by side,
  // w (dx, dy, dz, 1) per slot: one 4-wide multiply and add (w * 1 = w exactly).
  SlotBlock sb;
  auto long_ring = [&](SlotBlock & b, Index v) __attribute__((always_inline)) {
    const VertexMetric& vm = metric[v];
    auto piece = [&](Index k0, Index k1) {
      for (int q = 0; q < 6; ++q)
        for (Index t = 0; t < k1 - k0; ++t) b.m[q][t] = vm.m[q];
      gather(v, k0, k1, [&](std::size_t u, const F4& d, std::size_t) {
        std::memcpy(b.d[u], &d, sizeof d);
      });
      slot_weights<PaperKernel>(b, alpha + k0, k1 - k0, s);
    };
    F4 a = {0, 0, 0, vm.alpha};
    for (Index k0 = vvo[v], k1; k0 < vvo[v + 1]; k0 = k1) {
      k1 = next_block(k0, vvo[v + 1], kSlots);
      piece(k0, k1);
      for (Index t = 0; t < k1 - k0; ++t) {
        F4 d;
        std::memcpy(&d, b.d[t], sizeof d);
        a += b.w[t] * d;
      }
    }
    const float inv = finish(v, a);
    if constexpr (Store) {
      // A ring of several pieces: the weights again, piece by piece (each piece reads its own
      // slots before it stores them); a ring of one piece still has them in the block.
      const bool one_piece = vvo[v + 1] - vvo[v] <= kSlots;
      for (Index k0 = vvo[v], k1; k0 < vvo[v + 1]; k0 = k1) {
        k1 = next_block(k0, vvo[v + 1], kSlots);
        if (!one_piece) piece(k0, k1);
        for (Index k = k0; k < k1; ++k) sink.slot[k] = inv >= 0 ? b.w[k - k0] * inv : 0;
      }
      sink.self[v] = inv >= 0 ? vm.alpha * inv : 1.0f;
    }
  };

  // Vertices [i0, i0 + nl), nl <= kLanes, rings of at most kLaneSlots slots: one per lane.
  LaneBlock<kLanes> L;
  using VL = LaneF<kLanes>;
  using IL = LaneI<kLanes>;
  // Slots past a lane's ring hold what an earlier block left there (masked out of the sums):
  // zero at first, so nothing is read uninitialised.
  std::memset(&L, 0, sizeof L);
  auto lanes = [&](Index i0, int nl) __attribute__((always_inline)) {
    const VertexMetric* rec = metric + i0;
    const Point4* pv = p + i0;
    const Index* off = vvo + i0;
    // One loop body for both: a full block (nearly all) runs it with a constant count, which
    // the compiler vectorises without a remainder (a runtime count measured ~9% slower on the
    // whole pass, 1 thread).
    auto copy_lanes = [&](int count) __attribute__((always_inline)) {
      for (int l = 0; l < count; ++l) {  // vectorised
        for (int q = 0; q < 6; ++q) L.m[q][l] = rec[l].m[q];
        L.self[l] = rec[l].alpha;
        L.keep[l] = -Mask(rec[l].keep != 0);
        L.p[0][l] = pv[l].x, L.p[1][l] = pv[l].y, L.p[2][l] = pv[l].z;
        L.len[l] = std::int32_t(off[l + 1] - off[l]);
      }
    };
    if (nl == kLanes)
      copy_lanes(kLanes);
    else
      copy_lanes(nl);
    for (int l = nl; l < kLanes; ++l) {  // unused lanes: kept, no ring, a harmless sum
      for (int q = 0; q < 6; ++q) L.m[q][l] = 0;
      L.self[l] = 1, L.keep[l] = Mask(-1), L.len[l] = 0;
      L.p[0][l] = L.p[1][l] = L.p[2][l] = 0;
    }
    int tmax = 0;
    for (int l = 0; l < kLanes; ++l) tmax = std::max(tmax, int(L.len[l]));
    for (int l = 0; l < nl; ++l) {
      const Index v = i0 + Index(l);
      gather(v, vvo[v], vvo[v + 1], [&](std::size_t u, const F4& d, std::size_t k) {
        std::memcpy(L.d[u][l], &d, sizeof d);
        L.a[u][l] = alpha[k];
      });
    }
    for (int t = 0; t < tmax; ++t)
      for (int l = 0; l < kLanes; ++l) {  // vectorised
        const float m[6] = {L.m[0][l], L.m[1][l], L.m[2][l], L.m[3][l], L.m[4][l], L.m[5][l]};
        const float dx = L.d[t][l][0], dy = L.d[t][l][1], dz = L.d[t][l][2];
        L.x[t][l] = dx, L.y[t][l] = dy, L.z[t][l] = dz;
        L.w[t][l] = slot_weight<PaperKernel>(L.a[t][l], dx, dy, dz, m, s);
      }
    // The sums in registers, the lanes side by side, each lane in slot order (explicit vectors:
    // the compiler kept arrays in memory across the slot loop).
    VL sx = {}, sy = {}, sz = {}, sw;
    IL len;
    std::memcpy(&sw, L.self, sizeof sw);
    std::memcpy(&len, L.len, sizeof len);
    for (int t = 0; t < tmax; ++t) {
      VL dx, dy, dz, w;
      std::memcpy(&dx, L.x[t], sizeof dx);
      std::memcpy(&dy, L.y[t], sizeof dy);
      std::memcpy(&dz, L.z[t], sizeof dz);
      std::memcpy(&w, L.w[t], sizeof w);
      // t < len as (t - len) >> 31 (both at most 16): a vector compare here is scalarised in
      // the AVX2 clone by GCC 12 (one setl per lane), the shift is not.
      const IL in = (IL{} + t - len) >> 31;
      select_into<kLanes>(sx, in, sx + w * dx);
      select_into<kLanes>(sy, in, sy + w * dy);
      select_into<kLanes>(sz, in, sz + w * dz);
      select_into<kLanes>(sw, in, sw + w);
    }
    alignas(64) float ax[kLanes], ay[kLanes], az[kLanes], aw[kLanes];
    std::memcpy(ax, &sx, sizeof ax);
    std::memcpy(ay, &sy, sizeof ay);
    std::memcpy(az, &sz, sizeof az);
    std::memcpy(aw, &sw, sizeof aw);
    for (int l = 0; l < kLanes; ++l) {  // vectorised
      const float inv = 1.0f / aw[l];   // aw >= alpha_i > 0 (SPEC 1.5: never underflows)
      const float tx = L.p[0][l] + ax[l] * inv, ty = L.p[1][l] + ay[l] * inv,
                  tz = L.p[2][l] + az[l] * inv;
      // Nothing non-finite leaves: a NaN weight (overflowing quadratic form) keeps the vertex.
      Mask ok = ~L.keep[l] & finite_mask(tx) & finite_mask(ty) & finite_mask(tz);
      if constexpr (Store) ok &= finite_mask(inv);
      L.o[0][l] = sel(ok, tx, L.p[0][l]);
      L.o[1][l] = sel(ok, ty, L.p[1][l]);
      L.o[2][l] = sel(ok, tz, L.p[2][l]);
      if constexpr (Store) L.inv[l] = sel(ok, inv, -1.0f), L.ok[l] = ok;
    }
    if (nl == kLanes) {  // whole vectors
      std::memcpy(ox + i0, L.o[0], sizeof L.o[0]);
      std::memcpy(oy + i0, L.o[1], sizeof L.o[1]);
      std::memcpy(oz + i0, L.o[2], sizeof L.o[2]);
    } else {
      for (int l = 0; l < nl; ++l) {
        const Index v = i0 + Index(l);
        ox[v] = L.o[0][l], oy[v] = L.o[1][l], oz[v] = L.o[2][l];
      }
    }
    if constexpr (Store) {
      for (int l = 0; l < nl; ++l) {
        const Index v = i0 + Index(l);
        const float inv = L.inv[l];
        if (!L.keep[l] && !L.ok[l]) ++sink.bad;
        if (sink.packed) sink.packed[v] = Point4{L.o[0][l], L.o[1][l], L.o[2][l], 1.0f};
        for (Index k = vvo[v]; k < vvo[v + 1]; ++k)
          sink.slot[k] = inv >= 0 ? L.w[k - vvo[v]][l] * inv : 0;
        sink.self[v] = inv >= 0 ? L.self[l] * inv : 1.0f;
      }
    }
  };

  Index i = begin;
  while (i < end) {
    if (vvo[i + 1] - vvo[i] > Index(kLaneSlots)) {
      long_ring(sb, i);
      ++i;
      continue;
    }
    int nl = 1;
    while (nl < kLanes && i + Index(nl) < end &&
           vvo[i + Index(nl) + 1] - vvo[i + Index(nl)] <= Index(kLaneSlots))
      ++nl;
    lanes(i, nl);
    i += Index(nl);
  }
}

}  // namespace

namespace {
// Cloned without a declaration of its own (see PSM_VECTOR_CLONES); update_range calls it.
PSM_VECTOR_CLONES
void update_range_kernel(const MeshView& topo, const StepConsts& c, const VertexMetric* metric,
                         const Real* alpha, const Point4* p, Index begin, Index end, Real* ox,
                         Real* oy, Real* oz) {
  WeightSink none;
  const bool wide = wide_shuffles();  // AVX-512F: 16 lanes (see LaneVectors)
  if (c.paper_kernel && wide)
    update_impl<true, false, 16>(topo, c, metric, alpha, p, begin, end, ox, oy, oz, none);
  else if (c.paper_kernel)
    update_impl<true, false, 8>(topo, c, metric, alpha, p, begin, end, ox, oy, oz, none);
  else if (wide)
    update_impl<false, false, 16>(topo, c, metric, alpha, p, begin, end, ox, oy, oz, none);
  else
    update_impl<false, false, 8>(topo, c, metric, alpha, p, begin, end, ox, oy, oz, none);
}
}  // namespace

void update_range(const MeshView& topo, const StepConsts& c, const VertexMetric* metric,
                  const Real* alpha, const Point4* p, Index begin, Index end, Real* ox, Real* oy,
                  Real* oz) {
  update_range_kernel(topo, c, metric, alpha, p, begin, end, ox, oy, oz);
}

namespace {
// Cloned without a declaration of its own (see PSM_VECTOR_CLONES); robust_update_range calls it.
PSM_VECTOR_CLONES
Index robust_update_range_kernel(const MeshView& topo, const StepConsts& c,
                                 const VertexMetric* metric, Real* alpha_to_w, float* w_self,
                                 const Point4* p, Index begin, Index end, Real* ox, Real* oy,
                                 Real* oz, Point4* po) {
  WeightSink sink{alpha_to_w, w_self, po, 0};
  if (wide_shuffles())
    update_impl<false, true, 16>(topo, c, metric, alpha_to_w, p, begin, end, ox, oy, oz, sink);
  else
    update_impl<false, true, 8>(topo, c, metric, alpha_to_w, p, begin, end, ox, oy, oz, sink);
  return sink.bad;
}
}  // namespace

Index robust_update_range(const MeshView& topo, const StepConsts& c, const VertexMetric* metric,
                          Real* alpha_to_w, float* w_self, const Point4* p, Index begin, Index end,
                          Real* ox, Real* oy, Real* oz, Point4* po) {
  return robust_update_range_kernel(topo, c, metric, alpha_to_w, w_self, p, begin, end, ox, oy, oz,
                                    po);
}

}  // namespace psm::detail
