// Large allocations on transparent huge pages (see buffer.hpp for why).
#include "engine/buffer.hpp"

#include <sys/mman.h>

#include <cstdlib>

namespace psm::detail {
namespace {
constexpr std::size_t kHuge = std::size_t(2) << 20;  // 2 MiB: x86-64 huge page
}

void* allocate_large(std::size_t bytes) {
  if (bytes < kHuge) return ::operator new(bytes);
  const std::size_t rounded = (bytes + kHuge - 1) / kHuge * kHuge;
  void* p = std::aligned_alloc(kHuge, rounded);
  if (!p) throw std::bad_alloc();
  madvise(p, rounded, MADV_HUGEPAGE);  // a hint: failure only costs speed
  return p;
}

void deallocate_large(void* p, std::size_t bytes) noexcept {
  if (bytes < kHuge)
    ::operator delete(p);
  else
    std::free(p);
}

}  // namespace psm::detail
