// Object File Format (Geomview OFF) reader and writer: the OFF, COFF, NOFF, CNOFF and STOFF
// headers (counts on the keyword line or the next one, or joined to a plain OFF keyword as in
// "OFF490 518 0"), '#' comments, one vertex or face per line, polygons triangulated (fans, ear
// clipping where a fan folds: untangle_polygons). What follows x y z on a vertex line (colour,
// normal, texture coordinates) and the colour after a face's indices are not read, with a
// warning. 4D,
// n-dimensional and binary OFF are rejected.
#include "io/detail/common.hpp"
#include "io/detail/text_scanner.hpp"

#include <cmath>

namespace psm::io::detail {
namespace {

// "OFF" with an optional prefix of ST, C and N (texture, colour, normal per vertex).
bool supported_keyword(std::string_view w, std::string& why) {
  if (w.size() < 3 || w.substr(w.size() - 3) != "OFF") {
    why = "expected an OFF header ('OFF', 'COFF', 'NOFF'...), found " + quote(w);
    return false;
  }
  std::string_view prefix = w.substr(0, w.size() - 3);
  if (prefix.starts_with("ST")) prefix.remove_prefix(2);
  for (const char c : prefix) {
    if (c == '4' || c == 'n') {
      why = "4D and n-dimensional OFF (" + quote(w) + ") are not supported";
      return false;
    }
    if (c != 'C' && c != 'N') {
      why = "unknown OFF header " + quote(w);
      return false;
    }
  }
  return true;
}

}  // namespace

MeshData read_off(Span<const std::byte> bytes, const std::string& name) {
  const char* begin = reinterpret_cast<const char*>(bytes.data());
  TextScanner s(begin, begin + bytes.size(), name);
  s.set_comment('#');
  if (!s.skip_empty_lines('#')) s.fail("no OFF header, only comments");
  std::string why;
  std::string_view keyword = s.word();
  std::string joined;  // "OFF490 518 0": the keyword and the vertex count without a blank
  if (keyword.size() > 3 && keyword.starts_with("OFF") && keyword[3] >= '0' && keyword[3] <= '9') {
    joined = std::string(keyword);
    s.set_pos(keyword.data() + 3);
    keyword = keyword.substr(0, 3);
  }
  if (!supported_keyword(keyword, why)) s.fail(why);
  s.skip_blanks();
  if (s.peek_word() == "BINARY") s.fail("binary OFF is not supported");
  // Counts: on the keyword line, or on the next content line. The edge count is optional
  // (nothing uses it, and some writers leave it out).
  auto line_done = [&] { return s.at_eol() || *s.pos() == '#'; };
  if (line_done()) {
    s.next_line();
    if (!s.skip_empty_lines('#')) s.fail("the file ends before the vertex and face counts");
  }
  std::int64_t counts[3] = {0, 0, 0};
  int got = 0;
  while (got < 3 && !line_done()) {
    if (!s.read_int(counts[got]) || counts[got] < 0)
      s.fail("expected the vertex, face and edge counts (non-negative integers)");
    ++got;
  }
  if (got < 2)
    s.fail("expected the vertex and face counts, got " + std::to_string(got) + " number(s)");
  const std::string where = name + ": line " + std::to_string(s.line());
  s.next_line();
  const std::uint64_t nv = std::uint64_t(counts[0]), nf = std::uint64_t(counts[1]);
  // Before allocating: a vertex line takes at least "0 0 0\n" (6 bytes), a face "0\n" (2; a
  // triangle "3 0 1 2\n", 8, which bounds the reservation below).
  check_count(nv, 6, s.remaining() + 1, "vertices", where);
  check_count(nf, 2, s.remaining() + 1 - 6 * nv, "faces", where);

  MeshData m;
  if (!joined.empty())  // as written by some exporters (ModelNet's OFF files, for one)
    m.warnings.push_back("header " + quote(joined) + " read as 'OFF' then the vertex count");
  if (keyword.size() > 3)  // COFF, NOFF, STOFF...: what the prefix announces is not kept
    m.warnings.push_back("header " + quote(keyword) +
                         ": the per-vertex colours, normals or texture coordinates it announces "
                         "are not read (psm keeps the positions; no output carries them)");
  // Values after a vertex's x y z (without a prefix announcing them) or after a face's indices
  // (a face colour, which no header announces): dropped with one word each, giving the first.
  auto values_follow = [&] { return !s.at_eol() && *s.pos() != '#'; };
  struct Dropped {
    std::uint64_t count = 0;
    std::size_t first_line = 0;
    void see(std::size_t line) {
      if (count++ == 0) first_line = line;
    }
    void warn(MeshData& out, std::uint64_t of, const char* what, const char* which) const {
      if (count)
        out.warnings.push_back(std::to_string(count) + " of " + std::to_string(of) + " " + what +
                               " (the first at line " + std::to_string(first_line) + ": " +
                               which);
    }
  } vertex_extras, face_extras;
  NonFinite nonfinite;
  resize_fresh(m.x, nv);
  resize_fresh(m.y, nv);
  resize_fresh(m.z, nv);
  for (std::size_t i = 0; i < nv; ++i) {
    if (!s.skip_empty_lines('#'))
      s.fail("the file ends after " + std::to_string(i) + " of " + std::to_string(nv) +
             " vertices");
    float v[3];
    for (int k = 0; k < 3; ++k)
      if (!s.read_real(v[k]))
        s.fail("vertex " + std::to_string(i) + ": expected 3 coordinates, got " +
               std::to_string(k));
    if (!std::isfinite(v[0]) || !std::isfinite(v[1]) || !std::isfinite(v[2]))
      nonfinite.add(i, s.line());  // an error if a face uses it (check_nonfinite)
    m.x[i] = v[0];
    m.y[i] = v[1];
    m.z[i] = v[2];
    if (keyword.size() == 3 && values_follow()) vertex_extras.see(s.line());
    s.next_line();
  }
  reserve_fresh(m.triangles, 3 * triangles_to_reserve(nf, 8, s.remaining() + 1));
  std::vector<Index> poly;
  ShortFaces short_faces;
  std::vector<PolygonSpan> polygons;  // for untangle_polygons
  for (std::size_t f = 0; f < nf; ++f) {
    if (!s.skip_empty_lines('#'))
      s.fail("the file ends after " + std::to_string(f) + " of " + std::to_string(nf) + " faces");
    std::int64_t n = 0;
    if (!s.read_int(n) || n < 0)
      s.fail("face " + std::to_string(f) + ": expected a vertex count (an integer >= 0)");
    poly.clear();
    for (std::int64_t c = 0; c < n; ++c) {
      std::int64_t v = 0;
      if (!s.read_int(v))
        s.fail("face " + std::to_string(f) + ": expected " + std::to_string(n) +
               " vertex indices, got " + std::to_string(c));
      if (v < 0 || std::uint64_t(v) >= nv)
        s.fail("face " + std::to_string(f) + " has vertex index " + std::to_string(v) +
               "; expected 0 to " + std::to_string(nv) + " - 1");
      poly.push_back(Index(v));
    }
    if (n < 3)  // a point or a line: no triangle
      short_faces.skip(f, std::uint64_t(n), [&] { return "line " + std::to_string(s.line()); });
    else
      add_fan(m.triangles, poly.data(), poly.size(), &polygons, &m, &m.polygons);
    if (values_follow()) face_extras.see(s.line());  // a face colour
    s.next_line();
  }
  vertex_extras.warn(m, nv, "vertices have values after x y z",
                     "colours, normals or the like, which no OFF header announces); they are "
                     "not read (psm keeps the positions only)");
  face_extras.warn(m, nf, "faces have values after their vertex indices",
                   "a face colour, or more indices than the face's count); they are not read "
                   "(psm keeps the faces' vertices only)");
  short_faces.finish(m, name);
  check_nonfinite(m, name, nonfinite);
  untangle_polygons(m, polygons);
  finish_mesh(m, name);
  return m;
}

void write_off(ByteSink& out, const MeshRef& m) {
  out.write("OFF\n" + std::to_string(m.num_vertices()) + " " + std::to_string(m.num_faces()) +
            " 0\n");
  for (std::size_t i = 0; i < m.num_vertices(); ++i) {
    char* q = out.reserve(100);
    q = put_real(q, m.x[i]);
    *q++ = ' ';
    q = put_real(q, m.y[i]);
    *q++ = ' ';
    q = put_real(q, m.z[i]);
    *q++ = '\n';
    out.commit(q);
  }
  write_counted_faces(out, m);
}

}  // namespace psm::io::detail
