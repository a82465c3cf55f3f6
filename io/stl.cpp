// STL reader (ASCII and binary) and binary STL writer. STL stores every triangle's corners as
// positions; the reader welds corners whose float triples are equal (bitwise, with -0 read as 0:
// exporters print both for one corner) into one vertex, numbered in order of first occurrence,
// so the result is an indexed mesh (and slivers whose corners coincide become faces repeating an
// index, which finish_mesh drops with a warning).
//
// ASCII or binary: a binary file is exactly 84 + 50 n bytes for the n in its header, and some
// binary files start with "solid" too, so the size decides; a "solid" file of another size
// is ASCII unless its first 84 bytes hold a NUL (text never does).
#include "io/detail/common.hpp"
#include "io/detail/text_scanner.hpp"

#include <bit>
#include <cmath>

namespace psm::io::detail {
namespace {

// Open-addressing table from bitwise position to vertex index.
class Welder {
public:
  Welder(MeshData& m, std::size_t expected_vertices) : m_(m) {
    std::size_t cap = 64;
    while (cap < 2 * expected_vertices) cap *= 2;
    resize_fresh(table_, cap);
    reserve_fresh(m_.x, expected_vertices);
    reserve_fresh(m_.y, expected_vertices);
    reserve_fresh(m_.z, expected_vertices);
  }

  Index add(const float corner[3]) {
    // -0 as 0, so that a corner printed "-0" and "0" by an exporter is one vertex (any other
    // pair of distinct values stays two: the rule is exact, not geometric).
    const float p[3] = {corner[0] == 0 ? 0.0f : corner[0], corner[1] == 0 ? 0.0f : corner[1],
                        corner[2] == 0 ? 0.0f : corner[2]};
    const std::uint32_t b0 = std::bit_cast<std::uint32_t>(p[0]);
    const std::uint32_t b1 = std::bit_cast<std::uint32_t>(p[1]);
    const std::uint32_t b2 = std::bit_cast<std::uint32_t>(p[2]);
    const std::size_t mask = table_.size() - 1;
    for (std::size_t h = hash(b0, b1, b2) & mask;; h = (h + 1) & mask) {
      const Index slot = table_[h];
      if (slot == kEmpty) {
        const Index id = Index(m_.x.size());
        m_.x.push_back(p[0]);
        m_.y.push_back(p[1]);
        m_.z.push_back(p[2]);
        table_[h] = id + 1;
        if (2 * m_.x.size() > table_.size()) grow();
        return id;
      }
      const Index v = slot - 1;
      if (std::bit_cast<std::uint32_t>(m_.x[v]) == b0 &&
          std::bit_cast<std::uint32_t>(m_.y[v]) == b1 &&
          std::bit_cast<std::uint32_t>(m_.z[v]) == b2)
        return v;
    }
  }

private:
  static constexpr Index kEmpty = 0;  // slots hold vertex + 1, so a zeroed table is empty

  static std::size_t hash(std::uint32_t a, std::uint32_t b, std::uint32_t c) {
    std::uint64_t h = a * 0x9E3779B97F4A7C15ull ^ b * 0xC2B2AE3D27D4EB4Full ^
                      c * 0x165667B19E3779F9ull;
    h ^= h >> 29;
    h *= 0xBF58476D1CE4E5B9ull;
    return std::size_t(h ^ (h >> 32));
  }

  void grow() {
    std::vector<Index> old;
    resize_fresh(old, table_.size() * 2);
    old.swap(table_);
    const std::size_t mask = table_.size() - 1;
    for (const Index slot : old) {
      if (slot == kEmpty) continue;
      const Index v = slot - 1;
      std::size_t h = hash(std::bit_cast<std::uint32_t>(m_.x[v]),
                           std::bit_cast<std::uint32_t>(m_.y[v]),
                           std::bit_cast<std::uint32_t>(m_.z[v])) & mask;
      while (table_[h] != kEmpty) h = (h + 1) & mask;
      table_[h] = slot;
    }
  }

