#pragma once
// Internal: the kernels of the curvature estimate (SPEC section 2) and their range functions.
// Every function reads explicit inputs and writes only the slots of its own range, so the same
// function serves the serial reference (one call over [0, n)) and the parallel path (one call per
// TBB chunk), and a mesh partition can run it on its own vertices. Not installed.
//
// Three passes, after pack_range (the positions as (x, y, z, 1), for the frames' gather):
//   frames_range  (vertices) normal N (SPEC 2.1) and first tangent axis u (SPEC 2.3);
//   faces_range   (faces)    area, Voronoi corner areas (2.2), second fundamental form (2.4), and,
//                            for each corner, that form rotated into the corner vertex's frame and
//                            weighted by the corner area (2.5);
//   vertex pass   (vertices) sum over the incident corners in sorted vf order, divide by the point
//                            area, diagonalise (2.5, 2.6): vertex_curvature() per vertex, which
//                            curvature_range computes in blocks (gather_corners, block_curvature).
// The rotation is done per corner in the face pass (rather than per incident face in the vertex
// pass: the same arithmetic) because there it runs as a branch-free loop over a block of faces
// that the compiler vectorises; the vertex pass is left with a short gather.
//
// Units and precision. All kernel arithmetic is float. Lengths are multiplied by s, a power of two
// near 1 / (mean edge length) (length_scale()), so every quantity the kernels form (l^2, beta ~ l^4,
// Max weights 1 / l^4, fit matrices) is O(1) for any coordinate scale: float has ample range and
// precision there, and since scaling by a power of two is exact, smoothing a mesh scaled by 4^k
// gives exactly the scaled result. Fields stored here are in these scaled units; the public
// curvature fields are converted back (curvature_range).

#include "engine/curvature.hpp"
#include "engine/detail/branchless.hpp"
#include "engine/detail/quad.hpp"
#include "engine/mesh.hpp"
#include "engine/types.hpp"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <type_traits>

