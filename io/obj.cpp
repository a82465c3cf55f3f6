// Wavefront OBJ reader and writer. Reads `v` (with the vertex-colour extension `v x y z r g b`
// that MeshLab and photogrammetry tools write: kept as float vertex attributes red, green, blue
// when every vertex has one, and written back; a w is ignored) and `f` in every corner form
// (v, v/vt, v//vn, v/vt/vn) with absolute or negative (relative)
// indices, triangulating polygons (fans, ear clipping where a fan folds: untangle_polygons);
// keeps what the texture mapping needs through a smooth (`vt`, each corner's vt, `mtllib`,
// `usemtl`: MeshData::obj_texture) and the objects, groups and smoothing groups (`o`, `g`, `s`)
// of the faces, and writes them back.
// Normals (vn), points and lines are not part of a smoothing mesh and are ignored; unknown
// statements are counted in one warning.
#include "io/detail/common.hpp"
#include "io/detail/text_scanner.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <map>
#include <string>
#include <unordered_map>

namespace psm::io::detail {
namespace {

bool is_digit(char c) { return c >= '0' && c <= '9'; }

class ObjReader {
public:
  ObjReader(Span<const std::byte> bytes, const std::string& name)
      : name_(name),
        s_(reinterpret_cast<const char*>(bytes.data()),
           reinterpret_cast<const char*>(bytes.data()) + bytes.size(), name_) {
    s_.set_comment('#');
    s_.set_continuation(true);  // "f 1 2 3 \" goes on on the next line
  }

  MeshData read() {
    while (s_.skip_empty_lines('#')) {
      const char* p = s_.pos();
      const char c = *p;
      const bool blank_after = p + 1 == s_.end() || is_space(p[1]);
      if (c == 'v' && blank_after) {
        s_.set_pos(p + 1);
        vertex();
      } else if (c == 'v' && p + 1 != s_.end() && p[1] == 't' &&
                 (p + 2 == s_.end() || is_space(p[2]))) {
        s_.set_pos(p + 2);
        texture_coordinate();
      } else if (c == 'f' && blank_after) {
        s_.set_pos(p + 1);
        face();
      } else {
        other();
      }
      s_.next_line();
    }
    short_.finish(m_, name_);
    finish_colours();
    if (m_.x.empty() && m_.triangles.empty())
      throw IoError(name_ + ": no vertices or faces found (expected 'v' and 'f' lines)");
    m_.obj_texture = std::move(t_);
    if (bad_vt_)
      m_.warnings.push_back("read " + std::to_string(bad_vt_) +
                            " texture coordinate line(s) without a finite u (and v) as 0 0 "
                            "(first at line " + std::to_string(bad_vt_line_) + ")");
    if (bad_uv_)
      m_.warnings.push_back(std::to_string(bad_uv_) +
                            " corner(s) refer to texture coordinates that do not exist (first at "
                            "line " + std::to_string(bad_uv_line_) + ": vt index " +
                            std::to_string(bad_uv_index_) + "); read without them");
    if (unknown_)
      m_.warnings.push_back("ignored " + std::to_string(unknown_) +
                            " line(s) with unknown statements (first at line " +
                            std::to_string(first_unknown_line_) + ": " + first_unknown_ + ")");
    check_nonfinite(m_, name_, nonfinite_, 1);  // OBJ numbers vertices from 1
    untangle_polygons(m_, polygons_);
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
    if (m_.x.size() >= kMaxCount) s_.fail("more than " + std::to_string(kMaxCount) + " vertices");
    if (!std::isfinite(v[0]) || !std::isfinite(v[1]) || !std::isfinite(v[2]))
      nonfinite_.add(m_.x.size(), s_.line());  // an error if a face uses it (check_nonfinite)
    m_.x.push_back(v[0]);
    m_.y.push_back(v[1]);
    m_.z.push_back(v[2]);
    // The rest of the line: r g b (the vertex-colour extension), a w, or anything else (ignored,
    // as before: it is not geometry).
    // Parsed without the scanner's errors (a word is no colour, not a failure), each value
    // ending at a blank, the line's end, a '#' ("0 0 1#c") or a line continuation.
    float c[3];
    int got = 0;
    bool clean = true;
    for (;;) {
      s_.skip_blanks();
      const char* p = s_.pos();
      if (p == s_.end() || *p == '\n' || *p == '#') break;
      const char* e = got < 3 ? s_.parse_real(p, c[got]) : nullptr;  // a 4th value: no colour
      if (!e) {
        clean = false;
        break;
      }
      s_.set_pos(e), ++got;
    }
    const bool colour = clean && got == 3 && std::isfinite(c[0]) && std::isfinite(c[1]) &&
                        std::isfinite(c[2]);
    if (colour && rgb_.empty()) rgb_.assign(3 * (m_.x.size() - 1), 0.0f);
    if (colour) {
      rgb_.insert(rgb_.end(), c, c + 3);
      ++coloured_;
    } else if (!rgb_.empty()) {
      rgb_.insert(rgb_.end(), 3, 0.0f);
    }
  }

