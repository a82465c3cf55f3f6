#pragma once
// Internal: the exact lower median of a sample of non-negative floats, selected in parallel
// (Variant::robust's lambda, psm.cpp). Not installed.

#include "engine/types.hpp"

namespace psm::detail {

/// The lower median of the values v[i] >= 0 (element (n - 1) / 2 of them in ascending order;
/// negative values and NaN are not part of the sample, -0 counts as 0); -1 if there are none.
/// Exact and independent of the chunking: for 65536 values or more (and `parallel`) a radix
/// selection over the bit patterns (non-negative floats order like their patterns as integers),
/// two 16-bit digits, each digit's histogram counted in parallel chunks and added (integer
/// counts); below that, or serially, std::nth_element over a copy. The same value as std::nth_element over
/// the sample, without its serial pass (perf of a robust step at 1M on 2 threads: 6% of the samples
/// in nth_element, with the other core idle meanwhile).
float lower_median_nonnegative(Span<const float> v, bool parallel);

}  // namespace psm::detail
