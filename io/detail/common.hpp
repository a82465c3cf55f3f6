#pragma once
// Shared by the readers and writers: count limits, byte-order helpers, polygon fans, the final
// clean-up every reader applies, and the entry points of each format.

#include "io/detail/file_io.hpp"
#include "io/detail/memory.hpp"
#include "io/mesh_io.hpp"

#include <algorithm>
#include <array>
#include <bit>
#include <cstdint>
#include <cstring>
#include <string>
#include <type_traits>
#include <vector>

namespace psm::io::detail {

/// Largest vertex or face count a file may declare: Index(-1) is reserved as "no index".
constexpr std::uint64_t kMaxCount = 0xFFFFFFFEull;

/// Throws when `count` items of at least `min_bytes` each cannot fit in `remaining` bytes, or
/// when count exceeds kMaxCount; `where` is the "name: line N" or "name: byte N" prefix.
void check_count(std::uint64_t count, std::uint64_t min_bytes, std::uint64_t remaining,
                 const std::string& what, const std::string& where);

/// Triangles to reserve for `count` faces when a triangle's record takes at least
/// `triangle_bytes` of the `remaining` bytes: the count itself is checked only against the
/// smallest record (a face of no vertices), so it can promise far more than the file holds.
inline std::uint64_t triangles_to_reserve(std::uint64_t count, std::uint64_t triangle_bytes,
                                          std::uint64_t remaining) {
  return triangle_bytes ? std::min(count, remaining / triangle_bytes) : count;
}

/// Faces of fewer than 3 vertices (an empty list, a point, a line: some exporters write them)
/// have no triangle: the readers check their indices, then skip them; finish() says how many
/// and where the first one was.
class ShortFaces {
 public:
  /// Face number `face` (as the reader's messages number faces) has n < 3 vertices; where()
  /// gives its place ("line 9", "byte 120") and is called for the first one only.
  template <class Where>
  void skip(std::uint64_t face, std::uint64_t n, Where&& where, const char* noun = "face") {
    if (count_++ == 0)
      first_ = std::string(noun) + " " + std::to_string(face) + " (" + std::to_string(n) +
               " vertices) at " + where();
  }
  /// Adds the warning to m; throws IoError when faces were skipped and no triangle is left.
  void finish(MeshData& m, const std::string& name) const;