  // Vertex colours become the attributes red, green, blue (float, as written: 0..1 by the
  // extension's convention) when every vertex has one; otherwise a warning.
  void finish_colours() {
    const std::size_t nv = m_.x.size();
    if (coloured_ == 0) return;
    if (coloured_ < nv) {
      m_.warnings.push_back("vertex colours (v x y z r g b) on " + std::to_string(coloured_) +
                            " of " + std::to_string(nv) + " vertices: not kept");
      return;
    }
    const char* names[3] = {"red", "green", "blue"};
    for (int k = 0; k < 3; ++k) {
      VertexAttribute a;
      a.name = names[k];
      a.type = ScalarType::f32;
      a.data.resize(nv * sizeof(float));
      for (std::size_t i = 0; i < nv; ++i)
        std::memcpy(a.data.data() + i * sizeof(float), &rgb_[3 * i + std::size_t(k)],
                    sizeof(float));
      m_.vertex_attributes.push_back(std::move(a));
    }
  }

  // A vt that cannot be read (no value, not a number, not finite) still takes its number, as
  // (0, 0), so the later ones keep theirs; counted in a warning: texture coordinates do not
  // shape the mesh, and a file that geometry alone reads is not refused.
  void texture_coordinate() {
    float uv[2] = {0, 0};
    bool ok = false;
    try {
      ok = s_.read_real(uv[0]);
      if (ok) s_.read_real(uv[1]);  // v is optional (0), and w is not kept
    } catch (const IoError&) {
      ok = false;
    }
    if (!ok || !std::isfinite(uv[0]) || !std::isfinite(uv[1])) {
      if (bad_vt_++ == 0) bad_vt_line_ = s_.line();
      uv[0] = uv[1] = 0;
    }
    if (t_.uv.size() / 2 >= kMaxCount)
      s_.fail("more than " + std::to_string(kMaxCount) + " texture coordinates");
    t_.uv.push_back(uv[0]);
    t_.uv.push_back(uv[1]);
  }

  // What follows the statement word on this line, without surrounding blanks.
  // The rest of a statement (its continuation lines joined, as next_line() skips them).
  std::string rest_of_line() { return s_.rest_of_statement(); }

  // One corner "v", "v/vt", "v//vn" or "v/vt/vn"; v and vt are kept (uv: kNoUv without vt).
  Index corner(Index& uv) {
    uv = kNoUv;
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
        std::int64_t t = 0;
        e = s_.parse_int(e, t);
        if (!e) s_.fail("face " + face_no() + ": malformed corner " + quote(s_.peek_word()));
        if (part == 0) uv = texture_index(t);
      }
    }
    if (!s_.token_ends(e))  // a blank, the line's end, a comment or a line continuation
      s_.fail("face " + face_no() + ": malformed corner " + quote(s_.peek_word()) +
              " (expected v, v/vt, v//vn or v/vt/vn)");
    s_.set_pos(e);
    return Index(v);
  }

  // The vt of a corner, or kNoUv (counted in a warning) for one that does not exist: texture
  // coordinates do not shape the mesh, so a file that geometry alone reads is not refused.
  Index texture_index(std::int64_t t) {
    const std::int64_t nuv = std::int64_t(t_.uv.size() / 2);
    const std::int64_t k = t > 0 ? t - 1 : nuv + t;
    if (t == 0 || k < 0 || k >= nuv) {
      if (bad_uv_++ == 0) bad_uv_line_ = s_.line(), bad_uv_index_ = t;
      return kNoUv;
    }
    return Index(k);
  }

