// Buffer (engine/buffer.hpp): the large-array type. Blocks of 2 MiB and more are mapped on
// huge-page boundaries and returned to the system when freed; smaller ones come from new.
#include "engine/buffer.hpp"

#include <gtest/gtest.h>

#include <cstdint>
#include <limits>
#include <new>
#include <stdexcept>

namespace {

TEST(Buffer, LargeBlocksStartOnAHugePageAndHoldWhatIsWritten) {
  for (const std::size_t n : {std::size_t(1000), std::size_t(3) << 20, (std::size_t(5) << 20) + 7}) {
    psm::Buffer<float> b(n);
    ASSERT_EQ(b.size(), n);
    if (n * sizeof(float) >= (std::size_t(2) << 20)) {
      EXPECT_EQ(reinterpret_cast<std::uintptr_t>(b.data()) % (std::uintptr_t(2) << 20), 0u) << n;
    }
    for (std::size_t i = 0; i < n; ++i) b[i] = float(i % 1000);
    double sum = 0;
    for (std::size_t i = 0; i < n; ++i) sum += b[i];
    double expect = 0;
    for (std::size_t i = 0; i < n; ++i) expect += double(i % 1000);
    EXPECT_EQ(sum, expect) << n;
    // Growing copies into a new block and frees the old one; the values follow.
    b.resize(2 * n);
    EXPECT_EQ(b[n - 1], float((n - 1) % 1000));
  }
}

// resize() leaves entries uninitialised (the point of Buffer); assign() still sets them, on
// both paths: a small block (operator new, after a dirty block of the same size was freed) and
// a mapped one.
TEST(Buffer, AssignStillValueInitialises) {
  for (const std::size_t n : {std::size_t(1) << 16, std::size_t(1) << 20}) {
    {
      psm::Buffer<int> dirty(n);
      for (int& v : dirty) v = -1;
    }
    psm::Buffer<int> b;
    b.assign(n, 7);
    for (const int v : b) ASSERT_EQ(v, 7) << n;
  }
}

// A byte count whose rounding up to whole huge pages would wrap around to a tiny block: refused
// (without the check the allocator would hand back 2 MiB for it).
TEST(Buffer, ASizeThatWouldWrapWhenRoundedIsRefused) {
  const std::size_t sizes[] = {std::numeric_limits<std::size_t>::max(),
                               std::numeric_limits<std::size_t>::max() - (std::size_t(1) << 20)};
  for (const std::size_t bytes : sizes)
    EXPECT_THROW(psm::detail::allocate_large(bytes), std::bad_alloc) << bytes;
}

TEST(Buffer, AnImpossibleSizeIsAnAllocationFailureNotACrash) {
  psm::Buffer<char> b;
  // Larger than any address space: refused by the mapping (or by the vector's own size check).
  const std::size_t huge = std::numeric_limits<std::size_t>::max() / 4;
  bool failed = false;
  try {
    b.resize(huge);
  } catch (const std::bad_alloc&) {
    failed = true;
  } catch (const std::length_error&) {
    failed = true;
  }
  EXPECT_TRUE(failed);
  EXPECT_TRUE(b.empty());
}

}  // namespace