  MeshData& m_;
  std::vector<Index> table_;
};

bool iequals(std::string_view a, std::string_view b) {
  if (a.size() != b.size()) return false;
  for (std::size_t i = 0; i < a.size(); ++i) {
    const char c = a[i] >= 'A' && a[i] <= 'Z' ? char(a[i] - 'A' + 'a') : a[i];
    if (c != b[i]) return false;
  }
  return true;
}

MeshData read_binary(const std::byte* data, std::size_t size, std::uint64_t n,
                     const std::string& name) {
  MeshData m;
  if (84 + 50 * n < size)
    m.warnings.push_back(std::to_string(size - 84 - 50 * n) +
                         " bytes after the last triangle ignored");
  // A closed mesh has about half as many vertices as triangles.
  Welder weld(m, std::size_t(n / 2 + 16));
  resize_fresh(m.triangles, 3 * n);
  std::uint64_t with_attribute = 0, first_attribute = 0;
  for (std::size_t t = 0; t < n; ++t) {
    const std::byte* rec = data + 84 + 50 * t;
    // The attribute byte count: 0 by the format, a colour in some exporters' dialects.
    if ((rec[48] | rec[49]) != std::byte{0}) {
      if (with_attribute == 0) first_attribute = t;
      ++with_attribute;
    }
    float c[9];
    std::memcpy(c, rec + 12, sizeof c);  // after the facet normal, which is recomputed anyway
    if constexpr (!kHostLittle)
      for (float& v : c) v = byteswap_value(v);
    for (int k = 0; k < 3; ++k) {
      const float* p = c + 3 * k;
      if (!std::isfinite(p[0]) || !std::isfinite(p[1]) || !std::isfinite(p[2]))
        throw IoError(name + ": byte " + std::to_string(84 + 50 * t + 12 + 12 * std::size_t(k)) +
                      ": triangle " + std::to_string(t) + " corner " + std::to_string(k) +
                      " has a non-finite coordinate");
      m.triangles[3 * t + std::size_t(k)] = weld.add(p);
    }
  }
  if (with_attribute)
    m.warnings.push_back(std::to_string(with_attribute) + " of " + std::to_string(n) +
                         " triangles have a nonzero attribute byte count (the first is triangle " +
                         std::to_string(first_attribute) + ", byte " +
                         std::to_string(84 + 50 * first_attribute + 48) +
                         "; some exporters keep a colour there): not read (no output carries "
                         "them; STL output writes 0)");
  return m;
}

MeshData read_ascii(const char* begin, const char* end, const std::string& name) {
  MeshData m;
  TextScanner s(begin, end, name);
  auto token = [&] {
    s.skip_space();
    return s.word();
  };
  auto expect = [&](std::string_view kw) {
    const std::string_view w = token();
    if (!iequals(w, kw)) s.fail("expected '" + std::string(kw) + "', found " + quote(w));
  };
  // ASCII STL takes at least ~80 bytes per facet.
  Welder weld(m, std::size_t(end - begin) / 160 + 16);
  std::vector<Index> poly;
  std::vector<PolygonSpan> polygons;  // for untangle_polygons
  std::size_t facets = 0;
  ShortFaces short_facets;
  expect("solid");
  s.next_line();  // the solid's name
  for (;;) {
    if (!s.skip_space()) s.fail("the file ends without 'endsolid'");
    const std::string_view w = s.word();
    if (iequals(w, "endsolid")) {
      s.next_line();
      if (!s.skip_space()) break;
      const std::string_view next = s.word();
      if (!iequals(next, "solid"))  // several solids may follow each other
        s.fail("expected 'solid' or the end of the file after 'endsolid', found " + quote(next));
      s.next_line();
      continue;
    }
    if (!iequals(w, "facet")) s.fail("expected 'facet' or 'endsolid', found " + quote(w));
    const std::size_t facet_line = s.line();
    expect("normal");
    for (int k = 0; k < 3; ++k)
      if (token().empty()) s.fail("facet " + std::to_string(facets) + ": expected a normal");
    expect("outer");
    expect("loop");
    poly.clear();
    for (;;) {
      const std::string_view v = token();
      if (iequals(v, "endloop")) break;
      if (!iequals(v, "vertex"))
        s.fail("facet " + std::to_string(facets) + ": expected 'vertex' or 'endloop', found " +
               quote(v));
      float p[3];
      for (int k = 0; k < 3; ++k)
        if (!s.read_real(p[k]))
          s.fail("facet " + std::to_string(facets) + ": vertex: expected 3 coordinates, got " +
                 std::to_string(k));
      if (!std::isfinite(p[0]) || !std::isfinite(p[1]) || !std::isfinite(p[2]))
        s.fail("facet " + std::to_string(facets) + ": vertex has a non-finite coordinate");
      poly.push_back(weld.add(p));
    }
    expect("endfacet");
    if (poly.size() < 3)  // a point or a line: no triangle
      short_facets.skip(facets, poly.size(),
                        [&] { return "line " + std::to_string(facet_line); }, "facet");
    else
      add_fan(m.triangles, poly.data(), poly.size(), &polygons, &m);
    ++facets;
  }
  short_facets.finish(m, name);
  untangle_polygons(m, polygons);
  return m;
}

}  // namespace

MeshData read_stl(Span<const std::byte> bytes, const std::string& name) {
  const char* text = reinterpret_cast<const char*>(bytes.data());
  const std::size_t size = bytes.size();
  // ASCII after a UTF-8 byte-order mark (from a text editor) when "solid" follows it.
  const std::size_t bom = size >= 3 && std::memcmp(text, "\xEF\xBB\xBF", 3) == 0 ? 3 : 0;
  std::size_t lead = bom;
  while (lead < size && is_space(text[lead])) ++lead;
  const bool solid = size - lead >= 5 && iequals(std::string_view(text + lead, 5), "solid");
  const bool has_nul = std::memchr(text, 0, std::min<std::size_t>(size, 84)) != nullptr;
  MeshData m;
  if (size >= 84) {
    const std::uint64_t n = load<std::uint32_t>(bytes.data() + 80, !kHostLittle);
    const std::uint64_t expected = 84 + 50 * n;
    if (expected == size || !solid || has_nul) {
      if (size < expected)
        throw IoError(name + ": byte 80: binary STL header declares " + std::to_string(n) +
                      " triangles (" + std::to_string(expected) + " bytes), but the file has " +
                      std::to_string(size) + " bytes (truncated, or not an STL file)");
      m = read_binary(bytes.data(), size, n, name);
      finish_mesh(m, name);
      return m;
    }
  } else if (!solid || has_nul) {
    throw IoError(name + ": " + std::to_string(size) +
                  " bytes: too short for binary STL (84-byte header) and not ASCII STL "
                  "(expected 'solid')");
  }
  m = read_ascii(text + bom, text + size, name);
  finish_mesh(m, name);
  return m;
}

void write_stl(ByteSink& out, const MeshRef& m) {
  // 80-byte header that must not start with "solid" (readers would take it for ASCII).
  char header[80];
  std::memset(header, ' ', sizeof header);
  const char note[] = "binary STL written by psm";
  std::memcpy(header, note, sizeof note - 1);
  out.write(header, sizeof header);
  char* q = out.reserve(4);
  std::uint32_t n = std::uint32_t(m.num_triangles());
  if constexpr (!kHostLittle) n = byteswap_value(n);
  std::memcpy(q, &n, 4);
  out.commit(q + 4);
  for (std::size_t f = 0; f < m.num_triangles(); ++f) {
    const Index a = m.triangles[3 * f], b = m.triangles[3 * f + 1], c = m.triangles[3 * f + 2];
    float rec[12];
    const double ux = double(m.x[b]) - m.x[a], uy = double(m.y[b]) - m.y[a],
                 uz = double(m.z[b]) - m.z[a];
    const double vx = double(m.x[c]) - m.x[a], vy = double(m.y[c]) - m.y[a],
                 vz = double(m.z[c]) - m.z[a];
    double nx = uy * vz - uz * vy, ny = uz * vx - ux * vz, nz = ux * vy - uy * vx;
    const double len = std::sqrt(nx * nx + ny * ny + nz * nz);
    if (len > 0 && std::isfinite(len)) nx /= len, ny /= len, nz /= len;
    else nx = ny = nz = 0;
    rec[0] = float(nx), rec[1] = float(ny), rec[2] = float(nz);
    const Index corner[3] = {a, b, c};
    for (int k = 0; k < 3; ++k) {
      rec[3 + 3 * k] = m.x[corner[k]];
      rec[4 + 3 * k] = m.y[corner[k]];
      rec[5 + 3 * k] = m.z[corner[k]];
    }
    if constexpr (!kHostLittle)
      for (float& v : rec) v = byteswap_value(v);
    q = out.reserve(50);
    std::memcpy(q, rec, 48);
    q[48] = q[49] = 0;  // attribute byte count
    out.commit(q + 50);
  }
}

}  // namespace psm::io::detail
