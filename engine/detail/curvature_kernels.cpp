// Range functions of the curvature estimate (see curvature_kernels.hpp for the passes and units).
//
// Based on: S. Rusinkiewicz, "Estimating Curvatures and Their Derivatives on Triangle Meshes",
// 3DPVT 2004; N. Max, "Weights for Computing Vertex Normals from Facet Normals", JGT 1999;
// M. Meyer et al., "Discrete Differential-Geometry Operators for Triangulated 2-Manifolds", 2002.
// Implemented from the formulas of SPEC section 2.
//
// The face pass is written as a branch-free loop over a block of faces (gather the corners into
// a small SoA block, compute, scatter the block into the records) so that GCC vectorises it with
// the default (SSE2) target and wider ones. Branch-free means: selections by integer masks on
// the float bit patterns (a float comparison in a conditional blocks if-conversion under the
// default -ftrapping-math), and square roots by a reciprocal-square-root iteration (std::sqrt may
// set errno, which blocks vectorisation under the default -fmath-errno). Both are exact functions
// of their inputs, so a vector lane, the scalar remainder loop and the serial reference agree
// bit for bit (the engine is compiled with -ffp-contract=off).
#include "engine/detail/curvature_kernels.hpp"

#include "engine/detail/branchless.hpp"
#include "engine/detail/quad.hpp"
#include "engine/detail/transpose.hpp"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdint>
#include <cstring>

