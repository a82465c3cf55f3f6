#pragma once
// Internal: branch-free float helpers for the loops that the compiler is to vectorise.
//
// Under the default -ftrapping-math GCC does not if-convert a float comparison inside a loop, and
// under the default -fmath-errno it does not vectorise std::sqrt; both would leave the hot loops
// scalar. These helpers select with integer masks on the float bit patterns and replace sqrt by
// a Newton iteration. Each is an exact function of its inputs (only + - * and bit operations, and
// the engine is compiled with -ffp-contract=off), so a vector lane, a scalar remainder and the
// serial reference compute the same bits.

#include <bit>
#include <cstdint>

// The frames, face, curvature, metric, robust curvature, update and back-step passes, the normal
// filter and its fit are also compiled for AVX2 and for x86-64-v4 (AVX-512) and picked at load time
// (GCC/Clang function multiversioning on x86-64). Results do not depend on the clone: the loops use
// only IEEE-exact operations without contraction, whatever the vector width (checked: psm smooth of
// fandisk, bunny_small and igea gives the same bytes from the x86-64-v4 clone and from a build
// without clones). The vectorised helpers a cloned range function calls must be inlined into it
// ([[gnu::always_inline]]): an out-of-line helper is compiled once, for the default target, and
// every clone would call that one. Measured (callgrind, 100k-vertex torus): the face pass 718 ->
// 382 instructions per vertex, the update 457 -> 349; Google Benchmark CPU time of the face pass at
// 1M vertices 62 -> 42 ms. The x86-64-v4 clone, on the AVX-512 machine of docs/PERFORMANCE.md: a
// whole iteration at 1M vertices on 2 threads 92.2 -> 83.2 ms (median of 3, side by side), the face
// pass 31.2 -> 26.2. A cloned function has no other declaration: each public range function calls a
// cloned `*_kernel` in an anonymous namespace. Clang 14 compiles a function first declared without
// the attribute as a single version for the first target (AVX-512) with no dispatch, an illegal
// instruction on a CPU without AVX-512 (seen on an AVX2 machine in CI's sanitizer builds, which use
// Clang); GCC, given the attribute on a header declaration, emits a resolver in every including
// file that cannot link. tests/clones/check_clones.cmake checks the dispatchers. No clones under
// ThreadSanitizer: the dynamic loader calls the resolvers while it relocates, before the TSan
// runtime is initialised, and Clang instruments them (__tsan_func_entry: a segmentation fault at
// start-up). Every clone computes the same bits anyway.
#if defined(__SANITIZE_THREAD__)
#define PSM_NO_CLONES 1
#elif defined(__has_feature)
#if __has_feature(thread_sanitizer)
#define PSM_NO_CLONES 1
#endif
#endif
#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__)) && !defined(PSM_NO_CLONES)
#define PSM_VECTOR_CLONES __attribute__((target_clones("arch=x86-64-v4", "avx2", "default")))
#else
#define PSM_VECTOR_CLONES
#endif

namespace psm::detail {

using Mask = std::int32_t;  ///< all ones (true) or zero
/// Sixteen floats / int32s (GCC/Clang vector types: one AVX-512 register; narrower clones split
/// them), for the transposes and the update's lane sums.
using V16 = float __attribute__((vector_size(64)));
using I16 = std::int32_t __attribute__((vector_size(64)));

inline std::int32_t bits(float v) { return std::bit_cast<std::int32_t>(v); }
inline float sel(Mask m, float a, float b) {
  return std::bit_cast<float>((bits(a) & m) | (bits(b) & ~m));
}
/// v > 0 (for a number that is not NaN): a positive float's bit pattern is a positive integer.
inline Mask positive(float v) { return -Mask(bits(v) > 0); }
/// v <= 0, including -0 (not NaN).
inline Mask non_positive(float v) { return -Mask(bits(v) <= 0); }
/// a > b for any a (not NaN) and b > 0: positive floats order like their bit patterns, and a
/// negative a has a negative pattern.
inline Mask greater_than_positive(float a, float b) { return -Mask(bits(a) > bits(b)); }
/// NaN of either sign.
inline Mask is_nan(float v) { return -Mask((bits(v) & 0x7fffffff) > 0x7f800000); }
/// Finite (not NaN, not +-inf).
inline Mask finite_mask(float v) { return -Mask((bits(v) & 0x7f800000) != 0x7f800000); }
/// +0 or -0.
inline Mask is_zero(float v) { return -Mask((bits(v) & 0x7fffffff) == 0); }

/// 1 / sqrt(x) for x > 0 in the normal range: bit-level seed and three Newton steps (~1 ulp).
/// Scaling x by 4^k scales the result by exactly 2^-k.
inline float rsqrt(float x) {
  float y = std::bit_cast<float>(0x5f3759df - (bits(x) >> 1));
  const float hx = 0.5f * x;
  y = y * (1.5f - hx * y * y);
  y = y * (1.5f - hx * y * y);
  y = y * (1.5f - hx * y * y);
  return y;
}

/// exp(-q) for the transition kernel (eq. 13): 2^-n exp(-r), n = round(q / ln 2), |r| <= ln 2 / 2
/// (two-constant Cody-Waite reduction), exp(-r) by its degree-6 Taylor polynomial: relative error
/// about 2e-7. q >= 87 gives 0 (exp(-87) is near the smallest normal float); q <= 0 (a quadratic
/// form that is >= 0 up to rounding) gives 1; NaN stays NaN (the update then keeps the vertex).
inline float exp_neg(float q) {
  const Mask nan = is_nan(q);
  const Mask big = -Mask(bits(q) >= bits(87.0f));  // q >= 87 or +inf (NaN handled by `nan`)
  float x = sel(positive(q), q, 0.0f);
  x = sel(big, 0.0f, x);
  const std::int32_t n = std::int32_t(x * 1.44269504f + 0.5f);  // x >= 0: truncation rounds
  const float fn = float(n);
  const float y = fn * 0.693145752f - x + fn * 1.42860677e-6f;  // -r = n ln 2 - x
  float p = 1.0f / 720.0f;
  p = p * y + 1.0f / 120.0f;
  p = p * y + 1.0f / 24.0f;
  p = p * y + 1.0f / 6.0f;
  p = p * y + 0.5f;
  p = p * y + 1.0f;
  p = p * y + 1.0f;
  const float r = p * std::bit_cast<float>((127 - n) << 23);  // times 2^-n, n in [0, 126]
  return sel(nan, q, sel(big, 0.0f, r));
}

}  // namespace psm::detail
