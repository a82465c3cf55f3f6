#pragma once
// Buffer<T>: the array type of every large per-vertex / per-face / per-CSR-entry array in psm.
// A std::vector with an allocator that
//  - default-initialises on resize(n) (no zero fill: every such array is fully written by a
//    parallel pass anyway, and the fill was a quarter of the CSR build time), and
//  - backs allocations of 2 MiB and more with transparent huge pages (madvise), which cuts the
//    page faults of a first touch ~500x: on this class of VM they were another third of the build;
//    they are mapped directly (buffer.cpp: freed, they go back to the system, not to a heap).
// Values are still value-initialised by assign(n, v), insert, and vector(n, v).

#include <cstddef>
#include <new>
#include <utility>
#include <vector>

namespace psm {

namespace detail {
void* allocate_large(std::size_t bytes);              // huge-page aligned when large
void deallocate_large(void* p, std::size_t bytes) noexcept;
}  // namespace detail

template <class T>
struct BufferAllocator {
  using value_type = T;
  BufferAllocator() noexcept = default;
  template <class U>
  BufferAllocator(const BufferAllocator<U>&) noexcept {}

  T* allocate(std::size_t n) { return static_cast<T*>(detail::allocate_large(n * sizeof(T))); }
  void deallocate(T* p, std::size_t n) noexcept { detail::deallocate_large(p, n * sizeof(T)); }

  template <class U, class... Args>
  void construct(U* p, Args&&... args) {
    if constexpr (sizeof...(Args) == 0)
      ::new (static_cast<void*>(p)) U;  // default-init: no zero fill for trivial types
    else
      ::new (static_cast<void*>(p)) U(std::forward<Args>(args)...);
  }
  template <class U>
  bool operator==(const BufferAllocator<U>&) const noexcept { return true; }
};

template <class T>
using Buffer = std::vector<T, BufferAllocator<T>>;

}  // namespace psm
