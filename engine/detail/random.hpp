#pragma once
// Counter-based random numbers (splitmix64 as a hash of a counter): the k-th 64-bit word of
// vertex i depends only on (seed, i, k), so parallel code draws the same numbers for any thread
// count. Used by the noise model (noise.cpp); the risk estimate's probe and the noise estimate's
// sample draw per cell of the position instead (point_cells.hpp, which falls back on point_word).
//
// Based on: splitmix64 (Steele, Lea and Flood, "Fast splittable pseudorandom number generators",
// OOPSLA 2014); Gaussians from Box and Muller (1958).

#include <bit>
#include <cmath>
#include <cstdint>
#include <numbers>

namespace psm::detail {

inline constexpr std::uint64_t kGamma = 0x9E3779B97F4A7C15ull;  // splitmix64 increment

inline std::uint64_t mix64(std::uint64_t z) {
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

/// Four independent 64-bit words for vertex i.
struct VertexRandom {
  std::uint64_t start;
  explicit VertexRandom(std::uint64_t seed) : start(mix64(seed + kGamma)) {}
  std::uint64_t word(std::uint64_t i, unsigned k) const {
    return mix64(start + (4 * i + k + 1) * kGamma);
  }
};

/// A 64-bit word for the point (x, y, z), a hash of its coordinates' bits (-0 read as +0): the same
/// point gets the same word whatever index it has.
inline std::uint64_t point_word(std::uint64_t seed, float x, float y, float z) {
  auto b = [](float v) { return std::uint64_t(std::bit_cast<std::uint32_t>(v + 0.0f)); };
  const std::uint64_t h = mix64(mix64(seed + kGamma) ^ (b(x) | b(y) << 32));
  return mix64(h ^ (b(z) + kGamma));
}

/// Uniform in (0, 1] (never 0: Box-Muller takes its log) and in [0, 1), 53 bits each.
inline double open_unit(std::uint64_t w) { return double((w >> 11) + 1) * 0x1p-53; }
inline double half_open_unit(std::uint64_t w) { return double(w >> 11) * 0x1p-53; }

/// Two independent N(0, 1) samples from two words (Box-Muller).
inline void gaussian_pair(std::uint64_t w0, std::uint64_t w1, double& g0, double& g1) {
  const double r = std::sqrt(-2.0 * std::log(open_unit(w0)));
  const double a = 2.0 * std::numbers::pi * half_open_unit(w1);
  g0 = r * std::cos(a);
  g1 = r * std::sin(a);
}

}  // namespace psm::detail
