// Large allocations on transparent huge pages (see buffer.hpp for why).
#include "engine/buffer.hpp"

#include <sys/mman.h>

#include <cstdint>
#include <cstdlib>

// Under AddressSanitizer or MemorySanitizer the blocks come from their allocator (aligned_alloc),
// which checks bounds and initialisation; mapped pages (zero-filled, untracked) would hide what
// they look for. -DPSM_BUFFER_MALLOC=1 asks for the same elsewhere (e.g. under Valgrind).
#if !defined(PSM_BUFFER_MALLOC)
#if defined(__SANITIZE_ADDRESS__)
#define PSM_BUFFER_MALLOC 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(memory_sanitizer)
#define PSM_BUFFER_MALLOC 1
#endif
#endif
#endif
#if defined(PSM_BUFFER_MALLOC) && !PSM_BUFFER_MALLOC
#undef PSM_BUFFER_MALLOC
#endif

namespace psm::detail {
namespace {
// The small blocks come from operator new: 16-byte alignment there is what Point4 arrays need.
static_assert(__STDCPP_DEFAULT_NEW_ALIGNMENT__ >= 16);
constexpr std::size_t kHuge = std::size_t(2) << 20;  // 2 MiB: x86-64 huge page

std::size_t rounded_size(std::size_t bytes) { return (bytes + kHuge - 1) / kHuge * kHuge; }
}  // namespace

// Mapped directly, not through malloc: glibc serves a block below its mmap threshold from the
// heap, and it raises the threshold (up to 32 MiB) whenever a mapped block is freed, so after
// the first frees most per-vertex arrays of a large mesh landed in the heap, whose freed middle
// is kept: `psm smooth` of a 1.2M-vertex scan peaked ~50 MB higher than its live arrays. A
// mapping goes back to the system when freed.
void* allocate_large(std::size_t bytes) {
  if (bytes < kHuge) return ::operator new(bytes);
  // Past the 128 TiB of a 4-level x86-64 user address space: refused as bad_alloc here, before
  // the rounding could wrap (a sanitizer's allocator may still abort on smaller sizes).
  if (bytes > (std::size_t(1) << 47)) throw std::bad_alloc();
  const std::size_t size = rounded_size(bytes);
#ifdef PSM_BUFFER_MALLOC
  void* p = std::aligned_alloc(kHuge, size);
  if (!p) throw std::bad_alloc();
#else
  // Over-map by one huge page and trim both ends: the block starts on a huge-page boundary.
  void* m = mmap(nullptr, size + kHuge, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
  if (m == MAP_FAILED) throw std::bad_alloc();
  const std::uintptr_t base = reinterpret_cast<std::uintptr_t>(m);
  const std::uintptr_t start = (base + kHuge - 1) / kHuge * kHuge;
  if (start > base) munmap(m, start - base);
  if (const std::size_t tail = base + size + kHuge - (start + size); tail > 0)
    munmap(reinterpret_cast<void*>(start + size), tail);
  void* p = reinterpret_cast<void*>(start);
#endif
  madvise(p, size, MADV_HUGEPAGE);  // a hint: failure only costs speed
  return p;
}

void deallocate_large(void* p, std::size_t bytes) noexcept {
  if (bytes < kHuge) {
    ::operator delete(p);
    return;
  }
#ifdef PSM_BUFFER_MALLOC
  std::free(p);
#else
  munmap(p, rounded_size(bytes));
#endif
}

}  // namespace psm::detail