 private:
  std::uint64_t count_ = 0;
  std::string first_;
};

inline bool is_integer(ScalarType t) { return t != ScalarType::f32 && t != ScalarType::f64; }
/// "uchar", "float"...: the PLY name.
const char* scalar_name(ScalarType t);

inline constexpr bool kHostLittle = std::endian::native == std::endian::little;

template <class T>
T byteswap_value(T v) {
  static_assert(std::is_trivially_copyable_v<T>);
  unsigned char b[sizeof(T)];
  std::memcpy(b, &v, sizeof(T));
  for (std::size_t i = 0; i < sizeof(T) / 2; ++i) {
    const unsigned char t = b[i];
    b[i] = b[sizeof(T) - 1 - i];
    b[sizeof(T) - 1 - i] = t;
  }
  std::memcpy(&v, b, sizeof(T));
  return v;
}

/// Loads a T stored at p (unaligned) in the given byte order.
template <class T>
T load(const std::byte* p, bool swap) {
  T v;
  std::memcpy(&v, p, sizeof(T));
  return swap ? byteswap_value(v) : v;
}

/// Loads a scalar of type t as double (list counts, coordinates of any type, indices).
inline double load_as_double(const std::byte* p, ScalarType t, bool swap) {
  switch (t) {
    case ScalarType::i8: return double(load<std::int8_t>(p, swap));
    case ScalarType::u8: return double(load<std::uint8_t>(p, swap));
    case ScalarType::i16: return double(load<std::int16_t>(p, swap));
    case ScalarType::u16: return double(load<std::uint16_t>(p, swap));
    case ScalarType::i32: return double(load<std::int32_t>(p, swap));
    case ScalarType::u32: return double(load<std::uint32_t>(p, swap));
    case ScalarType::f32: return double(load<float>(p, swap));
    case ScalarType::f64: return load<double>(p, swap);
  }
  return 0;
}

/// Loads an integer scalar of type t (t must be an integer type).
inline std::int64_t load_as_int(const std::byte* p, ScalarType t, bool swap) {
  switch (t) {
    case ScalarType::i8: return load<std::int8_t>(p, swap);
    case ScalarType::u8: return load<std::uint8_t>(p, swap);
    case ScalarType::i16: return load<std::int16_t>(p, swap);
    case ScalarType::u16: return load<std::uint16_t>(p, swap);
    case ScalarType::i32: return load<std::int32_t>(p, swap);
    case ScalarType::u32: return load<std::uint32_t>(p, swap);
    default: return 0;
  }
}

/// Hints the cache to fetch the line one 4 kB page ahead of p. The file is mapped in 4 kB
/// pages, where the hardware prefetcher stops; asking a page ahead made reading a 40 MB binary
/// PLY about 1.5x faster on the build machine. Integer arithmetic: the address may lie past the end of the mapping
/// (a prefetch never faults).
inline void prefetch_ahead(const void* p) {
  __builtin_prefetch(reinterpret_cast<const void*>(reinterpret_cast<std::uintptr_t>(p) + 4096));
}

/// A polygon of n >= 4 corners that a reader fanned, from triangle `first` on (n - 2 of them).
struct PolygonSpan {
  std::size_t first;
  std::size_t n;
};

/// Whether the fan (v0, vi, vi+1) of a nearly planar polygon of n >= 4 corners folds over or
/// flattens: a fan triangle faces against the polygon's Newell normal or has no area, its
/// signed area at most 1e-6 of the polygon's (a polygon off its plane by over 1e-3 of its size
/// is a surface and does not count). The normal goes to `normal` when given. Reads m.x, m.y,
/// m.z at the corners.
bool fan_folds(const MeshData& m, const Index* v, std::size_t n,
               std::array<double, 3>* normal = nullptr);

/// Appends the fan (v0, vi, vi+1) of an n-gon, n >= 3. With a `polygons` log, n >= 4 corners
/// are logged for untangle_polygons(): all of them, or with the positions already read
/// (`known`, the mesh being read) only those whose fan folds (fan_folds). With `faces`
/// (MeshData::polygons), an n-gon of n >= 4 corners is kept there with its triangles.
inline void add_fan(std::vector<Index>& tri, const Index* v, std::size_t n,
                    std::vector<PolygonSpan>* polygons = nullptr,
                    const MeshData* known = nullptr, Polygons* faces = nullptr) {
  if (polygons && n >= 4 && (!known || fan_folds(*known, v, n)))
    polygons->push_back({tri.size() / 3, n});
  if (faces && n >= 4) {
    if (faces->offsets.empty()) faces->offsets.push_back(0);
    faces->corners.insert(faces->corners.end(), v, v + n);
    faces->offsets.push_back(Index(faces->corners.size()));
    faces->first.push_back(Index(tri.size() / 3));
    faces->end.push_back(Index(tri.size() / 3 + n - 2));
  }
  for (std::size_t i = 1; i + 1 < n; ++i) tri.insert(tri.end(), {v[0], v[i], v[i + 1]});
}

/// Re-triangulates the logged polygons whose fan folds over (fan_folds: a concave polygon such
/// as an L), by ear clipping in the polygon's plane: the same number of triangles, in place, the
/// polygon's winding kept, an OBJ's corner texture coordinates with them. Fans that do not fold
/// (every convex polygon, and every bent one) stay as they are. A polygon that is not simple in
/// its plane (two edges meet), of more than 256 corners, or past the work budget (1024
/// containment tests a triangle of the file; 8 n^2 a polygon) keeps its fan; a warning counts
/// them. Needs the positions: call it when the whole file is read, before finish_mesh().
void untangle_polygons(MeshData& m, const std::vector<PolygonSpan>& polygons);

/// What every reader does last: drops faces that repeat an index (build_mesh rejects them; STL
/// welding makes them from slivers; an OBJ's corner texture coordinates and face materials go
/// with them) and notes faces that repeat another face's vertex set, both as warnings. Also
/// rejects (naming the file) a result too big for 32-bit corner indices. Warns as
/// coarse_grid_warning() says.
void finish_mesh(MeshData& m, const std::string& name);

/// The vertices a reader read with a non-finite coordinate (a scanner's empty grid points), each
/// with where it was read: a line, or a byte offset (`unit`).
struct NonFinite {
  std::vector<Index> vertex;
  std::vector<std::uint64_t> where;
  const char* unit = "line";
  void add(std::size_t v, std::uint64_t at) {
    vertex.push_back(Index(v));
    where.push_back(at);
  }
};

/// Once every face is read, before untangle_polygons(): if a face uses one of `nonfinite`, an
/// IoError naming the vertex (as `base`-based index: 1 for OBJ's numbering), where it was read
/// and its coordinates; else they become m.nonfinite_vertices, with a warning.
void check_nonfinite(MeshData& m, const std::string& name, NonFinite& nonfinite, int base = 0);

/// A warning when the mesh lies so far from the origin for its size that float32, psm's
/// coordinate type, is spaced more than 1% of its mean edge length apart there (UTM-style
/// coordinates of a scan: 500000 m with 0.1 m edges is a grid of 0.03 m, 0.3 edges), so that
/// the file's values (double, or many digits) were rounded and smoothing moves below the grid
/// are lost, or when the edges have no length at all there; empty otherwise. Reads a sample of
/// at most 65536 faces.
std::string coarse_grid_warning(const MeshData& m);

/// A mesh to write, validated (sizes, index range, finite positions, attribute sizes and names).
struct MeshRef {
  Span<const Real> x, y, z;
  Span<const Index> triangles;
  const std::vector<VertexAttribute>& attributes;
  const ObjTexture* obj_texture = nullptr;  // OBJ output only; null or empty: none
  const std::vector<std::string>* ply_comments = nullptr;  // PLY output only; null: none
  const Polygons* polygons = nullptr;  // PLY, OBJ, OFF output; null or empty: triangles only
  std::size_t num_vertices() const { return x.size(); }
  std::size_t num_triangles() const { return triangles.size() / 3; }
  /// The faces written: the polygons, and the triangles that no polygon stands for.
  std::size_t num_faces() const {
    return polygons ? polygons->faces(num_triangles()) : num_triangles();
  }
  /// Calls face(corners, n, first_triangle, polygon) for each face written, in order; polygon
  /// is the face's index in `polygons`, or kNotPolygon for a triangle of its own.
  static constexpr std::size_t kNotPolygon = std::size_t(-1);
  template <class F>
  void for_each_face(F&& face) const {
    const std::size_t nt = num_triangles(), np = polygons ? polygons->size() : 0;
    std::size_t k = 0;
    for (std::size_t t = 0; t < nt;) {
      if (k < np && polygons->first[k] == t) {
        const Index* c = polygons->corners.data() + polygons->offsets[k];
        face(c, std::size_t(polygons->offsets[k + 1] - polygons->offsets[k]), t, k);
        t = polygons->end[k++];
      } else {
        face(triangles.data() + 3 * t, std::size_t(3), t, kNotPolygon);
        ++t;
      }
    }
  }
  /// The most corners of a face written (3 without polygons).
  std::size_t max_face_corners() const {
    std::size_t n = 3;
    if (polygons)
      for (std::size_t k = 0; k < polygons->size(); ++k)
        n = std::max<std::size_t>(n, polygons->offsets[k + 1] - polygons->offsets[k]);
    return n;
  }
};

// One reader and one writer per format (ply.cpp, obj.cpp, off.cpp, stl.cpp). Readers get the
// whole file and the name used in messages; they throw IoError and never read out of bounds.
MeshData read_ply(Span<const std::byte> bytes, const std::string& name);
MeshData read_obj(Span<const std::byte> bytes, const std::string& name);
MeshData read_off(Span<const std::byte> bytes, const std::string& name);
MeshData read_stl(Span<const std::byte> bytes, const std::string& name);

void write_ply(ByteSink& out, const MeshRef& m, bool ascii);
void write_obj(ByteSink& out, const MeshRef& m);
void write_off(ByteSink& out, const MeshRef& m);
void write_stl(ByteSink& out, const MeshRef& m);

/// Shortest text that reads back to exactly v (std::to_chars), written at p; returns the end.
/// p needs room for 32 characters.
char* put_real(char* p, float v);
char* put_real(char* p, double v);
char* put_uint(char* p, std::uint64_t v);
char* put_int(char* p, std::int64_t v);

/// The faces of m as text lines "n i0 i1 ...", 0-based (OFF, ASCII PLY).
inline void write_counted_faces(ByteSink& out, const MeshRef& m) {
  m.for_each_face([&](const Index* c, std::size_t n, std::size_t, std::size_t) {
    char* q = out.reserve(64);  // the count, three corners (at most 11 bytes each), line break
    q = put_uint(q, n);
    for (std::size_t k = 0; k < n; ++k) {
      if (k && k % 3 == 0) out.commit(q), q = out.reserve(64);
      *q++ = ' ';
      q = put_uint(q, c[k]);
    }
    *q++ = '\n';
    out.commit(q);
  });
}

}  // namespace psm::io::detail
