// Huge-page placement of large reader arrays (see detail/memory.hpp for why).
#include "io/detail/memory.hpp"

#include <sys/mman.h>

#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <new>

namespace psm::io::detail {

void advise_huge_pages(void* p, std::size_t bytes) {
#ifdef MADV_HUGEPAGE
  constexpr std::uintptr_t huge = std::uintptr_t(1) << 21;
  if (bytes < 2 * huge) return;
  // Whole 2 MB pages inside the range only: the advice applies to the mapping it covers.
  const auto b = (reinterpret_cast<std::uintptr_t>(p) + huge - 1) & ~(huge - 1);
  const auto e = (reinterpret_cast<std::uintptr_t>(p) + bytes) & ~(huge - 1);
  if (e > b) (void)::madvise(reinterpret_cast<void*>(b), e - b, MADV_HUGEPAGE);
#else
  (void)p;
  (void)bytes;
#endif
}

void* allocate_uninitialized(std::size_t bytes) {
  constexpr std::size_t huge = std::size_t(1) << 21;
  if (bytes < 2 * huge) {
    void* p = std::malloc(bytes ? bytes : 1);
    if (!p) throw std::bad_alloc();
    return p;
  }
  const std::size_t rounded = (bytes + huge - 1) / huge * huge;
  void* p = std::aligned_alloc(huge, rounded);
  if (!p) throw std::bad_alloc();
  advise_huge_pages(p, rounded);
  return p;
}

void* allocate_zeroed(std::size_t bytes) {
  void* p = allocate_uninitialized(bytes);
  std::memset(p, 0, bytes);
  return p;
}

void free_zeroed(void* p) noexcept { std::free(p); }

}  // namespace psm::io::detail
