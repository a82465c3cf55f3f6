// Wavefront OBJ reader and writer (geometry only). Reads `v` (extra values such as w or an RGB
// colour ignored) and `f` in every corner form (v, v/vt, v//vn, v/vt/vn) with absolute or
// negative (relative) indices, fan-triangulating polygons. Texture coordinates, normals,
// groups, objects, materials and smoothing groups are not part of a smoothing mesh and are
// ignored; unknown statements are counted in one warning.
#include "io/detail/common.hpp"
#include "io/detail/text_scanner.hpp"

#include <cmath>

namespace psm::io::detail {
namespace {

bool is_digit(char c) { return c >= '0' && c <= '9'; }

class ObjReader {
public:
  ObjReader(Span<const std::byte> bytes, const std::string& name)
      : name_(name),
        s_(reinterpret_cast<const char*>(bytes.data()),
           reinterpret_cast<const char*>(bytes.data()) + bytes.size(), name_) {}

  MeshData read() {
    while (s_.skip_empty_lines('#')) {
      const char* p = s_.pos();
      const char c = *p;
      const bool blank_after = p + 1 == s_.end() || is_space(p[1]);
      if (c == 'v' && blank_after) {
        s_.set_pos(p + 1);
        vertex();
      } else if (c == 'f' && blank_after) {
        s_.set_pos(p + 1);
        face();
      } else {
        other();
      }
      s_.next_line();
    }
    if (m_.x.empty() && m_.triangles.empty())
      throw IoError(name_ + ": no vertices or faces found (expected 'v' and 'f' lines)");
    if (m_.triangles.empty())
      throw IoError(name_ + ": " + std::to_string(m_.x.size()) +
                    " vertices but no faces (a point cloud, not a mesh)");
    if (unknown_)
      m_.warnings.push_back("ignored " + std::to_string(unknown_) +
                            " line(s) with unknown statements (first at line " +
                            std::to_string(first_unknown_line_) + ": " + first_unknown_ + ")");
    finish_mesh(m_, name_);
    return std::move(m_);
  }

private:
  void vertex() {
    float v[3];
    for (int k = 0; k < 3; ++k)
      if (!s_.read_real(v[k]))
        s_.fail("vertex " + std::to_string(m_.x.size() + 1) + ": expected 3 coordinates, got " +
                std::to_string(k));
    if (!std::isfinite(v[0]) || !std::isfinite(v[1]) || !std::isfinite(v[2]))
      s_.fail("vertex " + std::to_string(m_.x.size() + 1) +
              " has a non-finite coordinate; expected finite numbers");
    if (m_.x.size() >= kMaxCount) s_.fail("more than " + std::to_string(kMaxCount) + " vertices");
    m_.x.push_back(v[0]);
    m_.y.push_back(v[1]);
    m_.z.push_back(v[2]);
    // The rest of the line (w, or r g b of the vertex-colour extension) is not geometry.
  }

  // One corner "v", "v/vt", "v//vn" or "v/vt/vn"; only v is kept.
  Index corner() {
    std::int64_t i = 0;
    const char* e = s_.parse_int(s_.pos(), i);
    if (!e) s_.fail("face " + face_no() + ": expected a vertex index, found " + quote(s_.peek_word()));
    const std::int64_t nv = std::int64_t(m_.x.size());
    if (i == 0)
      s_.fail("face " + face_no() + ": vertex index 0 (OBJ indices start at 1, or are negative)");
    const std::int64_t v = i > 0 ? i - 1 : nv + i;
    if (v < 0 || v >= nv)
      s_.fail("face " + face_no() + ": vertex index " + std::to_string(i) + " is out of range (" +
              std::to_string(nv) + " vertices defined before this line)");
    for (int part = 0; part < 2 && e != s_.end() && *e == '/'; ++part) {
      ++e;  // vt or vn: an optional integer (empty in "v//vn")
      if (e != s_.end() && (is_digit(*e) || *e == '-' || *e == '+')) {
        std::int64_t ignored = 0;
        e = s_.parse_int(e, ignored);
        if (!e) s_.fail("face " + face_no() + ": malformed corner " + quote(s_.peek_word()));
      }
    }
    if (e != s_.end() && !is_space(*e) && *e != '#')  // '#': a comment follows
      s_.fail("face " + face_no() + ": malformed corner " + quote(s_.peek_word()) +
              " (expected v, v/vt, v//vn or v/vt/vn)");
    s_.set_pos(e);
    return Index(v);
  }

  void face() {
    poly_.clear();
    while (!s_.at_eol() && *s_.pos() != '#') poly_.push_back(corner());  // "# ..." ends it
    if (poly_.size() < 3)
      s_.fail("face " + face_no() + " has " + std::to_string(poly_.size()) +
              " vertices; expected at least 3");
    add_fan(m_.triangles, poly_.data(), poly_.size());
    ++faces_;
  }

  void other() {
    const std::string_view w = s_.word();
    static constexpr std::string_view known[] = {"vt", "vn", "vp", "o", "g", "s", "usemtl",
                                                 "mtllib", "l", "p", "usemap", "maplib"};
    for (const auto k : known)
      if (w == k) return;
    if (unknown_++ == 0) {
      first_unknown_ = quote(w);
      first_unknown_line_ = s_.line();
    }
  }

  std::string face_no() const { return std::to_string(faces_ + 1); }

  const std::string& name_;
  TextScanner s_;
  MeshData m_;
  std::vector<Index> poly_;
  std::size_t faces_ = 0, unknown_ = 0, first_unknown_line_ = 0;
  std::string first_unknown_;
};

}  // namespace

MeshData read_obj(Span<const std::byte> bytes, const std::string& name) {
  ObjReader r(bytes, name);
  return r.read();
}

void write_obj(ByteSink& out, const MeshRef& m) {
  out.write(std::string("# written by psm: ") + std::to_string(m.num_vertices()) +
            " vertices, " + std::to_string(m.num_faces()) + " faces\n");
  for (std::size_t i = 0; i < m.num_vertices(); ++i) {
    char* q = out.reserve(100);
    *q++ = 'v';
    *q++ = ' ';
    q = put_real(q, m.x[i]);
    *q++ = ' ';
    q = put_real(q, m.y[i]);
    *q++ = ' ';
    q = put_real(q, m.z[i]);
    *q++ = '\n';
    out.commit(q);
  }
  for (std::size_t f = 0; f < m.num_faces(); ++f) {
    char* q = out.reserve(40);
    *q++ = 'f';
    for (int k = 0; k < 3; ++k) {
      *q++ = ' ';
      q = put_uint(q, std::uint64_t(m.triangles[3 * f + std::size_t(k)]) + 1);
    }
    *q++ = '\n';
    out.commit(q);
  }
}

}  // namespace psm::io::detail
