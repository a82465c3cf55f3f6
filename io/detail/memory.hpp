#pragma once
// Large arrays for the readers: outputs and temporaries placed so that their first touch costs
// few page faults. A fresh 4 kB page costs a fault on first touch; on the virtual machine this
// was measured on, about 10 us each, so for a 40 MB binary PLY the faults of its output arrays
// took longer than the parsing. Transparent huge pages (2 MB) take 512 times fewer.

#include <cstddef>
#include <vector>

namespace psm::io::detail {

/// Asks the kernel to back the whole 2 MB pages inside [p, p + bytes) with transparent huge
/// pages. A hint: a no-op for small ranges and where madvise(MADV_HUGEPAGE) does not exist.
void advise_huge_pages(void* p, std::size_t bytes);

/// v.resize(n) for a large output array: reserved, advised, then filled, so its first touch
/// (the fill) already lands on huge pages.
template <class T>
void resize_fresh(std::vector<T>& v, std::size_t n) {
  if (n > v.capacity()) {
    std::vector<T>().swap(v);
    v.reserve(n);
    advise_huge_pages(v.data(), n * sizeof(T));
  }
  v.resize(n);
}

/// v.reserve(n), advised the same way (arrays filled by push_back).
template <class T>
void reserve_fresh(std::vector<T>& v, std::size_t n) {
  if (n > v.capacity() && v.empty()) {
    std::vector<T>().swap(v);
    v.reserve(n);
    advise_huge_pages(v.data(), n * sizeof(T));
  }
}

/// Zero-filled memory for a reader's own large temporaries: 2 MB-aligned and huge-page-advised
/// when large (unlike std::vector's, the alignment here is ours to choose).
void* allocate_zeroed(std::size_t bytes);  ///< \throws std::bad_alloc
/// The same placement without the zero fill, for arrays written before they are read.
void* allocate_uninitialized(std::size_t bytes);  ///< \throws std::bad_alloc
void free_zeroed(void* p) noexcept;

/// n T (T trivial), zero-initialised from allocate_zeroed unless asked otherwise.
struct Uninitialized {};

template <class T>
class Scratch {
public:
  explicit Scratch(std::size_t n) : data_(static_cast<T*>(allocate_zeroed(n * sizeof(T)))) {}
  /// n T left uninitialised (every element is written before it is read).
  Scratch(std::size_t n, Uninitialized)
      : data_(static_cast<T*>(allocate_uninitialized(n * sizeof(T)))) {}
  ~Scratch() { free_zeroed(data_); }
  Scratch(const Scratch&) = delete;
  Scratch& operator=(const Scratch&) = delete;
  T* data() { return data_; }
  T& operator[](std::size_t i) { return data_[i]; }

private:
  T* data_;
};

}  // namespace psm::io::detail