namespace psm::detail {

float length_scale(double mean_edge) {
  if (!(mean_edge > 0) || !std::isfinite(mean_edge)) return 1.0f;
  const int k = int(std::lround(-std::log2(mean_edge)));
  return std::ldexp(1.0f, std::clamp(k, -120, 120));
}

// Four vertices at a time: three loads and a transpose of (x, y, z, 1) (the plain loop compiled to
// scalar inserts and stores).
void pack_range(const Coords& p, Index begin, Index end, Point4* out, bool stream) {
  Index i = begin;
  const float ones[4] = {1, 1, 1, 1};
  for (; i + 4 <= end; i += 4) {
    Quad x = load_quad(p.x + i), y = load_quad(p.y + i), z = load_quad(p.z + i),
         w = load_quad(ones);
    transpose4(x, y, z, w);
    store_quad(&out[i].x, x, stream), store_quad(&out[i + 1].x, y, stream);
    store_quad(&out[i + 2].x, z, stream), store_quad(&out[i + 3].x, w, stream);
  }
  for (; i < end; ++i) out[i] = Point4{p.x[i], p.y[i], p.z[i], 1.0f};
  stream_fence(stream);
}

namespace {

// Frames: corners of whole vertex stars in blocks. Per corner (vertex i, face f): the edges a, b
// from i to the face's next and previous corners, and the Max-weighted area vector
// (a x b) / (|a|^2 |b|^2), computed in one vectorised loop; then each vertex sums its corners in
// vf order (serially, so the sum is that of a plain loop) and builds its tangent axis.
constexpr Index kCorners = 512;

struct CornerBlock {
  alignas(64) float a[3][kCorners], b[3][kCorners], w[3][kCorners];
};

[[gnu::always_inline]] inline void corner_normals(CornerBlock& B, Index n, float s) {
  for (Index t = 0; t < n; ++t) {
    const float ax = B.a[0][t] * s, ay = B.a[1][t] * s, az = B.a[2][t] * s;
    const float bx = B.b[0][t] * s, by = B.b[1][t] * s, bz = B.b[2][t] * s;
    const float lab = (ax * ax + ay * ay + az * az) * (bx * bx + by * by + bz * bz);
    // A zero edge skips the face (SPEC 2.1); so does an edge 1e-15 times shorter than the mean
    // edge, whose weight 1 / (|a|^2 |b|^2) would overflow.
    const Mask ok = greater_than_positive(lab, 1e-30f);
    const float w = 1.0f / sel(ok, lab, 1.0f);
    // a x b is the face's n = a x b of SPEC 2.1 (same orientation), seen from this corner.
    B.w[0][t] = sel(ok, w * (ay * bz - az * by), 0.0f);
    B.w[1][t] = sel(ok, w * (az * bx - ax * bz), 0.0f);
    B.w[2][t] = sel(ok, w * (ax * by - ay * bx), 0.0f);
  }
}

// Unit normal from the summed area vectors; (0, 0, 0) if the sum vanishes or is not finite.
inline void unit_normal(float sx, float sy, float sz, float n[3]) {
  n[0] = n[1] = n[2] = 0;
  const float l2 = sx * sx + sy * sy + sz * sz;
  if (!(l2 > 0) || !std::isfinite(l2)) return;
  const float il = 1.0f / std::sqrt(l2);
  n[0] = sx * il, n[1] = sy * il, n[2] = sz * il;
}

// Tangent axis u = normalise(g x N) with g the first edge of block positions [t0, t1) (next,
// then previous corner of each incident face, in vf order) not parallel to N (SPEC 2.3).
inline void tangent_axis(const CornerBlock& B, Index t0, Index t1, float s, const float n[3],
                         float u[3]) {
  u[0] = u[1] = u[2] = 0;
  if (n[0] == 0 && n[1] == 0 && n[2] == 0) return;
  for (Index t = t0; t < t1; ++t)
    for (const float(*e)[kCorners] : {B.a, B.b}) {
      const float gx = e[0][t] * s, gy = e[1][t] * s, gz = e[2][t] * s;
      const float cx = gy * n[2] - gz * n[1], cy = gz * n[0] - gx * n[2], cz = gx * n[1] - gy * n[0];
      const float lc = cx * cx + cy * cy + cz * cz, lg = gx * gx + gy * gy + gz * gz;
      if (lc > 1e-6f * lg && std::isfinite(lc)) {  // sin(g, N) > 1e-3
        const float ic = 1.0f / std::sqrt(lc);
        u[0] = cx * ic, u[1] = cy * ic, u[2] = cz * ic;
        return;
      }
    }
  // Every edge parallel to N (not possible with a nonzero normal sum; kept for safety): the axis
  // least aligned with N.
  const float ax = std::abs(n[0]), ay = std::abs(n[1]), az = std::abs(n[2]);
  const int k = (ax <= ay && ax <= az) ? 0 : (ay <= az ? 1 : 2);
  const float g[3] = {float(k == 0), float(k == 1), float(k == 2)};
  const float cx = g[1] * n[2] - g[2] * n[1], cy = g[2] * n[0] - g[0] * n[2],
              cz = g[0] * n[1] - g[1] * n[0];
  const float ic = 1.0f / std::sqrt(cx * cx + cy * cy + cz * cz);
  u[0] = cx * ic, u[1] = cy * ic, u[2] = cz * ic;
}

// Per-vertex part of the frames pass, for a block of whole stars: the summed area vector S and
// the first tangent candidate g (the first corner's next edge) of each vertex in, its unit normal
// and tangent axis out, branch-free so that the compiler vectorises it. The same operations as
// unit_normal() and the first step of tangent_axis(); a vertex whose first candidate is
// (nearly) parallel to N is flagged and finished by tangent_axis() itself.
constexpr int kStars = 128;

struct StarBlock {
  alignas(64) float S[3][kStars], g[3][kStars], n[3][kStars], u[3][kStars];
  alignas(64) Mask retry[kStars];
};

[[gnu::always_inline]] inline void star_frame(StarBlock& F, int j) {
  const float sx = F.S[0][j], sy = F.S[1][j], sz = F.S[2][j];
  const float l2 = sx * sx + sy * sy + sz * sz;
  const Mask ok = positive(l2) & finite_mask(l2);
  const float il = 1.0f / std::sqrt(l2);
  const float n[3] = {sel(ok, sx * il, 0.0f), sel(ok, sy * il, 0.0f), sel(ok, sz * il, 0.0f)};
  const Mask has_n = ~(is_zero(n[0]) & is_zero(n[1]) & is_zero(n[2]));
  const float gx = F.g[0][j], gy = F.g[1][j], gz = F.g[2][j];
  const float cx = gy * n[2] - gz * n[1], cy = gz * n[0] - gx * n[2], cz = gx * n[1] - gy * n[0];
  const float lc = cx * cx + cy * cy + cz * cz, lg = gx * gx + gy * gy + gz * gz;
  // lc > 1e-6 lg && isfinite(lc): both are sums of squares, so >= 0 or NaN, and a NaN lg
  // implies a NaN lc (then rejected by finite_mask).
  const Mask take = finite_mask(lc) & -Mask(bits(lc) > bits(1e-6f * lg));
  const float ic = 1.0f / std::sqrt(lc);
  const Mask use = has_n & take;
  for (int d = 0; d < 3; ++d) F.n[d][j] = n[d];
  F.u[0][j] = sel(use, cx * ic, 0.0f);
  F.u[1][j] = sel(use, cy * ic, 0.0f);
  F.u[2][j] = sel(use, cz * ic, 0.0f);
  F.retry[j] = has_n & ~take;
}

}  // namespace

namespace {
// Cloned without a declaration of its own (see PSM_VECTOR_CLONES); frames_range calls it.
PSM_VECTOR_CLONES
void frames_range_kernel(const MeshView& topo, const Coords& p, const Point4* pk, float s,
                         Index begin, Index end, FramesOut out, bool stream) {
  const Index* vfo = topo.vf_offsets.data();
  CornerBlock B;
  StarBlock F;
  const bool wide = wide_shuffles();
  // A corner's next and previous vertex through its vv slots (vf_slots): two sequential loads
  // and two from the vertex's own ring, where the face's indices cost a scattered load and the
  // corner arithmetic (frames pass at 1M, medians of 5 alternating rounds: 37.5 -> 31.8 ms on
  // 1 thread, 19.3 -> 16.3 on 2; shuffled 172 -> 93 on 1 thread).
  const Index* vfs = topo.vf_slots.data();
  const Index* vv = topo.vv.data();
  // The neighbours from the packed positions (one 16-byte load each, where the SoA arrays cost
  // three scattered loads), 4 corners at a time by transposes of the offsets. Each corner
  // prefetches the next vertex (only: each neighbour of an interior vertex is the next vertex of
  // one of its corners) of the corner kPrefetchAhead corners ahead.
  const std::size_t q_last = last_entry(vfo, begin, end);
  // Inlined: a lambda compiled out of line is compiled once, for the default target, and the
  // clones would call it.
  auto gather = [&](Index i, Index q0, Index q1, Index t0) __attribute__((always_inline)) {
    with_prefetch_clamp(q1, q_last, [&](auto clamp) __attribute__((always_inline)) {
      auto prefetch = [&](Index q) __attribute__((always_inline)) {
        __builtin_prefetch(pk + vv[vfs[2 * prefetch_entry(q, q_last, clamp)]]);
      };
      const Quad pi = load_quad(&pk[i].x);
      Index q = q0;
      for (; q + 4 <= q1; q += 4) {
        Quad a[4], b[4];
        for (int k = 0; k < 4; ++k) {
          const std::size_t c = 2 * (std::size_t(q) + k);
          prefetch(q + k);
          a[k] = sub_quad(load_quad(&pk[vv[vfs[c]]].x), pi);
          b[k] = sub_quad(load_quad(&pk[vv[vfs[c + 1]]].x), pi);
        }
        transpose4(a[0], a[1], a[2], a[3]);
        transpose4(b[0], b[1], b[2], b[3]);
        const Index t = t0 + (q - q0);
        for (int d = 0; d < 3; ++d) store_quad(&B.a[d][t], a[d], false);
        for (int d = 0; d < 3; ++d) store_quad(&B.b[d][t], b[d], false);
      }
      const float px = pk[i].x, py = pk[i].y, pz = pk[i].z;
      for (; q < q1; ++q) {
        const Index t = t0 + (q - q0);
        prefetch(q);
        const Point4& a = pk[vv[vfs[2 * std::size_t(q)]]];
        const Point4& b = pk[vv[vfs[2 * std::size_t(q) + 1]]];
        B.a[0][t] = a.x - px, B.a[1][t] = a.y - py, B.a[2][t] = a.z - pz;
        B.b[0][t] = b.x - px, B.b[1][t] = b.y - py, B.b[2][t] = b.z - pz;
      }
    });
  };
  auto store = [&](Index i, const float n[3], const float u[3]) {
    VertexFrame& r = out[i];
    r.p[0] = p.x[i], r.p[1] = p.y[i], r.p[2] = p.z[i];
    for (int d = 0; d < 3; ++d) r.n[d] = n[d], r.u[d] = u[d];
    for (float& v : r.pad) v = 0;
  };
  Index i = begin;
  while (i < end) {
    const Index q0 = vfo[i];
    float n[3], u[3];
    if (vfo[i + 1] - q0 > kCorners) {  // one star larger than a block: in pieces, same order
      float sx = 0, sy = 0, sz = 0;
      for (Index k0 = q0, k1; k0 < vfo[i + 1]; k0 = k1) {
        k1 = next_block(k0, vfo[i + 1], kCorners);
        gather(i, k0, k1, 0);
        corner_normals(B, k1 - k0, s);
        for (Index t = 0; t < k1 - k0; ++t) sx += B.w[0][t], sy += B.w[1][t], sz += B.w[2][t];
      }
      unit_normal(sx, sy, sz, n);
      gather(i, q0, q0 + kCorners, 0);  // the tangent axis comes from the first corners
      tangent_axis(B, 0, kCorners, s, n, u);
      store(i, n, u);
      ++i;
      continue;
    }
    Index i1 = i + 1;  // whole stars [i, i1), at most kCorners corners and kStars stars
    while (i1 < end && i1 - i < Index(kStars) && vfo[i1 + 1] - q0 <= kCorners) ++i1;
    for (Index v = i; v < i1; ++v) gather(v, vfo[v], vfo[v + 1], vfo[v] - q0);
    corner_normals(B, vfo[i1] - q0, s);  // vectorised
    const int nb = int(i1 - i);
    for (int j = 0; j < nb; ++j) {  // each star's sum in vf order, and its first edge
      const Index t0 = vfo[i + j] - q0, t1 = vfo[i + j + 1] - q0;
      float sx = 0, sy = 0, sz = 0;
      for (Index t = t0; t < t1; ++t) sx += B.w[0][t], sy += B.w[1][t], sz += B.w[2][t];
      F.S[0][j] = sx, F.S[1][j] = sy, F.S[2][j] = sz;
      for (int d = 0; d < 3; ++d) F.g[d][j] = t1 > t0 ? B.a[d][t0] * s : 0.0f;
    }
    for (int j = 0; j < nb; ++j) star_frame(F, j);  // vectorised
    for (int j = 0; j < nb; ++j)
      if (F.retry[j]) {
        for (int d = 0; d < 3; ++d) n[d] = F.n[d][j];
        tangent_axis(B, vfo[i + j] - q0, vfo[i + j + 1] - q0, s, n, u);
        for (int d = 0; d < 3; ++d) F.u[d][j] = u[d];
      }
    // The records by transposes (rows p, n, u, then zeros): 16 at a time where the CPU has
    // AVX-512F, else 4 at a time; the last ones one by one.
    int j0 = 0;
    if (wide)
      for (; j0 + 16 <= nb; j0 += 16) {
        V16 r[16];
        const float* rows[9] = {p.x + i + j0, p.y + i + j0, p.z + i + j0, F.n[0] + j0, F.n[1] + j0,
                                F.n[2] + j0, F.u[0] + j0, F.u[1] + j0, F.u[2] + j0};
        for (int q = 0; q < 9; ++q) std::memcpy(&r[q], rows[q], sizeof(V16));
        for (int q = 9; q < 16; ++q) r[q] = V16{};
        transpose16(r);
        for (int j = 0; j < 16; ++j) {
          const float* v = reinterpret_cast<const float*>(&r[j]);
          store_record(record_floats(out + i + j0 + j), load_quad(v), load_quad(v + 4),
                       load_quad(v + 8), load_quad(v + 12), stream);
        }
      }
    for (; j0 + 4 <= nb; j0 += 4) {
      const float* rows[9] = {p.x + i + j0, p.y + i + j0, p.z + i + j0, F.n[0] + j0, F.n[1] + j0,
                              F.n[2] + j0,  F.u[0] + j0,  F.u[1] + j0,  F.u[2] + j0};
      Quad q[12];
      for (int r = 0; r < 9; ++r) q[r] = load_quad(rows[r]);
      q[9] = q[10] = q[11] = zero_quad();
      for (int r = 0; r < 12; r += 4) transpose4(q[r], q[r + 1], q[r + 2], q[r + 3]);
      for (int j = 0; j < 4; ++j)
        store_record(record_floats(out + i + j0 + j), q[j], q[4 + j], q[8 + j], zero_quad(),
                     stream);
    }
    for (int j = j0; j < nb; ++j) {
      for (int d = 0; d < 3; ++d) n[d] = F.n[d][j], u[d] = F.u[d][j];
      store(i + j, n, u);
    }
    i = i1;
  }
  stream_fence(stream);
}
}  // namespace

void frames_range(const MeshView& topo, const Coords& p, const Point4* pk, float s, Index begin,
                  Index end, FramesOut out, bool stream) {
  frames_range_kernel(topo, p, pk, s, begin, end, out, stream);
}

namespace {

constexpr int kBlock = 64;  // faces per block: the block arrays stay in L1

// Corner data gathered per block: for corner k, rows 9k + (0..2) position, (3..5) vertex normal,
// (6..8) vertex tangent u. Output rows: 0 area, 1 + 4k + (0..3) the corner's record entries.
struct Block {
  alignas(64) float in[27][kBlock];
  alignas(64) float out[13][kBlock];
};

// SPEC 2.2, 2.4, 2.5 for face j of the block, everything in scaled units.
[[gnu::always_inline]] inline void face_math(Block& B, int j, float s) {
  const float(&in)[27][kBlock] = B.in;
  float p[3][3], nv[3][3], uv[3][3];
  for (int k = 0; k < 3; ++k)
    for (int d = 0; d < 3; ++d) {
      p[k][d] = in[9 * k + d][j];
      nv[k][d] = in[9 * k + 3 + d][j];
      uv[k][d] = in[9 * k + 6 + d][j];
    }
  float e[3][3];  // e_j opposite v_j: e0 = v2 - v1, e1 = v0 - v2, e2 = v1 - v0
  for (int d = 0; d < 3; ++d) {
    e[0][d] = (p[2][d] - p[1][d]) * s;
    e[1][d] = (p[0][d] - p[2][d]) * s;
    e[2][d] = (p[1][d] - p[0][d]) * s;
  }
  float cr[3] = {e[0][1] * e[1][2] - e[0][2] * e[1][1], e[0][2] * e[1][0] - e[0][0] * e[1][2],
                 e[0][0] * e[1][1] - e[0][1] * e[1][0]};
  float dbl2 = cr[0] * cr[0] + cr[1] * cr[1] + cr[2] * cr[2];
  // Degenerate (zero or tiny area relative to the mean edge, or overflowing) faces: compute on
  // an equilateral stand-in, so nothing below divides by zero, then zero the outputs.
  const Mask valid = greater_than_positive(dbl2, 1e-24f) & ~greater_than_positive(dbl2, 1e24f);
  const float ref[3][3] = {{1, 0, 0}, {-0.5f, 0.8660254f, 0}, {-0.5f, -0.8660254f, 0}};
  for (int a = 0; a < 3; ++a)
    for (int d = 0; d < 3; ++d) e[a][d] = sel(valid, e[a][d], ref[a][d]);
  cr[0] = sel(valid, cr[0], 0), cr[1] = sel(valid, cr[1], 0), cr[2] = sel(valid, cr[2], 0.75f);
  dbl2 = sel(valid, dbl2, 0.5625f);
  const float rd = rsqrt(dbl2);
  const float area = 0.5f * (dbl2 * rd);
  const float nf[3] = {cr[0] * rd, cr[1] * rd, cr[2] * rd};

  // Voronoi corner areas (SPEC 2.2).
  auto dot = [](const float* a, const float* b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; };
  const float l[3] = {dot(e[0], e[0]), dot(e[1], e[1]), dot(e[2], e[2])};
  const float beta[3] = {l[0] * (l[1] + l[2] - l[0]), l[1] * (l[2] + l[0] - l[1]),
                         l[2] * (l[0] + l[1] - l[2])};
  const float d01 = dot(e[0], e[1]), d12 = dot(e[1], e[2]), d02 = dot(e[0], e[2]);
  // Obtuse at v_j (beta_j <= 0): c_{j+1} = -A l_{j+2} / (4 e_j.e_{j+2}),
  // c_{j+2} = -A l_{j+1} / (4 e_j.e_{j+1}), c_j = A - the others. The two dot products used are
  // nonzero whenever the case is selected (the other two angles are acute).
  const float q01 = -0.25f * area / d01, q12 = -0.25f * area / d12, q02 = -0.25f * area / d02;
  float o0[3], o1[3], o2[3], ac[3];
  o0[1] = l[2] * q02, o0[2] = l[1] * q01, o0[0] = area - o0[1] - o0[2];
  o1[2] = l[0] * q01, o1[0] = l[2] * q12, o1[1] = area - o1[2] - o1[0];
  o2[0] = l[1] * q12, o2[1] = l[0] * q02, o2[2] = area - o2[0] - o2[1];
  const float hs = 0.5f * area / (beta[0] + beta[1] + beta[2]);
  ac[0] = hs * (beta[1] + beta[2]), ac[1] = hs * (beta[2] + beta[0]),
  ac[2] = hs * (beta[0] + beta[1]);
  const Mask m0 = non_positive(beta[0]);
  const Mask m1 = non_positive(beta[1]) & ~m0;
  const Mask m2 = non_positive(beta[2]) & ~m0 & ~m1;
  float cor[3];
  for (int k = 0; k < 3; ++k) cor[k] = sel(m0, o0[k], sel(m1, o1[k], sel(m2, o2[k], ac[k])));

  // Face frame (SPEC 2.4): t = e0 / |e0|, b = n x t (= normalise((e0 x e1) x t)).
  const float rl0 = rsqrt(l[0]);
  const float t[3] = {e[0][0] * rl0, e[0][1] * rl0, e[0][2] * rl0};
  const float b[3] = {nf[1] * t[2] - nf[2] * t[1], nf[2] * t[0] - nf[0] * t[2],
                      nf[0] * t[1] - nf[1] * t[0]};
  // Least squares II (u, v) ~ (dn.t, dn.b) over the edges; dn = N_prev(j) - N_next(j) is the
  // normal change along e_j (which runs from corner next(j) to corner prev(j)).
  float su2 = 0, suv = 0, sv2 = 0, r0 = 0, r1 = 0, r2 = 0;
  for (int a = 0; a < 3; ++a) {
    const int pv = (a + 2) % 3, nx = (a + 1) % 3;
    const float dn[3] = {nv[pv][0] - nv[nx][0], nv[pv][1] - nv[nx][1], nv[pv][2] - nv[nx][2]};
    const float u = dot(e[a], t), v = dot(e[a], b), du = dot(dn, t), dv = dot(dn, b);
    su2 += u * u, suv += u * v, sv2 += v * v;
    r0 += du * u, r1 += du * v + dv * u, r2 += dv * v;
  }
  // Normal equations [[a, g, 0], [g, a + c, g], [0, g, c]] (L, M, N) = r by cofactors;
  // det = (a + c)(a c - g^2) > 0 for a proper triangle. Nearly singular: II = 0 (SPEC 2.4).
  const float a = su2, g = suv, c = sv2, m = a + c;
  const float c00 = m * c - g * g, c01 = -g * c, c02 = g * g, c11 = a * c, c12 = -a * g,
              c22 = a * m - g * g;
  const float det = a * c00 + g * c01;
  const Mask solvable = greater_than_positive(det, 1e-6f * m * m * m);
  const float idet = 1.0f / sel(solvable, det, 1.0f);
  const float L = sel(solvable, idet * (c00 * r0 + c01 * r1 + c02 * r2), 0);
  const float M = sel(solvable, idet * (c01 * r0 + c11 * r1 + c12 * r2), 0);
  const float N = sel(solvable, idet * (c02 * r0 + c12 * r1 + c22 * r2), 0);

  // SPEC 2.5 per corner k: the rotation R taking nf onto N_k (about nf x N_k) maps the face axes
  // into N_k's tangent plane; the tensor in the vertex frame (u, w) is then
  // II(R^T u, R^T u) etc., and for x orthogonal to N_k, R^T x = x - (nf.x) / (1 + nf.N_k)
  // (nf + N_k) (Rodrigues' formula for that axis and angle). In face coordinates (t, b, nf):
  // (R^T u).t = u.t - (u.nf)(N.t) / (1 + N.nf), and likewise for b and for w = N x u, whose face
  // coordinates are the cross product of N's and u's (the frame is orthonormal, right-handed).
  // A corner whose normal opposes the face (1 + N.nf <= 1e-6: folded) adds a zero tensor.
  B.out[0][j] = sel(valid, area, 0);
  for (int k = 0; k < 3; ++k) {
    const float Nt = dot(nv[k], t), Nb = dot(nv[k], b), Nn = dot(nv[k], nf);
    const float ut = dot(uv[k], t), ub = dot(uv[k], b), un = dot(uv[k], nf);
    const float wt = Nb * un - Nn * ub, wb = Nn * ut - Nt * un, wn = Nt * ub - Nb * ut;
    const float den = 1.0f + Nn;
    const Mask rot = greater_than_positive(den, 1e-6f);
    const float id = 1.0f / sel(rot, den, 1.0f);
    const float p1 = ut - un * Nt * id, p2 = ub - un * Nb * id;
    const float q1 = wt - wn * Nt * id, q2 = wb - wn * Nb * id;
    const float tuu = L * p1 * p1 + 2.0f * M * p1 * p2 + N * p2 * p2;
    const float tuw = L * p1 * q1 + M * (p1 * q2 + p2 * q1) + N * p2 * q2;
    const float tww = L * q1 * q1 + 2.0f * M * q1 * q2 + N * q2 * q2;
    const float ck = sel(valid, cor[k], 0);
    const float wk = sel(rot, ck, 0);
    B.out[1 + 4 * k][j] = ck;
    B.out[2 + 4 * k][j] = wk * tuu;
    B.out[3 + 4 * k][j] = wk * tuw;
    B.out[4 + 4 * k][j] = wk * tww;
  }
}

}  // namespace

namespace {
// Cloned without a declaration of its own (see PSM_VECTOR_CLONES); faces_range calls it.
PSM_VECTOR_CLONES
void faces_range_kernel(const MeshView& topo, Frames fr, float s, Index begin, Index end,
                        FaceRecord* faces, bool stream) {
  const Index* tri = topo.triangles.data();
  Block B;
  const bool wide = wide_shuffles();
  for (Index f0 = begin; f0 < end; f0 += kBlock) {
    const int n = int(std::min<Index>(kBlock, end - f0));
    // The next block's corner frames are requested now: their lines arrive while this block
    // computes (the gather otherwise waits on each line in turn).
    const std::size_t pf0 = 3 * (std::size_t(f0) + kBlock);
    const std::size_t pf1 = 3 * std::min<std::size_t>(std::size_t(end), std::size_t(f0) + 2 * kBlock);
    for (std::size_t q = pf0; q < pf1; ++q) __builtin_prefetch(fr + tri[q]);
    int j0 = 0;
    if (wide)
      for (; j0 + 16 <= n; j0 += 16)
        for (int k = 0; k < 3; ++k) {
          V16 r[16];
          for (int j = 0; j < 16; ++j)
            std::memcpy(&r[j], fr + tri[3 * (std::size_t(f0) + j0 + j) + k], sizeof(V16));
          transpose16(r);
          for (int q = 0; q < 9; ++q) std::memcpy(&B.in[9 * k + q][j0], &r[q], sizeof(V16));
        }
    for (; j0 + 4 <= n; j0 += 4)  // 4 faces at a time: each corner's p, n, u by transposes
      for (int k = 0; k < 3; ++k) {
        const float* r[4];
        for (int j = 0; j < 4; ++j) r[j] = fr[tri[3 * (std::size_t(f0) + j0 + j) + k]].p;
        for (int h = 0; h < 2; ++h) {  // floats 0..3, then 4..7 of the records
          Quad a = load_quad(r[0] + 4 * h), b = load_quad(r[1] + 4 * h),
               c = load_quad(r[2] + 4 * h), d = load_quad(r[3] + 4 * h);
          transpose4(a, b, c, d);
          store_quad(&B.in[9 * k + 4 * h][j0], a, false);
          store_quad(&B.in[9 * k + 4 * h + 1][j0], b, false);
          store_quad(&B.in[9 * k + 4 * h + 2][j0], c, false);
          store_quad(&B.in[9 * k + 4 * h + 3][j0], d, false);
        }
        for (int j = 0; j < 4; ++j) B.in[9 * k + 8][j0 + j] = r[j][8];
      }
    for (int j = j0; j < n; ++j)  // gather (scalar loads through the index)
      for (int k = 0; k < 3; ++k) {
        const float* r = fr[tri[3 * (std::size_t(f0) + j) + k]].p;  // p, n, u: 9 floats
        for (int q = 0; q < 9; ++q) B.in[9 * k + q][j] = r[q];
      }
    for (int j = 0; j < n; ++j) face_math(B, j, s);  // vectorised
    // The records, by transposes: 16 at a time where the CPU has AVX-512F, else 4 at a time
    // (rows 0..12 of the output are the record's 13 floats, then zeros).
    int s0 = 0;
    if (wide)
      for (; s0 + 16 <= n; s0 += 16) {
        V16 r[16];
        for (int q = 0; q < 13; ++q) std::memcpy(&r[q], &B.out[q][s0], sizeof(V16));
        for (int q = 13; q < 16; ++q) r[q] = V16{};
        transpose16(r);
        for (int j = 0; j < 16; ++j) {
          const float* v = reinterpret_cast<const float*>(&r[j]);
          store_record(record_floats(faces + f0 + s0 + j), load_quad(v), load_quad(v + 4),
                       load_quad(v + 8), load_quad(v + 12), stream);
        }
      }
    for (; s0 + 4 <= n; s0 += 4) {
      Quad q[16];
      for (int r = 0; r < 13; ++r) q[r] = load_quad(&B.out[r][s0]);
      q[13] = q[14] = q[15] = zero_quad();
      for (int r = 0; r < 16; r += 4) transpose4(q[r], q[r + 1], q[r + 2], q[r + 3]);
      for (int j = 0; j < 4; ++j)  // record j: columns j of the four transposed quartets
        store_record(record_floats(faces + f0 + s0 + j), q[j], q[4 + j], q[8 + j], q[12 + j],
                     stream);
    }
    for (int j = s0; j < n; ++j) {  // the last records of the range, one by one
      alignas(16) float v[16] = {};
      for (int r = 0; r < 13; ++r) v[r] = B.out[r][j];
      store_record(record_floats(faces + f0 + j), load_quad(v), load_quad(v + 4), load_quad(v + 8),
                   load_quad(v + 12), stream);
    }
  }
  stream_fence(stream);
}
}  // namespace

void faces_range(const MeshView& topo, Frames fr, float s, Index begin, Index end,
                 FaceRecord* faces, bool stream) {
  faces_range_kernel(topo, fr, s, begin, end, faces, stream);
}

// In blocks, as the smoother's metric pass: a gather of the corner sums (a quad a corner) and the
// frames, the diagonalisation by block_curvature in a loop the compiler vectorises, then the flags
// and the stores. The same arithmetic as vertex_curvature, bit for bit (the plain per-vertex loop
// over it was the largest part of compute_curvature: 31% at 1M vertices).
namespace {
// Cloned without a declaration of its own (see PSM_VECTOR_CLONES); curvature_range calls it.
PSM_VECTOR_CLONES
void curvature_range_kernel(const MeshView& topo, Frames fr, const FaceRecord* faces, float s,
                            Index begin, Index end, const CurvatureOut& out) {
  const Index* vfo = topo.vf_offsets.data();
  const double inv_s2 = 1.0 / (double(s) * s);
  CurvatureBlock B;
  alignas(64) float n[3][kVertexBlock], e1[3][kVertexBlock], e2[3][kVertexBlock];
  alignas(64) float k1[kVertexBlock], k2[kVertexBlock], area[kVertexBlock];
  std::uint8_t flags[kVertexBlock];
  const std::size_t q_last = last_entry(vfo, begin, end);
  for (Index i0 = begin; i0 < end; i0 = next_block(i0, end, kVertexBlock)) {
    const int nb = int(std::min<Index>(kVertexBlock, end - i0));
    for (int j = 0; j < nb; ++j) {  // gather (scalar)
      const Index i = i0 + Index(j);
      if (vfo[i] == vfo[i + 1]) {  // isolated: a harmless stand-in lane
        B.P[j] = 1, B.ku[j] = B.kuv[j] = B.kv[j] = 0;
        for (int d = 0; d < 3; ++d) B.n[d][j] = B.u[d][j] = 0;
        continue;
      }
      gather_corners<false>(B, j, topo, fr, faces, i, q_last, nullptr);
    }
    for (int j = 0; j < nb; ++j) {  // vectorised
      float a[3], b[3], ka, kb;
      block_curvature(B, j, a, b, ka, kb);
      for (int d = 0; d < 3; ++d) e1[d][j] = a[d], e2[d][j] = b[d];
      k1[j] = ka * s, k2[j] = kb * s;
    }
    for (int j = 0; j < nb; ++j) {  // vertex_curvature's flags; unusable lanes zeroed
      const Index i = i0 + Index(j);
      const float P = B.P[j];
      std::uint8_t fl = 0;
      if (vfo[i] == vfo[i + 1]) fl = kCurvatureIsolated;
      else if (!(P > 0) || !std::isfinite(P) ||
               (B.n[0][j] == 0 && B.n[1][j] == 0 && B.n[2][j] == 0))
        fl = kCurvatureNoArea;
      else if (B.bad[j])
        fl = kCurvatureNonFinite;
      // Back to mesh units; a value that does not fit a float is reported as non-finite.
      double a = fl == kCurvatureIsolated ? 0.0 : double(P) * inv_s2;
      if (!(std::abs(a) <= 3.4e38)) fl = kCurvatureNonFinite, a = 0;
      area[j] = float(a);
      flags[j] = fl;
      const bool usable = fl == 0;
      for (int d = 0; d < 3; ++d) {
        n[d][j] = usable ? B.n[d][j] : 0.0f;
        e1[d][j] = usable ? e1[d][j] : 0.0f;
        e2[d][j] = usable ? e2[d][j] : 0.0f;
      }
      k1[j] = usable ? k1[j] : 0.0f, k2[j] = usable ? k2[j] : 0.0f;
    }
    Real* const dst[12] = {out.nx,  out.ny,  out.nz,  out.k1,  out.k2,  out.e1x,
                           out.e1y, out.e1z, out.e2x, out.e2y, out.e2z, out.point_area};
    const float* const src[12] = {n[0],  n[1],  n[2],  k1,    k2,    e1[0],
                                  e1[1], e1[2], e2[0], e2[1], e2[2], area};
    for (int r = 0; r < 12; ++r) std::memcpy(dst[r] + i0, src[r], sizeof(float) * nb);
    std::memcpy(out.flags + i0, flags, nb);
  }
}
}  // namespace

void curvature_range(const MeshView& topo, Frames fr, const FaceRecord* faces, float s, Index begin,
                     Index end, const CurvatureOut& out) {
  curvature_range_kernel(topo, fr, faces, s, begin, end, out);
}

}  // namespace psm::detail