  void face() {
    poly_.clear(), poly_uv_.clear();
    const bool track = !t_.uv.empty();  // without vt lines so far no corner can have one
    bool has_uv = false;
    while (!s_.at_eol() && *s_.pos() != '#') {  // "# ..." ends it
      Index uv = kNoUv;
      poly_.push_back(corner(uv));
      if (track) poly_uv_.push_back(uv), has_uv = has_uv || uv != kNoUv;
    }
    if (poly_.size() < 3) {  // a point or a line: no triangle (its indices were checked)
      short_.skip(faces_ + 1, poly_.size(), [&] { return "line " + std::to_string(s_.line()); });
      ++faces_;
      return;
    }
    const std::size_t before = m_.triangles.size();
    add_fan(m_.triangles, poly_.data(), poly_.size(), &polygons_, &m_, &m_.polygons);
    // Per-corner texture coordinates, from the first corner that has one on (kNoUv before);
    // the same fan.
    if (has_uv && !uv_on_) t_.corner_uv.assign(before, kNoUv), uv_on_ = true;
    if (uv_on_) add_fan(t_.corner_uv, poly_uv_.data(), poly_uv_.size());
    // A polygon's own corners' (the writer writes the polygon, not its triangles), kept from
    // the first polygon corner that has one on.
    if (poly_.size() > 3) {
      std::vector<Index>& puv = m_.polygons.corner_uv;
      if (has_uv && !polygon_uv_on_)
        puv.assign(m_.polygons.corners.size() - poly_.size(), kNoUv), polygon_uv_on_ = true;
      if (has_uv)
        puv.insert(puv.end(), poly_uv_.begin(), poly_uv_.end());
      else if (polygon_uv_on_)
        puv.resize(puv.size() + poly_.size(), kNoUv);
    }
    if (material_ != kNoMaterial && !material_on_)
      t_.face_material.assign(before / 3, kNoMaterial), material_on_ = true;
    if (material_on_) t_.face_material.resize(m_.triangles.size() / 3, material_);
    if (group_ != kNoGroup && !group_on_) t_.face_group.assign(before / 3, 0), group_on_ = true;
    if (group_on_) t_.face_group.resize(m_.triangles.size() / 3, group_);
    ++faces_;
  }

