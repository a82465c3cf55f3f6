#pragma once
// Basic types shared by every psm module: the scalar and index types, spans, and the two
// exception types thrown at the library's entry points.

#include <cstdint>
#include <span>
#include <stdexcept>
#include <string>

namespace psm {

/// Storage type of vertex positions. float32, because scans are float32 (PLY `property float`)
/// and the smoother is memory-bound: float halves the bytes each iteration moves and keeps the
/// input's precision exactly. Kernels accumulate in double where it matters (see each .cpp).
using Real = float;

/// Vertex, face and CSR-entry index. 32 bits: 4G vertices per partition is far beyond one machine,
/// and halving index bytes speeds every gather. Sizes above that are rejected at build time.
using Index = std::uint32_t;

template <class T>
using Span = std::span<T>;

/// A position padded to 16 bytes (one vector load): the layout the smoother's kernels gather
/// neighbours in (their packed copies of the positions, x, y, z, w = 1). Not a storage format of
/// meshes, which keep SoA positions.
struct alignas(16) Point4 {
  float x, y, z, w;
};
static_assert(sizeof(Point4) == 16, "Point4 must stay 16 bytes");

/// Thrown when a caller passes an invalid mesh or parameter (names the argument and the value).
class InvalidInput : public std::invalid_argument {
public:
  using std::invalid_argument::invalid_argument;
};

/// Thrown by readers and writers: names the file, the line or byte offset, and what was expected.
class IoError : public std::runtime_error {
public:
  using std::runtime_error::runtime_error;
};

/// Thrown by long-running operations when the caller's cancellation callback asked to stop.
class Cancelled : public std::runtime_error {
public:
  Cancelled() : std::runtime_error("cancelled") {}
};

}  // namespace psm
