#pragma once
// Internal: quads of four floats in one SSE register (SSE2: every x86-64 target, so the cloned
// kernels use them in every clone), for moving data between 64-byte or 16-byte records and the
// SoA blocks the vectorised loops use: loads, 4 x 4 transposes, stores, and non-temporal stores.
// Intrinsics, not generic vectors: GCC turned generic-vector transposes between memory and
// memory back into scalar moves (measured on the face pass), and has no portable non-temporal
// store. Data movement, and IEEE adds and subtractions lane by lane: the same floats as the
// scalar loops.
//
// Non-temporal stores. A pass that writes a record array larger than the caches (the face
// records: 64 bytes a face, 155 MB at 1M vertices) pays for each line twice with ordinary
// stores: the line is first read from memory (read for ownership), then written back.
// Non-temporal stores write whole lines without the read. Only the caller knows whether the
// array outlives the caches, so the range functions take a flag; results do not depend on it.
// Without SSE2 (or with PSM_NO_SSE_QUADS) the quads are plain arrays and the stores ordinary.

#include <cstddef>
#include <cstring>
#include <utility>

#if (defined(__x86_64__) || defined(__SSE2__)) && !defined(PSM_NO_SSE_QUADS)
#include <immintrin.h>
#define PSM_QUAD_SSE 1
#endif

namespace psm::detail {

/// Records of at least this many bytes in all are written with non-temporal stores: beyond
/// the last-level cache of common CPUs (16-64 MiB), where the stores would miss anyway.
constexpr std::size_t kStreamBytes = std::size_t(64) << 20;

/// Whether passes writing `bytes` of records in all write them with non-temporal stores.
inline bool stream_records(std::size_t bytes) { return bytes >= kStreamBytes; }

#if PSM_QUAD_SSE
using Quad = __m128;
[[gnu::always_inline]] inline Quad load_quad(const float* p) { return _mm_loadu_ps(p); }
[[gnu::always_inline]] inline Quad zero_quad() { return _mm_setzero_ps(); }
[[gnu::always_inline]] inline Quad sub_quad(Quad a, Quad b) { return _mm_sub_ps(a, b); }
[[gnu::always_inline]] inline Quad add_quad(Quad a, Quad b) { return _mm_add_ps(a, b); }
/// Four rows of four floats in, the four columns out (r[j][q] -> r[q][j]).
[[gnu::always_inline]] inline void transpose4(Quad& a, Quad& b, Quad& c, Quad& d) {
  _MM_TRANSPOSE4_PS(a, b, c, d);
}
/// One 64-byte record at dst (16-byte aligned, as every allocation is) from four quads:
/// non-temporal if `stream`.
[[gnu::always_inline]] inline void store_record(float* dst, Quad a, Quad b, Quad c, Quad d,
                                                bool stream) {
  if (stream) {
    _mm_stream_ps(dst, a), _mm_stream_ps(dst + 4, b), _mm_stream_ps(dst + 8, c),
        _mm_stream_ps(dst + 12, d);
  } else {
    _mm_storeu_ps(dst, a), _mm_storeu_ps(dst + 4, b), _mm_storeu_ps(dst + 8, c),
        _mm_storeu_ps(dst + 12, d);
  }
}
/// Four floats at dst (16-byte aligned): non-temporal if `stream`.
[[gnu::always_inline]] inline void store_quad(float* dst, Quad a, bool stream) {
  if (stream) _mm_stream_ps(dst, a);
  else _mm_storeu_ps(dst, a);
}
/// After a range's non-temporal stores: orders them before whatever the thread does next (the
/// pass's join, after which other threads read the records).
inline void stream_fence(bool stream) {
  if (stream) _mm_sfence();
}
#else
struct Quad {
  float v[4];
};
inline Quad load_quad(const float* p) {
  Quad q;
  std::memcpy(q.v, p, sizeof q.v);
  return q;
}
inline Quad zero_quad() { return Quad{}; }
inline Quad add_quad(Quad a, Quad b) {
  for (int k = 0; k < 4; ++k) a.v[k] += b.v[k];
  return a;
}
inline Quad sub_quad(Quad a, Quad b) {
  for (int k = 0; k < 4; ++k) a.v[k] -= b.v[k];
  return a;
}
inline void transpose4(Quad& a, Quad& b, Quad& c, Quad& d) {
  Quad* r[4] = {&a, &b, &c, &d};
  for (int j = 0; j < 4; ++j)
    for (int q = j + 1; q < 4; ++q) std::swap(r[j]->v[q], r[q]->v[j]);
}
inline void store_record(float* dst, Quad a, Quad b, Quad c, Quad d, bool) {
  std::memcpy(dst, a.v, 16), std::memcpy(dst + 4, b.v, 16), std::memcpy(dst + 8, c.v, 16),
      std::memcpy(dst + 12, d.v, 16);
}
inline void store_quad(float* dst, Quad a, bool) { std::memcpy(dst, a.v, 16); }
inline void stream_fence(bool) {}
#endif

}  // namespace psm::detail
