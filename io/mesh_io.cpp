// Format dispatch, the checks shared by every reader (header counts against the file size,
// degenerate and duplicate faces) and the validation every writer relies on.
#include "io/mesh_io.hpp"

#include "io/detail/common.hpp"
#include "io/detail/text_scanner.hpp"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <set>

namespace psm::io {

std::size_t scalar_size(ScalarType t) {
  switch (t) {
    case ScalarType::i8: case ScalarType::u8: return 1;
    case ScalarType::i16: case ScalarType::u16: return 2;
    case ScalarType::i32: case ScalarType::u32: case ScalarType::f32: return 4;
    case ScalarType::f64: return 8;
  }
  return 0;
}

Format format_from_path(const std::string& path) {
  const auto slash = path.find_last_of('/');
  const auto dot = path.find_last_of('.');
  std::string ext =
      dot == std::string::npos || (slash != std::string::npos && dot < slash) ? "" : path.substr(dot);
  for (auto& c : ext) c = char(std::tolower(static_cast<unsigned char>(c)));
  if (ext == ".ply") return Format::ply_binary;
  if (ext == ".obj") return Format::obj;
  if (ext == ".off") return Format::off;
  if (ext == ".stl") return Format::stl;
  std::error_code ec;
  if ((!path.empty() && path.back() == '/') || std::filesystem::is_directory(path, ec))
    throw IoError(path + ": is a folder; expected a mesh file (.ply, .obj, .off or .stl)");
  throw IoError(path + ": unknown mesh format '" + ext + "' (expected .ply, .obj, .off or .stl)");
}

namespace detail {

const char* scalar_name(ScalarType t) {
  switch (t) {
    case ScalarType::i8: return "char";
    case ScalarType::u8: return "uchar";
    case ScalarType::i16: return "short";
    case ScalarType::u16: return "ushort";
    case ScalarType::i32: return "int";
    case ScalarType::u32: return "uint";
    case ScalarType::f32: return "float";
    case ScalarType::f64: return "double";
  }
  return "?";
}

void check_count(std::uint64_t count, std::uint64_t min_bytes, std::uint64_t remaining,
                 const std::string& what, const std::string& where) {
  if (count > kMaxCount)
    throw IoError(where + ": the header declares " + std::to_string(count) + " " + what +
                  ", more than the limit of " + std::to_string(kMaxCount));
  // Division, not multiplication: count * min_bytes could overflow.
  if (min_bytes > 0 && count > remaining / min_bytes)
    throw IoError(where + ": the header declares " + std::to_string(count) + " " + what +
                  ", which need at least " + std::to_string(min_bytes) +
                  (min_bytes == 1 ? " byte" : " bytes") + " each, but only " +
                  std::to_string(remaining) + " bytes follow (truncated file or corrupt header)");
}

void ShortFaces::finish(MeshData& m, const std::string& name) const {
  if (count_ == 0) return;
  if (m.triangles.empty())
    throw IoError(name + ": all " + std::to_string(count_) +
                  " face(s) have fewer than 3 vertices (points or lines; the first: " + first_ +
                  "): no triangle, not a mesh");
  m.warnings.push_back("skipped " + std::to_string(count_) +
                       " face(s) of fewer than 3 vertices (points or lines; the first: " + first_ +
                       ")");
}

char* put_real(char* p, float v) { return std::to_chars(p, p + 32, v).ptr; }
char* put_real(char* p, double v) { return std::to_chars(p, p + 32, v).ptr; }
char* put_uint(char* p, std::uint64_t v) { return std::to_chars(p, p + 32, v).ptr; }
char* put_int(char* p, std::int64_t v) { return std::to_chars(p, p + 32, v).ptr; }

namespace {

struct Duplicates {
  std::size_t count = 0;          ///< faces whose vertex set equals that of an earlier face
  std::size_t earlier = 0, later = 0;  ///< the first such face (in file order) and its original
};

// Faces are bucketed by their smallest vertex, so only faces of one bucket (about two on average)
// are compared: far cheaper than hashing every face. The bucketing is a counting sort done in
// parallel without atomics: face chunks count their faces per vertex part (kParts ranges of
// vertices), a serial prefix gives every (chunk, part) its own output range, the chunks scatter
// the sorted vertex triples into them, and each part sorts its faces by smallest vertex and
// compares within buckets on its own. The count is a sum of integers (the same for any thread
// count); the rare search that names the first repeat runs serially.
Duplicates find_duplicate_faces(const std::vector<Index>& t, std::size_t nv) {
  const std::size_t nf = t.size() / 3;
  Duplicates d;
  if (nf < 2 || nv == 0) return d;
  const Index* tri = t.data();
  // Without branches (min, max, and the middle one by xor): the order of a face's indices is
  // effectively random, so a compare-and-swap network mispredicted about every other face.
  auto sorted = [&](std::size_t f, Index& a, Index& b, Index& c) {
    const Index x = tri[3 * f], y = tri[3 * f + 1], z = tri[3 * f + 2];
    a = std::min(x, std::min(y, z));
    c = std::max(x, std::max(y, z));
    b = x ^ y ^ z ^ a ^ c;
  };
  constexpr std::size_t kParts = 64, kChunk = std::size_t(1) << 16;
  const std::size_t parts = std::min(kParts, nv), chunks = (nf + kChunk - 1) / kChunk;
  // Part p holds the vertices a with floor(a parts / nv) = p, i.e. [lo(p), lo(p + 1)).
  auto part_of = [&](Index a) { return std::size_t(std::uint64_t(a) * parts / nv); };
  auto part_lo = [&](std::size_t p) { return std::size_t((std::uint64_t(p) * nv + parts - 1) / parts); };
  std::vector<std::uint32_t> hist(chunks * parts, 0);  // a chunk holds at most 2^16 faces
  tbb::parallel_for(std::size_t(0), chunks, [&](std::size_t c) {
    std::uint32_t* h = hist.data() + c * parts;
    for (std::size_t f = c * kChunk, e = std::min(nf, f + kChunk); f < e; ++f) {
      Index a, b, cc;
      sorted(f, a, b, cc);
      ++h[part_of(a)];
    }
  });
  std::vector<std::size_t> offset(chunks * parts), part_begin(parts + 1);
  std::size_t pos = 0;
  for (std::size_t p = 0; p < parts; ++p) {
    part_begin[p] = pos;
    for (std::size_t c = 0; c < chunks; ++c) {
      offset[c * parts + p] = pos;
      pos += hist[c * parts + p];
    }
  }
  part_begin[parts] = pos;
  Scratch<Index> smallest(nf, Uninitialized{});      // every slot is written by the scatter
  Scratch<std::uint64_t> key(nf, Uninitialized{});   // (middle << 32) | largest
  tbb::parallel_for(std::size_t(0), chunks, [&](std::size_t c) {
    std::size_t* o = offset.data() + c * parts;  // this chunk's own cursors
    for (std::size_t f = c * kChunk, e = std::min(nf, f + kChunk); f < e; ++f) {
      Index a, b, cc;
      sorted(f, a, b, cc);
      const std::size_t q = o[part_of(a)]++;
      smallest[q] = a;
      key[q] = (std::uint64_t(b) << 32) | cc;
    }
  });
  std::vector<std::size_t> repeats(parts, 0);
  tbb::parallel_for(std::size_t(0), parts, [&](std::size_t p) {
    const std::size_t lo = part_lo(p), n = part_lo(p + 1) - lo;
    const std::size_t q0 = part_begin[p], q1 = part_begin[p + 1];
    // The part's faces bucketed by smallest vertex in a buffer of its own (about 3 faces per
    // part vertex: cache-sized, and no fresh pages to clear, unlike one more global array).
    std::vector<std::size_t> end(n + 1, 0);  // per vertex of the part: its bucket's end
    for (std::size_t q = q0; q < q1; ++q) ++end[smallest[q] - lo];
    std::size_t sum = 0;
    for (std::size_t v = 0; v < n; ++v) {
      const std::size_t k = end[v];
      end[v] = sum;
      sum += k;
    }
    std::vector<std::uint64_t> bucketed(q1 - q0);
    for (std::size_t q = q0; q < q1; ++q) bucketed[end[smallest[q] - lo]++] = key[q];
    std::uint64_t* k = bucketed.data();
    std::size_t count = 0, b = 0;
    for (std::size_t v = 0; v < n; ++v) {
      const std::size_t e = end[v];
      if (e - b <= 16) {
        for (std::size_t i = b + 1; i < e; ++i)  // the usual tiny bucket: compare every pair
          for (std::size_t j = b; j < i; ++j)
            if (k[i] == k[j]) {
              ++count;
              break;
            }
      } else {  // a fan centre: sort, so a huge bucket stays O(k log k)
        std::sort(k + b, k + e);
        for (std::size_t i = b + 1; i < e; ++i) count += k[i] == k[i - 1];
      }
      b = e;
    }
    repeats[p] = count;
  });
  for (const std::size_t r : repeats) d.count += r;
  if (d.count == 0) return d;

  // Rare: name the first repeat. Bucket the face numbers by smallest vertex (so each bucket
  // lists its faces in file order) and sort each bucket by (vertex set, face number).
  std::vector<Index> start(nv + 1, 0);
  for (std::size_t f = 0; f < nf; ++f) {
    Index a, bb, c;
    sorted(f, a, bb, c);
    ++start[a + 1];
  }
  for (std::size_t v = 0; v < nv; ++v) start[v + 1] += start[v];
  Scratch<Index> id(nf);
  for (std::size_t f = 0; f < nf; ++f) {
    Index a, bb, c;
    sorted(f, a, bb, c);
    id[start[a]++] = Index(f);
  }
  d.later = nf;
  std::vector<std::pair<std::uint64_t, Index>> bucket;
  std::size_t b = 0;
  for (std::size_t v = 0; v < nv; ++v) {
    const std::size_t e = start[v];
    bucket.clear();
    for (std::size_t i = b; i < e; ++i) {
      Index a, bb, c;
      sorted(id[i], a, bb, c);
      bucket.emplace_back((std::uint64_t(bb) << 32) | c, id[i]);
    }
    std::sort(bucket.begin(), bucket.end());
    for (std::size_t i = 1; i < bucket.size(); ++i)
      if (bucket[i].first == bucket[i - 1].first && bucket[i].second < d.later) {
        std::size_t g = i - 1;  // the group's first face is the original
        while (g > 0 && bucket[g - 1].first == bucket[i].first) --g;
        d.earlier = bucket[g].second;
        d.later = bucket[i].second;
      }
    b = e;
  }
  return d;
}

std::string face_text(const std::vector<Index>& t, std::size_t f) {
  return std::to_string(t[3 * f]) + " " + std::to_string(t[3 * f + 1]) + " " +
         std::to_string(t[3 * f + 2]);
}

}  // namespace

void finish_mesh(MeshData& m, const std::string& name) {
  auto& t = m.triangles;
  const std::size_t nf = t.size() / 3, nv = m.x.size();
  // Vertices without any face, for every reader (none faces declared, or all skipped).
  if (nf == 0 && nv > 0)
    throw IoError(name + ": " + std::to_string(nv) +
                  " vertices but no faces (a point cloud, not a mesh)");
  // Before anything indexes them in 32 bits (the polygons' ranges and offsets too: a polygon has
  // fewer corners than its triangles).
  if (t.size() > kMaxCount)
    throw IoError(name + ": " + std::to_string(nf) +
                  " triangles exceed 32-bit corner indices (at most " +
                  std::to_string(kMaxCount / 3) + ")");
  // One pass: drop faces repeating an index.
  Index* tri = t.data();
  // An OBJ's per-corner texture coordinates and per-face materials go with their faces.
  Index* cuv =
      m.obj_texture.corner_uv.size() == t.size() ? m.obj_texture.corner_uv.data() : nullptr;
  Index* fmat = m.obj_texture.face_material.size() == nf ? m.obj_texture.face_material.data()
                                                          : nullptr;
  Index* fgroup =
      m.obj_texture.face_group.size() == nf ? m.obj_texture.face_group.data() : nullptr;
  // The polygons' triangle ranges follow the compaction (both are increasing: two cursors).
  Polygons& poly = m.polygons;
  const std::size_t np = poly.size();
  std::size_t k_first = 0, k_end = 0;
  auto renumber = [&](std::size_t from, std::size_t to) {
    for (; k_first < np && poly.first[k_first] == from; ++k_first) poly.first[k_first] = Index(to);
    for (; k_end < np && poly.end[k_end] == from; ++k_end) poly.end[k_end] = Index(to);
  };
  std::size_t w = 0, dropped = 0, first = 0;
  Index fa = 0, fb = 0, fc = 0;
  for (std::size_t f = 0; f < nf; ++f) {
    renumber(f, w);
    const Index a = tri[3 * f], b = tri[3 * f + 1], c = tri[3 * f + 2];
    if (a == b || b == c || a == c) {
      if (dropped++ == 0) first = f, fa = a, fb = b, fc = c;
      continue;
    }
    if (dropped) {  // compact after a drop
      tri[3 * w] = a, tri[3 * w + 1] = b, tri[3 * w + 2] = c;
      if (cuv) std::copy(cuv + 3 * f, cuv + 3 * f + 3, cuv + 3 * w);
      if (fmat) fmat[w] = fmat[f];
      if (fgroup) fgroup[w] = fgroup[f];
    }
    ++w;
  }
  if (w == 0 && nf > 0)  // a mesh of vertices only would be written, and then refused
    throw IoError(name + ": all " + std::to_string(nf) + " face(s) repeat a vertex index (first: "
                  "triangle " + std::to_string(first) + " with vertices (0-based) " +
                  std::to_string(fa) + " " + std::to_string(fb) + " " + std::to_string(fc) +
                  "): no triangle, not a mesh");
  renumber(nf, w);
  if (dropped) {
    // A polygon left without a triangle goes too.
    std::size_t kept = 0, c = 0;
    for (std::size_t k = 0; k < np; ++k) {
      const Index c0 = poly.offsets[k], c1 = poly.offsets[k + 1];
      if (poly.first[k] == poly.end[k]) continue;
      poly.first[kept] = poly.first[k], poly.end[kept] = poly.end[k];
      std::copy(poly.corners.begin() + c0, poly.corners.begin() + c1, poly.corners.begin() + c);
      if (!poly.corner_uv.empty())
        std::copy(poly.corner_uv.begin() + c0, poly.corner_uv.begin() + c1,
                  poly.corner_uv.begin() + c);
      c += c1 - c0;
      poly.offsets[++kept] = Index(c);
    }
    poly.first.resize(kept), poly.end.resize(kept), poly.corners.resize(c);
    if (!poly.corner_uv.empty()) poly.corner_uv.resize(c);
    poly.offsets.resize(kept ? kept + 1 : 0);
  }
  t.resize(3 * w);
  if (cuv) m.obj_texture.corner_uv.resize(3 * w);
  if (fmat) m.obj_texture.face_material.resize(w);
  if (fgroup) m.obj_texture.face_group.resize(w);
  if (dropped)
    m.warnings.push_back("dropped " + std::to_string(dropped) +
                         " face(s) that repeat a vertex index (first: triangle " +
                         std::to_string(first) + " with vertices (0-based) " +
                         std::to_string(fa) + " " + std::to_string(fb) + " " +
                         std::to_string(fc) + ")");
  const Duplicates d = find_duplicate_faces(t, nv);
  if (d.count)
    m.warnings.push_back(std::to_string(d.count) +
                         " face(s) repeat the vertices of an earlier face, kept (first: triangle " +
                         std::to_string(d.later) + " has the vertices of triangle " +
                         std::to_string(d.earlier) + ", 0-based: " + face_text(t, d.earlier) +
                         "); the mesh's boundary and manifold flags count them once");
  if (std::string coarse = coarse_grid_warning(m); !coarse.empty())
    m.warnings.push_back(std::move(coarse));
}

void check_nonfinite(MeshData& m, const std::string& name, NonFinite& nonfinite, int base) {
  if (nonfinite.vertex.empty()) return;
  const std::size_t nv = m.x.size();
  // Position in `nonfinite` + 1 per vertex (0: finite): one pass over the corners finds a use.
  std::vector<Index> slot(nv, 0);
  for (std::size_t k = 0; k < nonfinite.vertex.size(); ++k)
    slot[nonfinite.vertex[k]] = Index(k + 1);
  for (const Index v : m.triangles) {
    if (v >= nv || slot[v] == 0) continue;  // indices were checked; the guard keeps it safe
    const std::size_t k = slot[v] - 1;
    auto num = [](Real c) {
      char b[32];
      return std::string(b, put_real(b, c));
    };
    throw IoError(name + ": " + nonfinite.unit + " " + std::to_string(nonfinite.where[k]) +
                  ": vertex " + std::to_string(std::uint64_t(v) + base) +
                  " has a non-finite coordinate (" + num(m.x[v]) + ", " + num(m.y[v]) + ", " +
                  num(m.z[v]) + ") and a face uses it; expected finite numbers");
  }
  m.nonfinite_vertices = std::move(nonfinite.vertex);  // ascending: the readers add in order
  m.warnings.push_back(std::to_string(m.nonfinite_vertices.size()) +
                       " vertices that no face uses have a non-finite coordinate (the first is "
                       "vertex " + std::to_string(std::uint64_t(m.nonfinite_vertices[0]) + base) +
                       ", " + nonfinite.unit + " " + std::to_string(nonfinite.where[0]) +
                       "); kept as read, they take no part in the smoothing");
}

std::string coarse_grid_warning(const MeshData& m) {
  const std::size_t nf = m.triangles.size() / 3;
  if (nf == 0) return {};
  // Over a fixed sample of at most 65536 faces (the same for any thread count; an estimate is
  // enough to say the grid is coarse): the largest |coordinate| of their corners, by its bits
  // (finite floats order as their magnitudes' bits do; a vertex no face uses does not count),
  // and their mean edge length.
  const std::size_t stride = std::max<std::size_t>(1, nf / 65536);
  std::uint32_t far_bits = 0;
  double sum = 0;
  std::size_t edges = 0;
  for (std::size_t f = 0; f < nf; f += stride)
    for (int k = 0; k < 3; ++k) {
      const Index a = m.triangles[3 * f + std::size_t(k)];
      const Index b = m.triangles[3 * f + std::size_t(k + 1) % 3];
      for (const Real c : {m.x[a], m.y[a], m.z[a]})
        far_bits = std::max(far_bits, std::bit_cast<std::uint32_t>(c) & 0x7fffffffu);
      const double dx = double(m.x[a]) - m.x[b], dy = double(m.y[a]) - m.y[b],
                   dz = double(m.z[a]) - m.z[b];
      sum += std::sqrt(dx * dx + dy * dy + dz * dz), ++edges;
    }
  const float far = std::bit_cast<float>(far_bits);
  const double e = sum / double(edges);
  const double spacing = double(far) - std::nextafter(far, 0.0f);  // below far: finite
  char b[360];
  if (e == 0 && spacing > 0) {  // every sampled edge rounded away (or truly of no length)
    std::snprintf(b, sizeof b,
                  "coordinates reach %.6g, where float32 (psm's coordinate type) is spaced %.3g "
                  "apart, and the sampled edges have no length: if the file's coordinates "
                  "differ by less than that, translate the mesh near the origin first",
                  double(far), spacing);
    return b;
  }
  if (!(e > 0) || !(spacing > 1e-2 * e)) return {};
  std::snprintf(b, sizeof b,
                "coordinates reach %.6g, where float32 (psm's coordinate type) is spaced %.3g "
                "apart, %.3g mean edge lengths (%.3g): positions are rounded to that grid when "
                "read and after every smoothing step; translate the mesh near the origin first",
                double(far), spacing, spacing / e, e);
  return b;
}

}  // namespace detail

std::vector<Real> stand_in_nonfinite(MeshData& d) {
  std::vector<Real> read;
  if (d.nonfinite_vertices.empty()) return read;
  const std::size_t nv = d.x.size();
  if (d.triangles.empty() || d.triangles[0] >= nv || d.y.size() != nv || d.z.size() != nv)
    throw IoError("stand_in_nonfinite: no face to take a stand-in from");
  for (const Index v : d.nonfinite_vertices)
    if (v >= nv) throw IoError("stand_in_nonfinite: vertex " + std::to_string(v) + " out of range");
  const Index c = d.triangles[0];
  read.reserve(3 * d.nonfinite_vertices.size());
  for (const Index v : d.nonfinite_vertices) {
    read.insert(read.end(), {d.x[v], d.y[v], d.z[v]});
    d.x[v] = d.x[c], d.y[v] = d.y[c], d.z[v] = d.z[c];
  }
  return read;
}

void restore_nonfinite(Span<const Index> vertices, Span<const Real> values, Span<Real> x,
                       Span<Real> y, Span<Real> z) {
  if (values.size() != 3 * vertices.size())
    throw IoError("restore_nonfinite: " + std::to_string(values.size()) + " values for " +
                  std::to_string(vertices.size()) + " vertices; expected 3 each");
  for (std::size_t k = 0; k < vertices.size(); ++k) {
    const Index v = vertices[k];
    if (v >= x.size() || v >= y.size() || v >= z.size())
      throw IoError("restore_nonfinite: vertex " + std::to_string(v) + " out of range");
    x[v] = values[3 * k], y[v] = values[3 * k + 1], z[v] = values[3 * k + 2];
  }
}

MeshData read_mesh_from_memory(Span<const std::byte> bytes, Format format,
                               const std::string& name) {
  if (bytes.empty()) throw IoError(name + ": empty file (0 bytes), expected a mesh");
  // A UTF-8 byte-order mark (text editors and .NET write one) starts the text of OBJ, OFF and a
  // PLY header: read what follows it (byte offsets in messages then count from there). STL
  // decides for itself: a binary STL's 80-byte header may begin with any bytes.
  constexpr unsigned char kBom[3] = {0xEF, 0xBB, 0xBF};
  if (format != Format::stl && bytes.size() >= 3 && std::memcmp(bytes.data(), kBom, 3) == 0)
    bytes = bytes.subspan(3);
  if (bytes.empty()) throw IoError(name + ": empty file (a byte-order mark only), expected a mesh");
  switch (format) {
    case Format::ply_binary:
    case Format::ply_ascii: return detail::read_ply(bytes, name);
    case Format::obj: return detail::read_obj(bytes, name);
    case Format::off: return detail::read_off(bytes, name);
    case Format::stl: return detail::read_stl(bytes, name);
  }
  throw IoError(name + ": unknown format");
}

MeshData read_mesh(const std::string& path) {
  const Format format = format_from_path(path);
  const detail::InputFile file(path);
  return read_mesh_from_memory(file.bytes(), format, path);
}

namespace {

// Everything a writer assumes, checked before any file is created.
void validate(const std::string& name, const detail::MeshRef& m) {
  const std::size_t nv = m.x.size();
  if (m.y.size() != nv || m.z.size() != nv)
    throw IoError(name + ": x, y, z have " + std::to_string(nv) + ", " +
                  std::to_string(m.y.size()) + ", " + std::to_string(m.z.size()) +
                  " values; expected equal sizes");
  if (m.triangles.size() % 3 != 0)
    throw IoError(name + ": triangles has " + std::to_string(m.triangles.size()) +
                  " indices; expected a multiple of 3");
  if (nv > detail::kMaxCount || m.triangles.size() / 3 > detail::kMaxCount)
    throw IoError(name + ": too many vertices or faces for 32-bit indices");
  for (std::size_t c = 0; c < m.triangles.size(); ++c)
    if (m.triangles[c] >= nv)
      throw IoError(name + ": triangle " + std::to_string(c / 3) + " has vertex index " +
                    std::to_string(m.triangles[c]) + ", but there are " + std::to_string(nv) +
                    " vertices");
  // A non-finite coordinate only where no face uses it (MeshData::nonfinite_vertices: written
  // as read).
  auto finite = [&](std::size_t i) {
    return std::isfinite(m.x[i]) && std::isfinite(m.y[i]) && std::isfinite(m.z[i]);
  };
  std::size_t i = 0;
  while (i < nv && finite(i)) ++i;
  if (i < nv) {
    std::vector<std::uint8_t> used(nv, 0);
    for (const Index v : m.triangles) used[v] = 1;
    for (; i < nv; ++i)
      if (used[i] && !finite(i))
        throw IoError(name + ": vertex " + std::to_string(i) +
                      " has a non-finite coordinate and a face uses it; nothing written");
  }
  std::set<std::string> names;
  for (const auto& a : m.attributes) {
    // One token: no blank or control byte (bytes >= 0x80, e.g. UTF-8, are kept: the PLY reader
    // accepts them, so what it read can be written back).
    const bool token = !a.name.empty() && std::all_of(a.name.begin(), a.name.end(), [](char c) {
      const auto u = static_cast<unsigned char>(c);
      return u > ' ' && u != 0x7f;
    });
    if (!token || a.name == "x" || a.name == "y" || a.name == "z")
      throw IoError(name + ": attribute name " + detail::quote(a.name) +
                    " is not usable (expected one token other than x, y, z)");
    if (!names.insert(a.name).second)
      throw IoError(name + ": attribute '" + a.name + "' appears twice");
    const std::size_t size = scalar_size(a.type);
    if (size == 0 || a.data.size() != nv * size)
      throw IoError(name + ": attribute '" + a.name + "' has " + std::to_string(a.data.size()) +
                    " bytes; expected " + std::to_string(nv) + " values of " +
                    std::to_string(size) + " bytes");
  }
  if (const Polygons* p = m.polygons) {
    // Each polygon: at least 4 corners in range, standing for a nonempty range of triangles
    // after the last one's (what a reader makes, and what for_each_face walks).
    const std::size_t np = p->size(), nt = m.num_triangles();
    if (np && (p->end.size() != np || p->offsets.size() != np + 1 || p->offsets[0] != 0 ||
               p->offsets[np] != p->corners.size()))
      throw IoError(name + ": the polygons have " + std::to_string(p->offsets.size()) +
                    " offsets, " + std::to_string(p->corners.size()) + " corners and " +
                    std::to_string(np) + " / " + std::to_string(p->end.size()) +
                    " triangle ranges; expected #P + 1 offsets from 0 to the corners");
    for (std::size_t k = 0; k < np; ++k) {
      const bool ok = std::uint64_t(p->offsets[k + 1]) >= std::uint64_t(p->offsets[k]) + 4 &&
                      p->first[k] < p->end[k] && p->end[k] <= nt &&
                      (k == 0 || p->first[k] >= p->end[k - 1]);
      if (!ok)
        throw IoError(name + ": polygon " + std::to_string(k) + " has " +
                      std::to_string(std::int64_t(p->offsets[k + 1]) - p->offsets[k]) +
                      " corners and triangles " + std::to_string(p->first[k]) + " to " +
                      std::to_string(p->end[k]) + " of " + std::to_string(nt) +
                      "; expected 4 or more corners and a range after the last polygon's");
    }
    for (const Index c : p->corners)
      if (c >= nv)
        throw IoError(name + ": a polygon has vertex index " + std::to_string(c) +
                      ", but there are " + std::to_string(nv) + " vertices");
    // Their texture coordinates, where an OBJ texture is written with them.
    if (m.obj_texture && !p->corner_uv.empty()) {
      if (p->corner_uv.size() != p->corners.size())
        throw IoError(name + ": the polygons have " + std::to_string(p->corners.size()) +
                      " corners and " + std::to_string(p->corner_uv.size()) +
                      " corner texture coordinates; expected 0 or one each");
      for (const Index c : p->corner_uv)
        if (c != kNoUv && c >= m.obj_texture->uv.size() / 2)
          throw IoError(name + ": a polygon corner's texture coordinate " + std::to_string(c) +
                        " is out of range (" + std::to_string(m.obj_texture->uv.size() / 2) +
                        " coordinates)");
    }
  }
  if (m.ply_comments)
    for (const std::string& c : *m.ply_comments) {
      // A header line of its own: one of the two keywords, then anything but a line break (what
      // the reader read, any other byte included, writes back).
      const std::string_view w = std::string_view(c).substr(0, c.find_first_of(" \t"));
      if ((w != "comment" && w != "obj_info") || c.find('\n') != std::string::npos)
        throw IoError(name + ": PLY header line " + detail::quote(c) +
                      " is not usable (expected 'comment ...' or 'obj_info ...' on one line)");
    }
  if (const ObjTexture* t = m.obj_texture) {
    const std::size_t nf = m.triangles.size() / 3, nuv = t->uv.size() / 2;
    if (t->uv.size() % 2 != 0 || !(t->corner_uv.empty() || t->corner_uv.size() == 3 * nf) ||
        !(t->face_material.empty() || t->face_material.size() == nf))
      throw IoError(name + ": the OBJ texture has " + std::to_string(t->uv.size()) +
                    " uv values, " + std::to_string(t->corner_uv.size()) + " corners and " +
                    std::to_string(t->face_material.size()) +
                    " face materials; expected pairs, 0 or 3 x the " + std::to_string(nf) +
                    " triangles, 0 or one per triangle");
    for (const Index c : t->corner_uv)
      if (c != kNoUv && c >= nuv)
        throw IoError(name + ": a corner's texture coordinate " + std::to_string(c) +
                      " is out of range (" + std::to_string(nuv) + " coordinates)");
    for (const Index f : t->face_material)
      if (f != kNoMaterial && f >= t->materials.size())
        throw IoError(name + ": a triangle's material " + std::to_string(f) +
                      " is out of range (" + std::to_string(t->materials.size()) + " materials)");
    if (!(t->face_group.empty() || t->face_group.size() == nf))
      throw IoError(name + ": the OBJ texture has " + std::to_string(t->face_group.size()) +
                    " face groups; expected 0 or one per triangle (" + std::to_string(nf) + ")");
    for (const Index f : t->face_group)
      if (f >= t->groups.size())
        throw IoError(name + ": a triangle's group " + std::to_string(f) + " is out of range (" +
                      std::to_string(t->groups.size()) + " groups)");
    // A line that ends in a backslash (outside a comment) would continue onto the next.
    auto continues = [](const std::string& l) {
      return !l.empty() && l.back() == '\\' && l.find('#') == std::string::npos;
    };
    for (const auto& g : t->groups)
      for (std::size_t k = 0; k < 3; ++k) {
        // Empty, or the statement's keyword alone or followed by a blank, on one line.
        const char key = "ogs"[k];
        const std::string& l = g[k];
        if (!l.empty() && (l[0] != key || (l.size() > 1 && l[1] != ' ' && l[1] != '\t') ||
                           l.find('\n') != std::string::npos || continues(l)))
          throw IoError(name + ": OBJ line " + detail::quote(l) + " is not usable (expected '" +
                        std::string(1, key) + " ...' on one line, not ending in a backslash)");
      }
    // The writer writes a line where it changes: none can go back to unset (the reader's states
    // never do), or the file would read the previous one there.
    for (std::size_t f = 1; f < t->face_group.size(); ++f)
      for (std::size_t k = 0; k < 3; ++k)
        if (!t->groups[t->face_group[f - 1]][k].empty() && t->groups[t->face_group[f]][k].empty())
          throw IoError(name + ": triangle " + std::to_string(f) + "'s OBJ groups unset the '" +
                        std::string(1, "ogs"[k]) + "' line of the triangle before it");
    for (const auto& text : {std::cref(t->mtllib), std::cref(t->materials)})
      for (const std::string& w : text.get())
        if (w.empty() || w.find('\n') != std::string::npos || continues(w))
          throw IoError(name + ": an OBJ material or library name " + detail::quote(w) +
                        " is empty, holds a line break or ends in a backslash");
  }
}

void encode(detail::ByteSink& out, Format format, const detail::MeshRef& m) {
  switch (format) {
    case Format::ply_binary: detail::write_ply(out, m, false); break;
    case Format::ply_ascii: detail::write_ply(out, m, true); break;
    case Format::obj: detail::write_obj(out, m); break;
    case Format::off: detail::write_off(out, m); break;
    case Format::stl: detail::write_stl(out, m); break;
  }
}

}  // namespace

void write_mesh(const std::string& path, Span<const Real> x, Span<const Real> y,
                Span<const Real> z, Span<const Index> triangles,
                const std::vector<VertexAttribute>& attributes, const WriteOptions& opt) {
  Format format = opt.format ? *opt.format : format_from_path(path);
  if (!opt.format && format == Format::ply_binary && opt.ply_ascii) format = Format::ply_ascii;
  // The texture goes only into OBJ (and is checked only then: other formats ignore it).
  const ObjTexture* texture = format == Format::obj ? opt.obj_texture : nullptr;
  const bool ply = format == Format::ply_binary || format == Format::ply_ascii;
  const detail::MeshRef m{x, y, z, triangles, attributes, texture,
                          ply ? opt.ply_comments : nullptr,
                          format == Format::stl ? nullptr : opt.polygons};
  validate(path, m);
  detail::AtomicFileSink sink(path);
  encode(sink, format, m);
  sink.commit_file();
}

void check_writable(const std::string& path, bool mesh) {
  if (mesh) (void)format_from_path(path);
  detail::AtomicFileSink probe(path);  // its destructor removes the empty temporary file
}

std::vector<std::byte> write_mesh_to_memory(Format format, Span<const Real> x, Span<const Real> y,
                                            Span<const Real> z, Span<const Index> triangles,
                                            const std::vector<VertexAttribute>& attributes,
                                            const ObjTexture* obj_texture,
                                            const std::vector<std::string>* ply_comments,
                                            const Polygons* polygons) {
  const bool ply = format == Format::ply_binary || format == Format::ply_ascii;
  const detail::MeshRef m{x, y, z, triangles, attributes,
                          format == Format::obj ? obj_texture : nullptr,
                          ply ? ply_comments : nullptr,
                          format == Format::stl ? nullptr : polygons};
  validate("<memory>", m);
  detail::MemorySink sink;
  encode(sink, format, m);
  return sink.take();
}

}  // namespace psm::io
