#pragma once
// Helpers shared by the io tests: bytes from text and back, building binary files by hand, and
// the invariants every successfully read mesh must satisfy.

#include "io/mesh_io.hpp"
#include "shapes.hpp"

#include <gtest/gtest.h>

#include <bit>
#include <cmath>
#include <cstring>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

namespace psm::test {

inline std::vector<std::byte> bytes_of(const std::string& s) {
  const auto* b = reinterpret_cast<const std::byte*>(s.data());
  return {b, b + s.size()};
}
inline std::string text_of(const std::vector<std::byte>& b) {
  return {reinterpret_cast<const char*>(b.data()), b.size()};
}

inline std::string slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}
inline void spit(const std::string& path, const std::string& content) {
  std::ofstream out(path, std::ios::binary);
  out << content;
}

/// Appends values in little- or big-endian byte order (hand-made binary PLY and STL).
class ByteWriter {
public:
  explicit ByteWriter(bool big_endian = false) : big_(big_endian) {}
  ByteWriter& text(const std::string& s) {
    out_ += s;
    return *this;
  }
  template <class T>
  ByteWriter& put(T v) {
    unsigned char b[sizeof(T)];
    std::memcpy(b, &v, sizeof(T));
    const bool swap = big_ == (std::endian::native == std::endian::little);
    for (std::size_t i = 0; i < sizeof(T); ++i) out_ += char(b[swap ? sizeof(T) - 1 - i : i]);
    return *this;
  }
  const std::string& str() const { return out_; }

private:
  bool big_;
  std::string out_;
};

/// The contract of every reader: consistent sizes, indices in range, three distinct indices per
/// face, finite positions but at the listed nonfinite_vertices (ascending), which no face uses
/// (build_mesh accepts it once they have stand-ins), attribute sizes matching #V.
inline ::testing::AssertionResult valid_mesh(const io::MeshData& m) {
  const std::size_t nv = m.x.size();
  if (m.y.size() != nv || m.z.size() != nv)
    return ::testing::AssertionFailure() << "x, y, z sizes differ";
  if (m.triangles.size() % 3)
    return ::testing::AssertionFailure() << "triangles not a multiple of 3";
  std::vector<bool> listed(nv, false);
  for (std::size_t k = 0; k < m.nonfinite_vertices.size(); ++k) {
    const Index v = m.nonfinite_vertices[k];
    if (v >= nv || (k > 0 && m.nonfinite_vertices[k - 1] >= v))
      return ::testing::AssertionFailure() << "nonfinite_vertices out of range or order";
    listed[v] = true;
  }
  for (std::size_t i = 0; i < nv; ++i)
    if (listed[i] == (std::isfinite(m.x[i]) && std::isfinite(m.y[i]) && std::isfinite(m.z[i])))
      return ::testing::AssertionFailure()
             << "vertex " << i << (listed[i] ? " listed as non-finite" : " not finite");
  for (std::size_t f = 0; f < m.triangles.size() / 3; ++f) {
    const Index a = m.triangles[3 * f], b = m.triangles[3 * f + 1], c = m.triangles[3 * f + 2];
    if (a >= nv || b >= nv || c >= nv)
      return ::testing::AssertionFailure() << "face " << f << " index out of range";
    if (a == b || b == c || a == c)
      return ::testing::AssertionFailure() << "face " << f << " repeats an index";
    if (listed[a] || listed[b] || listed[c])
      return ::testing::AssertionFailure() << "face " << f << " uses a non-finite vertex";
  }
  for (const auto& a : m.vertex_attributes)
    if (a.data.size() != nv * io::scalar_size(a.type))
      return ::testing::AssertionFailure() << "attribute " << a.name << " has the wrong size";
  return ::testing::AssertionSuccess();
}

/// Positions equal bit for bit (so -0.0 and 0.0 differ, and NaN payloads would count).
inline bool same_bits(const std::vector<Real>& a, const std::vector<Real>& b) {
  return a.size() == b.size() &&
         (a.empty() || std::memcmp(a.data(), b.data(), a.size() * sizeof(Real)) == 0);
}

inline io::MeshData to_mesh_data(const shapes::Soup& s) {
  io::MeshData m;
  m.x = s.x;
  m.y = s.y;
  m.z = s.z;
  m.triangles = s.tri;
  return m;
}

/// Runs f and returns the IoError message (empty, plus a test failure, if none was thrown).
template <class F>
std::string io_error_of(F&& f) {
  try {
    f();
  } catch (const IoError& e) {
    return e.what();
  }
  ADD_FAILURE() << "expected an IoError";
  return {};
}

}  // namespace psm::test