  void other() {
    const std::string_view w = s_.word();
    if (w == "usemtl") {
      const std::string name = rest_of_line();
      if (name.empty()) {
        material_ = kNoMaterial;
        return;
      }
      const auto [it, added] = material_ids_.try_emplace(name, Index(t_.materials.size()));
      if (added) t_.materials.push_back(name);
      material_ = it->second;
      return;
    }
    if (w == "mtllib") {
      if (std::string files = rest_of_line(); !files.empty()) t_.mtllib.push_back(files);
      return;
    }
    if (w == "o" || w == "g" || w == "s") {
      // The faces that follow are in this object, group or smoothing group (with the other two
      // as they were): one state of the three lines, numbered in order of first use. Faces
      // before the first are in state 0, none of the three.
      const std::size_t k = w == "o" ? 0 : w == "g" ? 1 : 2;
      const std::string rest = rest_of_line();
      if (t_.groups.empty()) t_.groups.emplace_back(), group_ids_.emplace(t_.groups[0], 0);
      std::array<std::string, 3> state = t_.groups[group_ == kNoGroup ? 0 : group_];
      state[k] = std::string(w) + (rest.empty() ? "" : " " + rest);
      const auto [it, added] = group_ids_.try_emplace(state, Index(t_.groups.size()));
      if (added) t_.groups.push_back(state);
      group_ = it->second;
      return;
    }
    static constexpr std::string_view known[] = {"vn", "vp", "l", "p", "usemap", "maplib"};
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
  ObjTexture t_;
  Index material_ = kNoMaterial;  // of the faces that follow (usemtl)
  static constexpr Index kNoGroup = Index(-1);
  Index group_ = kNoGroup;  // the o, g, s state of the faces that follow; none yet
  bool group_on_ = false;   // face_group kept from here on
  std::map<std::array<std::string, 3>, Index> group_ids_;
  bool uv_on_ = false, material_on_ = false;  // corner_uv, face_material kept from here on
  bool polygon_uv_on_ = false;                 // polygons.corner_uv kept from here on
  std::unordered_map<std::string, Index> material_ids_;
  std::size_t bad_uv_ = 0, bad_uv_line_ = 0, bad_vt_ = 0, bad_vt_line_ = 0;
  std::int64_t bad_uv_index_ = 0;
  std::vector<Index> poly_, poly_uv_;
  std::vector<PolygonSpan> polygons_;  // for untangle_polygons
  NonFinite nonfinite_;
  ShortFaces short_;
  std::vector<float> rgb_;  // 3 per vertex from the first coloured one on (0 before)
  std::size_t coloured_ = 0;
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
  static const ObjTexture kNone;
  const ObjTexture& t = m.obj_texture ? *m.obj_texture : kNone;
  for (const std::string& lib : t.mtllib) out.write("mtllib " + lib + "\n");
  // The colour extension (obj_colour): float values as they are, uchar and ushort ones scaled
  // to 0..1.
  const std::array<const VertexAttribute*, 3> rgb = obj_colour(m.attributes);
  const bool colours = rgb[0] != nullptr;
  auto colour = [&](int k, std::size_t i) {
    const VertexAttribute& a = *rgb[k];
    const double v = load_as_double(a.data.data() + i * scalar_size(a.type), a.type, false);
    return float(a.type == ScalarType::u8 ? v / 255 : a.type == ScalarType::u16 ? v / 65535 : v);
  };
  for (std::size_t i = 0; i < m.num_vertices(); ++i) {
    char* q = out.reserve(200);
    *q++ = 'v';
    *q++ = ' ';
    q = put_real(q, m.x[i]);
    *q++ = ' ';
    q = put_real(q, m.y[i]);
    *q++ = ' ';
    q = put_real(q, m.z[i]);
    if (colours)
      for (int k = 0; k < 3; ++k) *q++ = ' ', q = put_real(q, colour(k, i));
    *q++ = '\n';
    out.commit(q);
  }
  for (std::size_t k = 0; k + 1 < t.uv.size(); k += 2) {
    char* q = out.reserve(70);
    *q++ = 'v', *q++ = 't', *q++ = ' ';
    q = put_real(q, t.uv[k]);
    *q++ = ' ';
    q = put_real(q, t.uv[k + 1]);
    *q++ = '\n';
    out.commit(q);
  }
  Index material = kNoMaterial;
  const Polygons* pg = m.polygons;
  static const std::array<std::string, 3> kNoLines;
  const std::array<std::string, 3>* lines = &kNoLines;  // the o, g, s in force
  m.for_each_face([&](const Index* c, std::size_t n, std::size_t t0, std::size_t polygon) {
    // Where the face's object, group or smoothing group changes, the lines that change (the
    // reader's states only ever set a line: none goes back to empty).
    if (!t.face_group.empty() && &t.groups[t.face_group[t0]] != lines) {
      const std::array<std::string, 3>& now = t.groups[t.face_group[t0]];
      for (std::size_t k = 0; k < 3; ++k)
        if (now[k] != (*lines)[k] && !now[k].empty()) out.write(now[k] + "\n");
      lines = &now;
    }
    // A polygon's material is its first triangle's (the reader gives them all its own).
    if (!t.face_material.empty() && t.face_material[t0] != material) {
      material = t.face_material[t0];  // a bare usemtl: no material (as the reader reads it)
      out.write(material == kNoMaterial ? std::string("usemtl\n")
                                        : "usemtl " + t.materials[material] + "\n");
    }
    const Index* uv = t.corner_uv.empty() ? nullptr : &t.corner_uv[3 * t0];
    if (polygon != MeshRef::kNotPolygon)  // its own corners' texture coordinates
      uv = pg->corner_uv.empty() || !m.obj_texture ? nullptr
                                                   : pg->corner_uv.data() + pg->offsets[polygon];
    const bool with_uv = uv && std::none_of(uv, uv + n, [](Index u) { return u == kNoUv; });
    char* q = out.reserve(80);  // 'f', three corners (at most 22 bytes each), the line break
    *q++ = 'f';
    for (std::size_t k = 0; k < n; ++k) {
      if (k && k % 3 == 0) out.commit(q), q = out.reserve(80);
      *q++ = ' ';
      q = put_uint(q, std::uint64_t(c[k]) + 1);
      if (with_uv) *q++ = '/', q = put_uint(q, std::uint64_t(uv[k]) + 1);
    }
    *q++ = '\n';
    out.commit(q);
  });
}

}  // namespace psm::io::detail

namespace psm::io {

std::array<const VertexAttribute*, 3> obj_colour(const std::vector<VertexAttribute>& attributes) {
  static const char* const names[3] = {"red", "green", "blue"};
  std::array<const VertexAttribute*, 3> rgb{};
  for (const VertexAttribute& a : attributes)
    for (int k = 0; k < 3; ++k)
      if (a.name == names[k] && obj_colour_type(a.type)) rgb[std::size_t(k)] = &a;
  if (!rgb[0] || !rgb[1] || !rgb[2]) rgb = {};
  return rgb;
}

}  // namespace psm::io