namespace psm::detail {

/// Positions packed (x, y, z, 1) (types.hpp, pack_range): one 16-byte load a neighbour for the
/// gathers of the frames and update passes, where the SoA arrays cost three scattered loads.
using psm::Point4;

/// Read-only SoA triple (positions or vectors), #V each.
struct Coords {
  const Real* x;
  const Real* y;
  const Real* z;
};

/// Output of frames_range for one vertex: its position, unit normal N and unit tangent u
/// (w = N x u). One 64-byte record per vertex, array of structures on purpose: the face pass
/// gathers three vertices per face, one cache line each (nine SoA arrays would be nine lines;
/// 4x slower on a mesh without vertex locality).
struct VertexFrame {
  float p[3];
  float n[3];
  float u[3];
  float pad[7];
};
static_assert(sizeof(VertexFrame) == 64, "VertexFrame must fill exactly one cache line");
using Frames = const VertexFrame*;
using FramesOut = VertexFrame*;

/// The power of two nearest to 1 / mean_edge (1 if mean_edge is not positive and finite).
float length_scale(double mean_edge);

/// One face's slot of the face pass: 16 floats, one 64-byte cache line. Array of structures on
/// purpose: the vertex pass gathers each vertex's incident corners through an index, so one line
/// per face beats 13 scattered streams. (Large Buffers start on a 2 MiB boundary, so the records
/// are line-aligned without alignas, which operator new would not honour for small arrays.)
struct FaceRecord {
  float area;          ///< |S|, scaled units (s^2 length^2); 0 for a degenerate face
  float corner[3][4];  ///< corner k: c_k (Voronoi corner area), then c_k II(u,u), c_k II(u,w),
                       ///< c_k II(w,w) in the frame (u, w) of vertex k (II in 1 / scaled length)
  float pad[3];
};
static_assert(sizeof(FaceRecord) == 64, "FaceRecord must fill exactly one cache line");
static_assert(offsetof(FaceRecord, area) == 0 && offsetof(FaceRecord, corner) == 4,
              "gather_corners addresses the records as floats");
/// Whether the frames and faces passes over nv vertices and nf faces write their records with
/// non-temporal stores (quad.hpp): the records of both together outgrow the caches.
inline bool stream_curvature_records(Index nv, Index nf) {
  return stream_records(std::size_t(nv) * sizeof(VertexFrame) +
                        std::size_t(nf) * sizeof(FaceRecord));
}
/// A record as its 16 floats: for the stores of whole records, and (const) the loads of
/// gather_corners.
inline float* record_floats(FaceRecord* r) { return reinterpret_cast<float*>(r); }
inline const float* record_floats(const FaceRecord* r) {
  return reinterpret_cast<const float*>(r);
}
inline float* record_floats(VertexFrame* r) { return reinterpret_cast<float*>(r); }

/// Positions [begin, end) of p into out[begin, end), w = 1: the layout the gathers of the frames
/// and update passes read (one 16-byte load a neighbour). `stream`: non-temporal stores.
void pack_range(const Coords& p, Index begin, Index end, Point4* out, bool stream);

/// SPEC 2.1 and 2.3 for vertices [begin, end): the Max (1999) normal gathered over the incident
/// corners in sorted vf order (the corner weight n / (|a|^2 |c|^2) only needs the corner's own two
/// edges, so each vertex forms it from the positions: no face storage, no scatter), then
/// u = normalise(g x N) with g the first edge from the vertex, in sorted order, that is not
/// parallel to N. n = u = 0 where the normal sum vanishes or is not finite.
/// pk: the positions p packed (pack_range), read for the neighbours (every vertex of the stars).
/// `stream`: non-temporal stores, as faces_range.
void frames_range(const MeshView& topo, const Coords& p, const Point4* pk, float s, Index begin,
                  Index end, FramesOut out, bool stream);

/// Face pass over faces [begin, end) into faces[begin, end). Needs the frames of all corners.
/// `stream`: write the records with non-temporal stores (quad.hpp), for an array beyond the
/// caches; the records are the same either way.
void faces_range(const MeshView& topo, Frames fr, float s, Index begin, Index end,
                 FaceRecord* faces, bool stream);

/// Vertex pass result for one vertex, scaled units (kept in registers).
struct VertexCurvature {
  float n[3] = {0, 0, 0}, e1[3] = {0, 0, 0}, e2[3] = {0, 0, 0};
  float k1 = 0, k2 = 0;  ///< 1 / scaled length, k1 >= k2
  float area = 0;        ///< point area P_i (scaled length^2)
  std::uint8_t flags = 0;
};

inline bool finite3(const float a[3]) {
  return std::isfinite(a[0]) && std::isfinite(a[1]) && std::isfinite(a[2]);
}

/// SPEC 2.5, 2.6 for vertex i: sum of the incident corners' weighted tensors in sorted vf order,
/// divided by the point area P_i = sum of the corner areas, then diagonalised. The plain
/// per-vertex definition: the passes compute it in blocks (block_curvature), bit for bit
/// (tests/curvature_test.cpp checks curvature_range against it). `on_corner(q, rec)`
/// is called for each incident corner (vf position q, its face record) so that a caller can
/// gather more per face in the same loop (the smoother's area weights).
template <class OnCorner>
inline VertexCurvature vertex_curvature(const MeshView& topo, Frames fr,
                                        const FaceRecord* faces, Index i, OnCorner&& on_corner) {
  VertexCurvature out;
  const Index q0 = topo.vf_offsets[i], q1 = topo.vf_offsets[i + 1];
  if (q0 == q1) {
    out.flags = kCurvatureIsolated;
    return out;
  }
  // Sums in float: a handful of positive-weighted terms of the same order.
  float P = 0, ku = 0, kuv = 0, kv = 0;
  for (Index q = q0; q < q1; ++q) {
    const Index c = topo.vf[q], f = c / 3;
    const FaceRecord& r = faces[f];
    const float* t = r.corner[c - 3 * f];
    P += t[0];
    ku += t[1];
    kuv += t[2];
    kv += t[3];
    on_corner(q, r);
  }
  out.area = P;
  const float* n = fr[i].n;
  const float* u = fr[i].u;
  if (!(P > 0) || !std::isfinite(P) || (n[0] == 0 && n[1] == 0 && n[2] == 0)) {
    out.flags = kCurvatureNoArea;
    return out;
  }
  const float invP = 1.0f / P;
  ku *= invP, kuv *= invP, kv *= invP;
  const float w[3] = {n[1] * u[2] - n[2] * u[1], n[2] * u[0] - n[0] * u[2],
                      n[0] * u[1] - n[1] * u[0]};
  // Diagonalise [[ku, kuv], [kuv, kv]] without trigonometry: eigenvalues mid +- rad; the
  // eigenvector of mid + rad is (h + rad, kuv) or (kuv, rad - h), whichever avoids cancellation.
  const float h = 0.5f * (ku - kv), mid = 0.5f * (ku + kv), rad = std::sqrt(h * h + kuv * kuv);
  float cu = 1, cw = 0;
  if (rad > 0) {
    if (h >= 0) cu = h + rad, cw = kuv;
    else cu = kuv, cw = rad - h;
    const float l = 1.0f / std::sqrt(cu * cu + cw * cw);
    cu *= l, cw *= l;
  }
  float e1[3] = {cu * u[0] + cw * w[0], cu * u[1] + cw * w[1], cu * u[2] + cw * w[2]};
  const float l1 = 1.0f / std::sqrt(e1[0] * e1[0] + e1[1] * e1[1] + e1[2] * e1[2]);
  for (float& v : e1) v *= l1;  // (e1, e2, N) orthonormal to rounding (SPEC 1.1)
  for (int d = 0; d < 3; ++d) out.n[d] = n[d], out.e1[d] = e1[d];
  out.e2[0] = n[1] * e1[2] - n[2] * e1[1];
  out.e2[1] = n[2] * e1[0] - n[0] * e1[2];
  out.e2[2] = n[0] * e1[1] - n[1] * e1[0];
  out.k1 = mid + rad;
  out.k2 = mid - rad;
  if (!(std::isfinite(out.k1) && std::isfinite(out.k2) && finite3(out.e1) && finite3(out.e2))) {
    const float a = out.area;
    out = VertexCurvature{};
    out.area = a;
    out.flags = kCurvatureNonFinite;
  }
  return out;
}

/// The start of the block after the one at i of [.., end), blocks of k: i + k, or end for the
/// last block (so a loop over blocks cannot wrap past 2^32 near the index limit).
inline Index next_block(Index i, Index end, Index k) { return end - i > k ? i + k : end; }

/// A block of vertices whose curvature is diagonalised by one branch-free loop that the compiler
/// vectorises (curvature_range, and the smoother's metric_range and robust_curvature_range): the
/// gathered corner sums and frame in, the unusable mask out.
constexpr int kVertexBlock = 64;
struct CurvatureBlock {
  alignas(64) float P[kVertexBlock], ku[kVertexBlock], kuv[kVertexBlock], kv[kVertexBlock];
  alignas(64) float n[3][kVertexBlock], u[3][kVertexBlock];
  alignas(64) Mask bad[kVertexBlock];  ///< curvature unusable (vertex_curvature's flags != 0)
};

/// SPEC 2.5, 2.6 for block vertex j, as vertex_curvature() operation for operation (branches
/// become selects of values computed with the same operations, comparisons are on bit patterns:
/// branchless.hpp), so e1, e2, k1, k2 are bitwise those of vertex_curvature for every value that
/// can be used (a NaN makes the vertex unusable). Sets B.bad[j].
[[gnu::always_inline]] inline void block_curvature(CurvatureBlock& B, int j, float (&e1)[3],
                                                   float (&e2)[3], float& k1, float& k2) {
  const float P = B.P[j];
  const float n[3] = {B.n[0][j], B.n[1][j], B.n[2][j]};
  const float u[3] = {B.u[0][j], B.u[1][j], B.u[2][j]};
  const Mask no_area = ~(positive(P) & finite_mask(P)) |
                       -Mask(((bits(n[0]) | bits(n[1]) | bits(n[2])) & 0x7fffffff) == 0);
  const float invP = 1.0f / P;
  const float ku = B.ku[j] * invP, kuv = B.kuv[j] * invP, kv = B.kv[j] * invP;
  const float w[3] = {n[1] * u[2] - n[2] * u[1], n[2] * u[0] - n[0] * u[2],
                      n[0] * u[1] - n[1] * u[0]};
  const float h = 0.5f * (ku - kv), mid = 0.5f * (ku + kv), rad = std::sqrt(h * h + kuv * kuv);
  const Mask hpos = -Mask(bits(h) >= 0) | -Mask(bits(h) == INT32_MIN);  // h >= 0, -0 included
  const float cu0 = sel(hpos, h + rad, kuv), cw0 = sel(hpos, kuv, rad - h);
  const float l = 1.0f / std::sqrt(cu0 * cu0 + cw0 * cw0);
  const Mask rpos = positive(rad);
  const float cu = sel(rpos, cu0 * l, 1.0f), cw = sel(rpos, cw0 * l, 0.0f);
  for (int d = 0; d < 3; ++d) e1[d] = cu * u[d] + cw * w[d];
  const float l1 = 1.0f / std::sqrt(e1[0] * e1[0] + e1[1] * e1[1] + e1[2] * e1[2]);
  for (float& v : e1) v *= l1;
  e2[0] = n[1] * e1[2] - n[2] * e1[1];
  e2[1] = n[2] * e1[0] - n[0] * e1[2];
  e2[2] = n[0] * e1[1] - n[1] * e1[0];
  k1 = mid + rad, k2 = mid - rad;
  const Mask finite = finite_mask(k1) & finite_mask(k2) & finite_mask(e1[0]) &
                      finite_mask(e1[1]) & finite_mask(e1[2]) & finite_mask(e2[0]) &
                      finite_mask(e2[1]) & finite_mask(e2[2]);
  B.bad[j] = no_area | ~finite;
}

/// Software prefetch distance, in CSR entries, of the kernels' gathers through an index: the
/// entry kPrefetchAhead ahead of the one gathered is requested at each entry (on a poorly
/// ordered mesh a gather otherwise waits on every load in turn; measured: 3.6x on a shuffled
/// mesh for the metric pass). Corners for the face records (gather_corners) and the frames pass's
/// neighbours, ring slots for the update's and the back step's neighbours.
constexpr Index kPrefetchAhead = 640;
/// The last entry of the CSR entries [off[begin], off[end]) of a range, which bounds its
/// prefetches (off[begin] if there are none: then no prefetch runs, each being at an entry).
inline std::size_t last_entry(const Index* off, Index begin, Index end) {
  return off[end] > off[begin] ? std::size_t(off[end]) - 1 : std::size_t(off[begin]);
}
/// Runs body(clamp) for a gather of entries before e of a range whose last entry is `last`:
/// clamp is std::false_type when e + kPrefetchAhead <= last (every entry requested, at most
/// e - 1 + kPrefetchAhead, is then within the range: nearly always), else std::true_type;
/// prefetch_entry(k, last, clamp) gives the entry to request at entry k. So the clamp (a compare
/// and a move per entry) runs only in a range's last stars or rings.
template <class Body>
[[gnu::always_inline]] inline void with_prefetch_clamp(std::size_t e, std::size_t last,
                                                       Body&& body) {
  if (e + kPrefetchAhead <= last)
    body(std::false_type{});
  else
    body(std::true_type{});
}
template <class Clamp>
[[gnu::always_inline]] inline std::size_t prefetch_entry(std::size_t k, std::size_t last, Clamp) {
  if constexpr (Clamp::value) return std::min(k + kPrefetchAhead, last);
  return k + kPrefetchAhead;
}

/// Gathers vertex i into block lane j: the tensor sums of vertex_curvature over its incident
/// corners in sorted vf order and its frame; with Alpha (the smoother's metric_range and
/// robust_curvature_range) also eq. (10): alpha_i = sum of the incident faces' |S| / 3
/// (returned), alpha_j (slot of j in i's ring) = sum of |S| / 3 over the faces containing i and
/// j, added into i's own slots (each face reaches its two other corners). Float: a few positive
/// terms. Each corner prefetches a record kPrefetchAhead corners ahead, up to q_last (the
/// range's last corner, last_entry).
template <bool Alpha>
[[gnu::always_inline]] inline float gather_corners(CurvatureBlock& B, int j, const MeshView& topo,
                                                   Frames fr, const FaceRecord* faces, Index i,
                                                   std::size_t q_last, Real* alpha) {
  const Index* vfo = topo.vf_offsets.data();
  const Index* vf = topo.vf.data();
  const Index* vfs = topo.vf_slots.data();
  float ai = 0;
  Quad sum = zero_quad();  // P, ku, kuv, kv: four sums in one register, each in vf order
  // The records as floats: corner k of face f is floats 16 f + 1 + 4 k, i.e. 4 (f + cn) + 1 for
  // its corner number cn = 3 f + k (no multiply back from f).
  const float* rf = record_floats(faces);
  const Index q0 = vfo[i], q1 = vfo[i + 1];
  with_prefetch_clamp(q1, q_last, [&](auto clamp) __attribute__((always_inline)) {
    for (Index q = q0; q < q1; ++q) {
      __builtin_prefetch(faces + vf[prefetch_entry(q, q_last, clamp)] / 3);
      const Index cn = vf[q], f = cn / 3;
      sum = add_quad(sum, load_quad(rf + 4 * (std::size_t(f) + cn) + 1));
      if constexpr (Alpha) {
        const float a3 = rf[16 * std::size_t(f)] * (1.0f / 3.0f);  // FaceRecord::area
        ai += a3;
        alpha[vfs[2 * std::size_t(q)]] += a3;
        alpha[vfs[2 * std::size_t(q) + 1]] += a3;
      }
    }
  });
  alignas(16) float t[4];
  store_quad(t, sum, false);
  B.P[j] = t[0], B.ku[j] = t[1], B.kuv[j] = t[2], B.kv[j] = t[3];
  for (int d = 0; d < 3; ++d) B.n[d][j] = fr[i].n[d], B.u[d][j] = fr[i].u[d];
  return ai;
}

/// Writable SoA view of CurvatureFields.
struct CurvatureOut {
  Real *nx, *ny, *nz, *k1, *k2, *e1x, *e1y, *e1z, *e2x, *e2y, *e2z, *point_area;
  std::uint8_t* flags;
};

/// Vertex pass over vertices [begin, end) into the public fields, converted from scaled units
/// (k = k_s s, P = P_s / s^2).
void curvature_range(const MeshView& topo, Frames fr, const FaceRecord* faces, float s,
                     Index begin, Index end, const CurvatureOut& out);

/// Serial reference of compute_curvature (one call of each range function over the whole range,
/// no TBB): the oracle of the determinism tests. Defined in curvature.cpp.
void compute_curvature_reference(const MeshView& topo, Span<const Real> x, Span<const Real> y,
                                 Span<const Real> z, CurvatureFields& out);

}  // namespace psm::detail
