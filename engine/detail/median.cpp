// Exact parallel lower median by radix selection (median.hpp).
#include "engine/detail/median.hpp"

#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <bit>
#include <cstdint>
#include <vector>

namespace psm::detail {

namespace {

constexpr std::uint32_t kBins = 1u << 16;
constexpr std::size_t kSmall = std::size_t(1) << 16;  // below: nth_element

// Histogram of digit(u) over the sample values u (bit patterns of v >= 0, -0 as 0) with
// keep(u): fixed per-thread histograms added in any order (integer sums are exact).
template <class Keep, class Digit>
std::vector<std::uint64_t> histogram(Span<const float> v, Keep keep, Digit digit) {
  std::vector<std::uint64_t> total(kBins, 0);
  auto count = [&](std::size_t b, std::size_t e, std::vector<std::uint64_t>& h) {
    for (std::size_t i = b; i < e; ++i) {
      if (!(v[i] >= 0)) continue;  // not sampled (negative or NaN)
      const std::uint32_t u = std::bit_cast<std::uint32_t>(v[i]) & 0x7fffffffu;
      if (keep(u)) ++h[digit(u)];
    }
  };
  tbb::enumerable_thread_specific<std::vector<std::uint64_t>> local(
      [] { return std::vector<std::uint64_t>(kBins, 0); });
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, v.size(), std::size_t(1) << 15),
                    [&](const tbb::blocked_range<std::size_t>& r) {
                      count(r.begin(), r.end(), local.local());
                    });
  for (const auto& h : local)
    for (std::uint32_t k = 0; k < kBins; ++k) total[k] += h[k];
  return total;
}

// The bin holding the element of rank `rank` (0-based), and the rank within that bin.
std::uint32_t find_bin(const std::vector<std::uint64_t>& h, std::uint64_t& rank) {
  for (std::uint32_t k = 0; k < kBins; ++k) {
    if (rank < h[k]) return k;
    rank -= h[k];
  }
  return kBins - 1;  // not reached: rank < the sample size
}

}  // namespace

float lower_median_nonnegative(Span<const float> v, bool parallel) {
  // A small sample (or the serial reference): std::nth_element over a copy, without the two
  // 64K-bin histograms per thread (measured: the fuzzer's small meshes ran 8x fewer smooths a
  // second with them). The same value either way.
  if (!parallel || v.size() < kSmall) {
    std::vector<float> sample;
    for (const float x : v)
      if (x >= 0) sample.push_back(x == 0 ? 0.0f : x);  // -0 as 0, as the radix path
    if (sample.empty()) return -1.0f;
    const auto mid = sample.begin() + std::ptrdiff_t((sample.size() - 1) / 2);
    std::nth_element(sample.begin(), mid, sample.end());
    return *mid;
  }
  const auto hi = histogram(v, [](std::uint32_t) { return true; },
                            [](std::uint32_t u) { return u >> 16; });
  std::uint64_t n = 0;
  for (const std::uint64_t c : hi) n += c;
  if (n == 0) return -1.0f;
  std::uint64_t rank = (n - 1) / 2;
  const std::uint32_t top = find_bin(hi, rank);
  const auto lo = histogram(v, [top](std::uint32_t u) { return (u >> 16) == top; },
                            [](std::uint32_t u) { return u & 0xffffu; });
  const std::uint32_t low = find_bin(lo, rank);
  return std::bit_cast<float>((top << 16) | low);
}

}  // namespace psm::detail
