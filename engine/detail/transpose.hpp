#pragma once
// Internal: 16 x 16 float transposes in GCC's generic vector types, for the gathers and scatters
// between the per-vertex / per-face 64-byte records and the SoA blocks the vectorised loops use.
// Four butterfly stages of two-input shuffles (stage t swaps bit t of the row index with bit t of
// the column index); the x86-64-v4 clone makes each shuffle one vpermt2ps. Pure data movement:
// a transposed gather yields the same floats as the scalar one. Must be inlined into the cloned
// range functions (see branchless.hpp).
//
// Measured (face pass at 1M vertices, medians of 5 alternating rounds): gathering the corner
// frames by transposes 46.5 -> 30.0 ms on 1 thread, writing the face records by transposes too
// 31.4 -> 28.7 ms.

#include "engine/detail/branchless.hpp"

#include <cstdint>

namespace psm::detail {

template <int T>
[[gnu::always_inline]] inline void butterfly(V16 (&r)[16]) {
  constexpr int m = 1 << T;
  // Row j (bit T clear) and row j | m in, the same rows out: column q of the first output is
  // column q of row j where q has bit T clear, else column q - m of row j | m; the second
  // output takes column q | m of row j, or column q of row j | m.
  constexpr auto lo = [](int q) { return (q & m) ? 16 + (q & ~m) : q; };
  constexpr auto hi = [](int q) { return (q & m) ? 16 + q : (q | m); };
  for (int j = 0; j < 16; ++j)
    if (!(j & m)) {
      const V16 a = r[j], b = r[j | m];
      // __builtin_shufflevector: GCC 12 and Clang both have it (GCC's __builtin_shuffle is not
      // in Clang).
      r[j] = __builtin_shufflevector(a, b, lo(0), lo(1), lo(2), lo(3), lo(4), lo(5), lo(6), lo(7),
                                     lo(8), lo(9), lo(10), lo(11), lo(12), lo(13), lo(14), lo(15));
      r[j | m] = __builtin_shufflevector(a, b, hi(0), hi(1), hi(2), hi(3), hi(4), hi(5), hi(6),
                                         hi(7), hi(8), hi(9), hi(10), hi(11), hi(12), hi(13),
                                         hi(14), hi(15));
    }
}

/// r[j][q] -> r[q][j].
[[gnu::always_inline]] inline void transpose16(V16 (&r)[16]) {
  butterfly<0>(r), butterfly<1>(r), butterfly<2>(r), butterfly<3>(r);
}

/// Whether the 16-wide transposed paths are taken: on CPUs with AVX-512F, whose clone turns each
/// shuffle into one instruction (narrower clones would split them into several; they take the
/// 4-wide SSE transposes of quad.hpp instead).
inline bool wide_shuffles() {
#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__)) && !defined(PSM_NO_CLONES)
  static const bool wide = __builtin_cpu_supports("avx512f");
  return wide;
#else
  return false;
#endif
}

}  // namespace psm::detail
