// PLY (Turk 1994) reader and writer: ASCII, binary little- and big-endian, every scalar type
// and list count type. The vertex element gives x, y, z plus any other scalar property as a
// VertexAttribute (kept byte-exact for writing back); the face element's vertex_indices list is
// triangulated (fans, ear clipping where a fan folds: untangle_polygons), or without a face
// element a tristrips element's strips; every other property and element is skipped by walking
// its records.
//
// Speed: binary records of fixed size are read column by column with a loop per (type, byte
// order), and the common layouts (x y z float; uchar count + int indices) have their own loops.
// Every declared count is checked against the bytes that follow before anything is allocated.
#include "io/detail/common.hpp"
#include "io/detail/text_scanner.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <atomic>
#include <bit>
#include <cstring>
#include <cmath>
#include <limits>
#include <string_view>

namespace psm::io::detail {

// The writer's own header comment, which the reader does not keep (a PLY read and written
// again would otherwise gain one each time).
constexpr std::string_view kWriterComment = "comment written by psm";
namespace {

enum class Encoding { ascii, binary_le, binary_be };

struct Property {
  std::string name;
  ScalarType type = ScalarType::f32;  ///< value type, or the item type of a list
  bool list = false;
  ScalarType count_type = ScalarType::u8;
};

struct Element {
  std::string name;
  std::uint64_t count = 0;
  std::vector<Property> props;
  std::size_t line = 0;

  bool fixed() const {
    return std::none_of(props.begin(), props.end(), [](const Property& p) { return p.list; });
  }
  /// Bytes of a binary record with every list empty (its exact size when fixed()).
  std::size_t min_record_size() const {
    std::size_t s = 0;
    for (const auto& p : props) s += scalar_size(p.list ? p.count_type : p.type);
    return s;
  }
  /// The fewest bytes a record takes, for checking counts against the file size, with
  /// `corners` items in list `index_list` (0: the fewest of any record; 3: of a triangle) and
  /// every other list empty; an ASCII value takes at least a digit and a separator.
  std::size_t min_valid_size(bool ascii, int index_list = -1, std::size_t corners = 0) const {
    std::size_t s = 0;
    for (std::size_t k = 0; k < props.size(); ++k) {
      const Property& p = props[k];
      const std::size_t items = int(k) == index_list ? corners : 0;
      s += ascii ? 2 * (1 + items)
                 : scalar_size(p.list ? p.count_type : p.type) + items * scalar_size(p.type);
    }
    return s;
  }
  int find(std::string_view n) const {
    for (std::size_t i = 0; i < props.size(); ++i)
      if (props[i].name == n) return int(i);
    return -1;
  }
};

bool parse_type(std::string_view w, ScalarType& t) {
  static constexpr std::pair<std::string_view, ScalarType> names[] = {
      {"char", ScalarType::i8},     {"int8", ScalarType::i8},     {"uchar", ScalarType::u8},
      {"uint8", ScalarType::u8},    {"short", ScalarType::i16},   {"int16", ScalarType::i16},
      {"ushort", ScalarType::u16},  {"uint16", ScalarType::u16},  {"int", ScalarType::i32},
      {"int32", ScalarType::i32},   {"uint", ScalarType::u32},    {"uint32", ScalarType::u32},
      {"float", ScalarType::f32},   {"float32", ScalarType::f32}, {"double", ScalarType::f64},
      {"float64", ScalarType::f64}};
  for (const auto& [n, s] : names)
    if (n == w) {
      t = s;
      return true;
    }
  return false;
}

// Role of a vertex property: a coordinate, the k-th attribute, or skipped (a list).
constexpr int kSkip = -1;
constexpr int kAttr0 = 3;
/// Records per parallel range of the binary fast paths (each range writes only its own slots).
constexpr std::size_t kParallelGrain = std::size_t(1) << 16;

class PlyReader {
public:
  PlyReader(Span<const std::byte> bytes, const std::string& name)
      : name_(name),
        begin_(reinterpret_cast<const char*>(bytes.data())),
        end_(begin_ + bytes.size()),
        s_(begin_, end_, name_) {}

  MeshData read() {
    parse_header();
    const Element* vertex = nullptr;
    const Element* face = nullptr;
    for (const auto& e : elements_) {
      if (e.name == "vertex") vertex = &e;
      if (e.name == "face") face = &e;
    }
    // Triangle strips (older Stanford and Cyberware scans): a "tristrips" element whose index
    // list holds strips separated by -1, read when there is no face element.
    for (const auto& e : elements_)
      if (!face && e.name == "tristrips") face = &e, strips_ = true;
    if (!vertex) throw IoError(name_ + ": the header has no 'vertex' element");
    nv_ = vertex->count;
    if (!face && nv_ > 0)
      throw IoError(name_ + ": the header has no 'face' element: " + std::to_string(nv_) +
                    " points but no faces (a point cloud, not a mesh)");
    find_vertex_roles(*vertex);
    if (face) find_index_list(*face);
    check_counts();
    setup_vertex(*vertex);
    if (face) setup_face(*face);
    const bool ascii = enc_ == Encoding::ascii;
    for (const auto& e : elements_) {
      if (&e == vertex) {
        if (ascii) ascii_vertices(e);
        else binary_vertices(e);
      } else if (&e == face) {
        if (ascii) ascii_faces(e);
        else binary_faces(e);
      } else {
        if (ascii) ascii_skip(e);
        else binary_skip(e);
      }
    }
    const char* rest = ascii ? (s_.skip_space(), s_.pos()) : p_;
    if (rest != end_)
      m_.warnings.push_back(std::to_string(end_ - rest) + " bytes after the last element ignored");
    short_.finish(m_, name_);
    check_nonfinite(m_, name_, nonfinite_);
    untangle_polygons(m_, polygons_);
    finish_mesh(m_, name_);
    return std::move(m_);
  }

private:
  // ---- header ---------------------------------------------------------------------------

  void parse_header() {
    if (s_.word() != "ply" || !s_.at_eol())
      s_.fail("not a PLY file: expected 'ply' on the first line, found " + quote(s_.peek_word()));
    s_.next_line();
    bool have_format = false;
    for (;;) {
      if (s_.at_end()) s_.fail("the header ends without 'end_header'");
      const std::string_view kw = s_.word();
      if (kw == "comment" || kw == "obj_info") {  // kept for a PLY output
        const std::string_view text = s_.rest_of_line();
        std::string line = std::string(kw) + (text.empty() ? "" : " ") + std::string(text);
        if (line != kWriterComment) m_.ply_comments.push_back(std::move(line));  // not psm's own
        s_.next_line();
        continue;
      }
      if (kw.empty()) {
        s_.next_line();
        continue;
      }
      if (kw == "format") {
        const std::string_view f = s_.word();
        if (f == "ascii") enc_ = Encoding::ascii;
        else if (f == "binary_little_endian") enc_ = Encoding::binary_le;
        else if (f == "binary_big_endian") enc_ = Encoding::binary_be;
        else s_.fail("unknown format " + quote(f) +
                     " (expected ascii, binary_little_endian or binary_big_endian)");
        s_.word();  // version: 1.0 is the only one there is
        have_format = true;
      } else if (kw == "element") {
        Element e;
        e.name = std::string(s_.word());
        e.line = s_.line();
        std::int64_t n = 0;
        if (e.name.empty() || !s_.read_int(n) || n < 0)
          s_.fail("expected 'element <name> <count>' with a count >= 0");
        e.count = std::uint64_t(n);
        for (const auto& o : elements_)
          if (o.name == e.name) s_.fail("element '" + e.name + "' is declared twice");
        elements_.push_back(std::move(e));
      } else if (kw == "property") {
        if (elements_.empty()) s_.fail("'property' before any 'element'");
        parse_property(elements_.back());
      } else if (kw == "end_header") {
        if (!s_.at_eol()) s_.fail("unexpected " + quote(s_.peek_word()) + " after end_header");
        s_.next_line();
        break;
      } else {
        s_.fail("unknown header keyword " + quote(kw) +
                " (expected format, comment, element, property or end_header)");
      }
      if (!s_.at_eol()) s_.fail("unexpected " + quote(s_.peek_word()) + " at the end of the line");
      s_.next_line();
    }
    if (!have_format) s_.fail("the header has no 'format' line");
    p_ = s_.pos();
  }

  // Counts against the size of the body, before any allocation (the last ASCII record may
  // lack its newline, hence the spare byte).
  void check_counts() {
    const bool ascii = enc_ == Encoding::ascii;
    std::uint64_t budget = std::uint64_t(end_ - p_) + (ascii ? 1 : 0);
    for (const auto& e : elements_) {
      const std::uint64_t min = e.min_valid_size(ascii);
      check_count(e.count, min, budget, "'" + e.name + "' elements",
                  name_ + ": line " + std::to_string(e.line));
      budget -= e.count * min;
    }
  }

  void parse_property(Element& e) {
    Property p;
    std::string_view w = s_.word();
    if (w == "list") {
      p.list = true;
      const std::string_view c = s_.word();
      if (!parse_type(c, p.count_type) || !is_integer(p.count_type))
        s_.fail("list count type " + quote(c) + " is not an integer type");
      w = s_.word();
    }
    if (!parse_type(w, p.type)) s_.fail("unknown property type " + quote(w));
    p.name = std::string(s_.word());
    if (p.name.empty()) s_.fail("property without a name");
    // Control bytes cannot be written back (write_mesh refuses them in attribute names).
    for (const char c : p.name)
      if (static_cast<unsigned char>(c) < 0x20 || c == 0x7f)
        s_.fail("property name " + quote(p.name) + " contains a control character");
    if (e.find(p.name) >= 0)
      s_.fail("property '" + p.name + "' is declared twice in element '" + e.name + "'");
    e.props.push_back(std::move(p));
  }

  void find_vertex_roles(const Element& e) {
    role_.assign(e.props.size(), kSkip);
    const char* xyz[3] = {"x", "y", "z"};
    for (int c = 0; c < 3; ++c) {
      const int k = e.find(xyz[c]);
      if (k < 0 || e.props[std::size_t(k)].list)
        throw IoError(name_ + ": line " + std::to_string(e.line) +
                      ": the vertex element has no scalar property '" + xyz[c] + "'");
      role_[std::size_t(k)] = c;
    }
  }

  void setup_vertex(const Element& e) {
    std::string dropped;
    for (std::size_t k = 0; k < e.props.size(); ++k) {
      const Property& p = e.props[k];
      if (role_[k] != kSkip) continue;
      if (p.list) {
        dropped += (dropped.empty() ? "" : ", ") + p.name;
        continue;
      }
      role_[k] = kAttr0 + int(m_.vertex_attributes.size());
      VertexAttribute a;
      a.name = p.name;
      a.type = p.type;
      resize_fresh(a.data, nv_ * scalar_size(p.type));
      m_.vertex_attributes.push_back(std::move(a));
    }
    if (!dropped.empty())
      m_.warnings.push_back("vertex list properties ignored: " + dropped);
    // Reserved on huge-page-advised storage (detail/memory.hpp); the vertex reader sizes them.
    reserve_fresh(m_.x, nv_);
    reserve_fresh(m_.y, nv_);
    reserve_fresh(m_.z, nv_);
  }

  void find_index_list(const Element& e) {
    index_prop_ = -1;
    int lists = 0, last_list = -1;
    for (std::size_t k = 0; k < e.props.size(); ++k) {
      const Property& p = e.props[k];
      if (p.list) ++lists, last_list = int(k);
      if (p.list && (p.name == "vertex_indices" || p.name == "vertex_index") && index_prop_ < 0)
        index_prop_ = int(k);
    }
    if (index_prop_ < 0 && lists == 1) index_prop_ = last_list;  // a lone list, named otherwise
    if (index_prop_ < 0)
      throw IoError(name_ + ": line " + std::to_string(e.line) + ": the " + e.name +
                    " element has no 'vertex_indices' list property");
    const Property& ip = e.props[std::size_t(index_prop_)];
    if (!is_integer(ip.type))
      throw IoError(name_ + ": line " + std::to_string(e.line) + ": face list '" + ip.name +
                    "' holds " + scalar_name(ip.type) + " values; expected an integer type");
  }

  void setup_face(const Element& e) {
    std::string ignored;
    for (std::size_t k = 0; k < e.props.size(); ++k)
      if (int(k) != index_prop_) ignored += (ignored.empty() ? "" : ", ") + e.props[k].name;
    if (!ignored.empty()) m_.warnings.push_back("face properties ignored: " + ignored);
    // 3 corners per face is the usual case; polygons grow the array as they come. No more
    // triangles than the body has room for (the count was checked against empty faces).
    const bool ascii = enc_ == Encoding::ascii;
    const std::uint64_t body = std::uint64_t(end_ - p_) + (ascii ? 1 : 0);
    reserve_fresh(m_.triangles,
                  3 * triangles_to_reserve(e.count, e.min_valid_size(ascii, index_prop_, 3), body));
  }

  // ---- binary ---------------------------------------------------------------------------

  bool swap() const { return (enc_ == Encoding::binary_be) == kHostLittle; }
  std::string at(const char* p) const {
    return name_ + ": byte " + std::to_string(std::size_t(p - begin_));
  }
  void need(const char* p, std::size_t n, const Element& e, std::uint64_t i) const {
    if (std::size_t(end_ - p) < n)
      throw IoError(at(p) + ": the file ends inside " + e.name + " " + std::to_string(i) +
                    " of " + std::to_string(e.count) + " (expected " + std::to_string(n) +
                    " more bytes, found " + std::to_string(std::size_t(end_ - p)) + ")");
  }
  const std::byte* bp(const char* p) const { return reinterpret_cast<const std::byte*>(p); }

  template <class T>
  static void gather(const std::byte* src, std::size_t stride, std::size_t n, bool swap,
                     Real* out) {
    for (std::size_t i = 0; i < n; ++i) out[i] = Real(load<T>(src + i * stride, swap));
  }
  static void gather_real(const std::byte* src, std::size_t stride, std::size_t n, ScalarType t,
                          bool swap, Real* out) {
    switch (t) {
      case ScalarType::i8: return gather<std::int8_t>(src, stride, n, swap, out);
      case ScalarType::u8: return gather<std::uint8_t>(src, stride, n, swap, out);
      case ScalarType::i16: return gather<std::int16_t>(src, stride, n, swap, out);
      case ScalarType::u16: return gather<std::uint16_t>(src, stride, n, swap, out);
      case ScalarType::i32: return gather<std::int32_t>(src, stride, n, swap, out);
      case ScalarType::u32: return gather<std::uint32_t>(src, stride, n, swap, out);
      case ScalarType::f32: return gather<float>(src, stride, n, swap, out);
      case ScalarType::f64: return gather<double>(src, stride, n, swap, out);
    }
  }
  // Attribute values keep their type; only the byte order becomes the host's.
  template <std::size_t S>
  static void gather_bytes(const std::byte* src, std::size_t stride, std::size_t n, bool swap,
                           std::byte* out) {
    for (std::size_t i = 0; i < n; ++i) {
      const std::byte* s = src + i * stride;
      std::byte* d = out + i * S;
      if (swap)
        for (std::size_t b = 0; b < S; ++b) d[b] = s[S - 1 - b];
      else
        std::memcpy(d, s, S);
    }
  }
  static void gather_attr(const std::byte* src, std::size_t stride, std::size_t n, std::size_t size,
                          bool swap, std::byte* out) {
    switch (size) {
      case 1: return gather_bytes<1>(src, stride, n, false, out);
      case 2: return gather_bytes<2>(src, stride, n, swap, out);
      case 4: return gather_bytes<4>(src, stride, n, swap, out);
      default: return gather_bytes<8>(src, stride, n, swap, out);
    }
  }

  void size_vertices() {
    m_.x.resize(nv_);
    m_.y.resize(nv_);
    m_.z.resize(nv_);
  }

  void binary_vertices(const Element& e) {
    const bool sw = swap();
    if (e.fixed()) {
      const std::size_t rs = e.min_record_size();
      need(p_, nv_ * rs, e, 0);  // checked with the header already; cheap to restate
      const std::byte* base = bp(p_);
      const bool plain = e.props.size() == 3 && role_[0] == 0 && role_[1] == 1 && role_[2] == 2 &&
                         std::all_of(e.props.begin(), e.props.end(), [](const Property& p) {
                           return p.type == ScalarType::f32;
                         });
      if (plain && !sw) {
        // The layout of scans (x y z float, host order): plain stores over parallel ranges
        // (fixed-size records: every range knows where its input starts), the finiteness test
        // folded in (an exponent of all ones is Inf or NaN). The serial pass below, which lists
        // the non-finite vertices in order (the same list for any thread count), only runs when
        // there is one.
        size_vertices();
        Real* X = m_.x.data();
        Real* Y = m_.y.data();
        Real* Z = m_.z.data();
        std::atomic<bool> non_finite{false};
        tbb::parallel_for(tbb::blocked_range<std::size_t>(0, nv_, kParallelGrain),
                          [&](const tbb::blocked_range<std::size_t>& r) {
          std::uint32_t bad = 0;
          for (std::size_t i = r.begin(); i != r.end(); ++i) {
            std::uint32_t u[3];
            std::memcpy(u, base + 12 * i, 12);
            bad |= std::uint32_t((u[0] & 0x7f800000u) == 0x7f800000u) |
                   std::uint32_t((u[1] & 0x7f800000u) == 0x7f800000u) |
                   std::uint32_t((u[2] & 0x7f800000u) == 0x7f800000u);
            X[i] = std::bit_cast<float>(u[0]);
            Y[i] = std::bit_cast<float>(u[1]);
            Z[i] = std::bit_cast<float>(u[2]);
          }
          if (bad) non_finite.store(true, std::memory_order_relaxed);
        });
        if (!non_finite.load()) {
          p_ += nv_ * rs;
          return;
        }
      } else {
        size_vertices();
        Real* out[3] = {m_.x.data(), m_.y.data(), m_.z.data()};
        std::size_t off = 0;
        for (std::size_t k = 0; k < e.props.size(); ++k) {
          const Property& p = e.props[k];
          const int r = role_[k];
          if (r >= 0 && r < 3) gather_real(base + off, rs, nv_, p.type, sw, out[r]);
          if (r >= kAttr0) {
            auto& a = m_.vertex_attributes[std::size_t(r - kAttr0)];
            gather_attr(base + off, rs, nv_, scalar_size(p.type), sw, a.data.data());
          }
          off += scalar_size(p.type);
        }
      }
      p_ += nv_ * rs;
      nonfinite_.unit = "byte";
      for (std::size_t i = 0; i < nv_; ++i)
        if (!finite(i))
          nonfinite_.add(i, std::size_t(reinterpret_cast<const char*>(base) + i * rs - begin_));
      return;
    }
    // Records with a list (rare for vertices): walk each one.
    nonfinite_.unit = "byte";
    size_vertices();
    Real* out[3] = {m_.x.data(), m_.y.data(), m_.z.data()};
    for (std::size_t i = 0; i < nv_; ++i) {
      const char* rec = p_;
      for (std::size_t k = 0; k < e.props.size(); ++k) {
        const Property& p = e.props[k];
        if (p.list) {
          skip_list(p, e, i);
          continue;
        }
        const std::size_t size = scalar_size(p.type);
        need(p_, size, e, i);
        const int r = role_[k];
        if (r >= 0 && r < 3) out[r][i] = Real(load_as_double(bp(p_), p.type, sw));
        if (r >= kAttr0) {
          auto& a = m_.vertex_attributes[std::size_t(r - kAttr0)];
          gather_attr(bp(p_), size, 1, size, sw, a.data.data() + i * size);
        }
        p_ += size;
      }
      if (!finite(i)) nonfinite_.add(i, std::size_t(rec - begin_));
    }
  }

  bool finite(std::size_t i) const {
    return std::isfinite(m_.x[i]) && std::isfinite(m_.y[i]) && std::isfinite(m_.z[i]);
  }

  std::uint64_t list_count(const Property& p, const Element& e, std::uint64_t i) {
    const std::size_t cs = scalar_size(p.count_type);
    need(p_, cs, e, i);
    const std::int64_t n = load_as_int(bp(p_), p.count_type, swap());
    if (n < 0)
      throw IoError(at(p_) + ": " + e.name + " " + std::to_string(i) + ": list '" + p.name +
                    "' has count " + std::to_string(n) + "; expected a count >= 0");
    p_ += cs;
    return std::uint64_t(n);
  }
  void skip_list(const Property& p, const Element& e, std::uint64_t i) {
    const std::uint64_t n = list_count(p, e, i);
    const std::size_t size = scalar_size(p.type);
    need(p_, std::size_t(n * size), e, i);  // n < 2^32: no overflow
    p_ += n * size;
  }

  // The triangles of the strips in poly_ (runs of indices between kRestart): triangle t of a
  // run is (v_t, v_t+1, v_t+2), every second one reversed so that all keep the strip's
  // orientation; the degenerate ones that join strips (a repeated index) are skipped silently,
  // as strips are made with them.
  void add_strips() {
    std::size_t run = 0;  // position in the current strip
    for (std::size_t c = 0; c < poly_.size(); ++c) {
      if (poly_[c] == kRestart) {
        run = 0;
        continue;
      }
      if (++run < 3) continue;
      const Index a = poly_[c - 2], b = poly_[c - 1], d = poly_[c];
      if (a == b || b == d || a == d) continue;
      const bool odd = (run - 3) % 2 == 1;
      m_.triangles.insert(m_.triangles.end(), {odd ? b : a, odd ? a : b, d});
    }
  }

  [[noreturn]] void bad_index(const char* where, std::uint64_t f, std::int64_t v) const {
    throw IoError(where + (": face " + std::to_string(f)) + " has vertex index " +
                  std::to_string(v) + "; expected 0 to " + std::to_string(nv_) + " - 1");
  }

  // A face's index list (the count already read): n indices of type t, fan-triangulated.
  void binary_polygon(const Property& p, const Element& e, std::uint64_t f, std::uint64_t n,
                      const char* rec) {
    const std::size_t size = scalar_size(p.type);
    need(p_, std::size_t(n * size), e, f);  // n < 2^32: no overflow
    poly_.resize(std::size_t(n));
    for (std::size_t c = 0; c < n; ++c) {
      const std::int64_t v = load_as_int(bp(p_ + c * size), p.type, swap());
      if (strips_ && (v == -1 || (p.type == ScalarType::u32 && v == 0xFFFFFFFF))) {  // ends one
        poly_[c] = kRestart;
        continue;
      }
      if (v < 0 || std::uint64_t(v) >= nv_) bad_index(at(rec).c_str(), f, v);
      poly_[c] = Index(v);
    }
    p_ += n * size;
    if (strips_)
      add_strips();
    else if (n < 3)  // a point or a line: no triangle
      short_.skip(f, n, [&] { return "byte " + std::to_string(std::size_t(rec - begin_)); });
    else
      add_fan(m_.triangles, poly_.data(), poly_.size(), &polygons_,
              m_.x.size() == nv_ ? &m_ : nullptr, &m_.polygons);
  }

  void binary_faces(const Element& e) {
    const Property& ip = e.props[std::size_t(index_prop_)];
    const bool sw = swap();
    auto& tri = m_.triangles;
    if (!strips_ && e.props.size() == 1 && ip.count_type == ScalarType::u8 &&
        (ip.type == ScalarType::i32 || ip.type == ScalarType::u32)) {
      // The usual layout: uchar count, then 32-bit indices; triangles take the short path,
      // with the cursor in a local so the loop stays in registers. A negative int index
      // becomes >= 2^31 as unsigned, so one comparison rejects both.
      const char* p = p_;
      const std::uint64_t nv = nv_;
      // A file of triangles only is a table of 13-byte records: parsed over parallel ranges
      // with plain stores into the array sized for them. Anything else in it (a polygon, an
      // index out of range, a short file) sends the whole element to the serial loop below,
      // which handles polygons and names the first error.
      const std::size_t t0 = tri.size();
      if (p <= end_ && std::uint64_t(end_ - p) / 13 >= e.count) {
        tri.resize(t0 + std::size_t(3 * e.count));  // capacity reserved by setup_face
        Index* T = tri.data() + t0;
        std::atomic<bool> irregular{false};
        tbb::parallel_for(tbb::blocked_range<std::uint64_t>(0, e.count, kParallelGrain),
                          [&](const tbb::blocked_range<std::uint64_t>& r) {
          std::uint32_t bad = 0;
          for (std::uint64_t g = r.begin(); g != r.end(); ++g) {
            const char* q = p + 13 * g;
            const std::uint32_t a = load<std::uint32_t>(bp(q + 1), sw);
            const std::uint32_t b = load<std::uint32_t>(bp(q + 5), sw);
            const std::uint32_t c = load<std::uint32_t>(bp(q + 9), sw);
            bad |= std::uint32_t(*q != 3) | std::uint32_t(a >= nv) | std::uint32_t(b >= nv) |
                   std::uint32_t(c >= nv);
            T[3 * g] = a, T[3 * g + 1] = b, T[3 * g + 2] = c;
          }
          if (bad) irregular.store(true, std::memory_order_relaxed);
        });
        if (!irregular.load()) {
          p_ = p + 13 * e.count;
          return;
        }
        tri.resize(t0);
      }
      for (std::uint64_t f = 0; f < e.count; ++f) {
        prefetch_ahead(p);
        if (end_ - p >= 13 && *p == 3) {
          const std::uint32_t a = load<std::uint32_t>(bp(p + 1), sw);
          const std::uint32_t b = load<std::uint32_t>(bp(p + 5), sw);
          const std::uint32_t c = load<std::uint32_t>(bp(p + 9), sw);
          if ((a >= nv) | (b >= nv) | (c >= nv)) {
            const std::uint32_t bad = a >= nv ? a : b >= nv ? b : c;
            bad_index(at(p).c_str(), f,
                      ip.type == ScalarType::i32 ? std::int64_t(std::int32_t(bad)) : bad);
          }
          tri.push_back(a);
          tri.push_back(b);
          tri.push_back(c);
          p += 13;
        } else {
          p_ = p;
          need(p_, 1, e, f);
          const unsigned n = static_cast<unsigned char>(*p_);
          ++p_;
          binary_polygon(ip, e, f, n, p);
          p = p_;
        }
      }
      p_ = p;
      return;
    }
    for (std::uint64_t f = 0; f < e.count; ++f) {
      const char* rec = p_;
      for (std::size_t k = 0; k < e.props.size(); ++k) {
        const Property& p = e.props[k];
        if (int(k) == index_prop_) {
          binary_polygon(p, e, f, list_count(p, e, f), rec);
        } else if (p.list) {
          skip_list(p, e, f);
        } else {
          need(p_, scalar_size(p.type), e, f);
          p_ += scalar_size(p.type);
        }
      }
    }
  }

  void binary_skip(const Element& e) {
    if (e.fixed()) {
      // The header's check counts every element at its smallest: an element of lists before
      // this one may have taken more, so the records are checked here (found by the fuzzer: a
      // skip past the end of the file, then a face element read beyond it).
      const std::size_t size = e.min_record_size(), have = std::size_t(end_ - p_);
      if (size > 0 && have / size < e.count) need(p_ + have / size * size, size, e, have / size);
      p_ += e.count * size;
      return;
    }
    for (std::uint64_t i = 0; i < e.count; ++i)
      for (const auto& p : e.props) {
        if (p.list) {
          skip_list(p, e, i);
        } else {
          need(p_, scalar_size(p.type), e, i);
          p_ += scalar_size(p.type);
        }
      }
  }

  // ---- ASCII ----------------------------------------------------------------------------

  void start_record(const Element& e, std::uint64_t i) {
    if (!s_.skip_empty_lines())
      s_.fail("the file ends after " + std::to_string(i) + " of " + std::to_string(e.count) +
              " '" + e.name + "' elements");
  }
  void end_record(const Element& e, std::uint64_t i) {
    if (!s_.at_eol())
      s_.fail(e.name + " " + std::to_string(i) + ": expected the end of the line after " +
              std::to_string(e.props.size()) + " properties, found " + quote(s_.peek_word()));
    s_.next_line();
  }
  [[noreturn]] void missing(const Element& e, std::uint64_t i, std::size_t k) {
    if (e.fixed())
      s_.fail(e.name + " " + std::to_string(i) + ": expected " + std::to_string(e.props.size()) +
              " values, got " + std::to_string(k));
    s_.fail(e.name + " " + std::to_string(i) + ": expected a value for property '" +
            e.props[k].name + "', got the end of the line");
  }

  std::int64_t ascii_int(const Element& e, std::uint64_t i, std::size_t k, ScalarType t) {
    std::int64_t v = 0;
    if (!s_.read_int(v)) missing(e, i, k);
    std::int64_t lo = 0, hi = 0;
    switch (t) {
      case ScalarType::i8: lo = INT8_MIN, hi = INT8_MAX; break;
      case ScalarType::u8: hi = UINT8_MAX; break;
      case ScalarType::i16: lo = INT16_MIN, hi = INT16_MAX; break;
      case ScalarType::u16: hi = UINT16_MAX; break;
      case ScalarType::i32: lo = INT32_MIN, hi = INT32_MAX; break;
      default: hi = UINT32_MAX; break;
    }
    if (v < lo || v > hi)
      s_.fail(e.name + " " + std::to_string(i) + ": value " + std::to_string(v) +
              " of property '" + e.props[k].name + "' does not fit its type " + scalar_name(t));
    return v;
  }
  Real ascii_coordinate(const Element& e, std::uint64_t i, std::size_t k) {
    const ScalarType t = e.props[k].type;
    if (t == ScalarType::f32) {
      float v;
      if (!s_.read_real(v)) missing(e, i, k);
      return v;
    }
    if (t == ScalarType::f64) {
      double v;
      if (!s_.read_real(v)) missing(e, i, k);
      return Real(v);
    }
    return Real(ascii_int(e, i, k, t));
  }
  template <class T>
  void store(std::byte* d, T v) {
    std::memcpy(d, &v, sizeof(T));
  }
  void ascii_attribute(const Element& e, std::uint64_t i, std::size_t k, VertexAttribute& a) {
    std::byte* d = a.data.data() + i * scalar_size(a.type);
    switch (a.type) {
      case ScalarType::f32: {
        float v;
        if (!s_.read_real(v)) missing(e, i, k);
        return store(d, v);
      }
      case ScalarType::f64: {
        double v;
        if (!s_.read_real(v)) missing(e, i, k);
        return store(d, v);
      }
      case ScalarType::i8: return store(d, std::int8_t(ascii_int(e, i, k, a.type)));
      case ScalarType::u8: return store(d, std::uint8_t(ascii_int(e, i, k, a.type)));
      case ScalarType::i16: return store(d, std::int16_t(ascii_int(e, i, k, a.type)));
      case ScalarType::u16: return store(d, std::uint16_t(ascii_int(e, i, k, a.type)));
      case ScalarType::i32: return store(d, std::int32_t(ascii_int(e, i, k, a.type)));
      case ScalarType::u32: return store(d, std::uint32_t(ascii_int(e, i, k, a.type)));
    }
  }
  // Skips one scalar value (checked to be a number).
  void ascii_skip_value(const Element& e, std::uint64_t i, std::size_t k) {
    double v;
    if (!s_.read_real(v)) missing(e, i, k);
  }
  std::uint64_t ascii_count(const Element& e, std::uint64_t i, std::size_t k) {
    const std::int64_t n = ascii_int(e, i, k, e.props[k].count_type);
    if (n < 0)
      s_.fail(e.name + " " + std::to_string(i) + ": list '" + e.props[k].name + "' has count " +
              std::to_string(n) + "; expected a count >= 0");
    return std::uint64_t(n);
  }
  void ascii_skip_list(const Element& e, std::uint64_t i, std::size_t k) {
    const std::uint64_t n = ascii_count(e, i, k);
    for (std::uint64_t c = 0; c < n; ++c) {
      double v;
      if (!s_.read_real(v))
        s_.fail(e.name + " " + std::to_string(i) + ": list '" + e.props[k].name + "' expected " +
                std::to_string(n) + " values, got " + std::to_string(c));
    }
  }

  void ascii_vertices(const Element& e) {
    size_vertices();
    Real* out[3] = {m_.x.data(), m_.y.data(), m_.z.data()};
    for (std::uint64_t i = 0; i < nv_; ++i) {
      start_record(e, i);
      for (std::size_t k = 0; k < e.props.size(); ++k) {
        const int r = role_[k];
        if (r >= 0 && r < 3) {
          out[r][i] = ascii_coordinate(e, i, k);
        } else if (r >= kAttr0) {
          ascii_attribute(e, i, k, m_.vertex_attributes[std::size_t(r - kAttr0)]);
        } else {
          ascii_skip_list(e, i, k);
        }
      }
      if (!finite(i)) nonfinite_.add(i, s_.line());  // an error if a face uses it
      end_record(e, i);
    }
  }

  void ascii_faces(const Element& e) {
    for (std::uint64_t f = 0; f < e.count; ++f) {
      start_record(e, f);
      for (std::size_t k = 0; k < e.props.size(); ++k) {
        const Property& p = e.props[k];
        if (int(k) != index_prop_) {
          p.list ? ascii_skip_list(e, f, k) : ascii_skip_value(e, f, k);
          continue;
        }
        const std::uint64_t n = ascii_count(e, f, k);
        auto where = [&] { return name_ + ": line " + std::to_string(s_.line()); };
        poly_.clear();
        for (std::uint64_t c = 0; c < n; ++c) {
          std::int64_t v = 0;
          if (!s_.read_int(v))
            s_.fail("face " + std::to_string(f) + ": expected " + std::to_string(n) +
                    " vertex indices, got " + std::to_string(c));
          if (strips_ && v == -1) {  // a strip ends
            poly_.push_back(kRestart);
            continue;
          }
          if (v < 0 || std::uint64_t(v) >= nv_) bad_index(where().c_str(), f, v);
          poly_.push_back(Index(v));
        }
        if (strips_)
          add_strips();
        else if (n < 3)  // a point or a line: no triangle
          short_.skip(f, n, [&] { return "line " + std::to_string(s_.line()); });
        else
          add_fan(m_.triangles, poly_.data(), poly_.size(), &polygons_,
                  m_.x.size() == nv_ ? &m_ : nullptr, &m_.polygons);
      }
      end_record(e, f);
    }
  }

  void ascii_skip(const Element& e) {
    if (e.props.empty()) return;  // records without values take no text
    for (std::uint64_t i = 0; i < e.count; ++i) {
      start_record(e, i);
      for (std::size_t k = 0; k < e.props.size(); ++k)
        e.props[k].list ? ascii_skip_list(e, i, k) : ascii_skip_value(e, i, k);
      end_record(e, i);
    }
  }

  const std::string& name_;
  const char* begin_;
  const char* end_;
  TextScanner s_;
  const char* p_ = nullptr;  // binary cursor
  Encoding enc_ = Encoding::ascii;
  std::vector<Element> elements_;
  std::vector<int> role_;  // per vertex property
  int index_prop_ = -1;
  std::size_t nv_ = 0;
  std::vector<Index> poly_;
  std::vector<PolygonSpan> polygons_;  // for untangle_polygons
  NonFinite nonfinite_;  // vertices read with a non-finite coordinate (check_nonfinite)
  ShortFaces short_;
  bool strips_ = false;                        // the face element is "tristrips"
  static constexpr Index kRestart = Index(-1);  // a strip's -1 in poly_ (never a vertex index)
  MeshData m_;

};

}  // namespace

MeshData read_ply(Span<const std::byte> bytes, const std::string& name) {
  PlyReader r(bytes, name);
  return r.read();
}

// ---- writer -----------------------------------------------------------------------------

namespace {

template <class T>
char* put_le(char* q, T v) {
  if constexpr (!kHostLittle) v = byteswap_value(v);
  std::memcpy(q, &v, sizeof(T));
  return q + sizeof(T);
}

char* put_ascii_value(char* q, const std::byte* src, ScalarType t) {
  switch (t) {
    case ScalarType::i8: return put_int(q, load<std::int8_t>(src, false));
    case ScalarType::u8: return put_uint(q, load<std::uint8_t>(src, false));
    case ScalarType::i16: return put_int(q, load<std::int16_t>(src, false));
    case ScalarType::u16: return put_uint(q, load<std::uint16_t>(src, false));
    case ScalarType::i32: return put_int(q, load<std::int32_t>(src, false));
    case ScalarType::u32: return put_uint(q, load<std::uint32_t>(src, false));
    case ScalarType::f32: return put_real(q, load<float>(src, false));
    case ScalarType::f64: return put_real(q, load<double>(src, false));
  }
  return q;
}

}  // namespace

void write_ply(ByteSink& out, const MeshRef& m, bool ascii) {
  const std::size_t nv = m.num_vertices(), nf = m.num_faces();
  // int indices are what most readers expect; uint only when int cannot hold them.
  const bool uint_index = nv > std::size_t(std::numeric_limits<std::int32_t>::max());
  std::string h = "ply\nformat ";
  h += ascii ? "ascii" : "binary_little_endian";
  h += " 1.0\n";
  if (m.ply_comments)
    for (const std::string& c : *m.ply_comments) h += c + "\n";
  h += std::string(kWriterComment) + "\nelement vertex " + std::to_string(nv) +
       "\nproperty float x\nproperty float y\nproperty float z\n";
  for (const auto& a : m.attributes)
    h += std::string("property ") + scalar_name(a.type) + " " + a.name + "\n";
  // uchar counts, as nearly every writer has them, unless a polygon has more corners.
  const bool wide_count = m.max_face_corners() > 255;
  h += "element face " + std::to_string(nf) + "\nproperty list " +
       (wide_count ? "uint " : "uchar ") + (uint_index ? "uint" : "int") +
       " vertex_indices\nend_header\n";
  out.write(h);

  if (!ascii) {
    for (std::size_t i = 0; i < nv; ++i) {
      char* q = out.reserve(12);
      q = put_le(q, m.x[i]);
      q = put_le(q, m.y[i]);
      q = put_le(q, m.z[i]);
      out.commit(q);
      for (const auto& a : m.attributes) {
        const std::size_t size = scalar_size(a.type);
        q = out.reserve(size);
        const std::byte* src = a.data.data() + i * size;
        for (std::size_t b = 0; b < size; ++b)  // host order to little-endian
          q[b] = char(src[kHostLittle ? b : size - 1 - b]);
        out.commit(q + size);
      }
    }
    if (!m.polygons || m.polygons->empty()) {
      for (std::size_t f = 0; f < nf; ++f) {
        char* q = out.reserve(13);
        *q++ = 3;
        for (int k = 0; k < 3; ++k) q = put_le(q, m.triangles[3 * f + std::size_t(k)]);
        out.commit(q);
      }
      return;
    }
    m.for_each_face([&](const Index* c, std::size_t n, std::size_t, std::size_t) {
      char* q = out.reserve(4);
      if (wide_count)
        q = put_le(q, std::uint32_t(n));
      else
        *q++ = char(n);
      out.commit(q);
      for (std::size_t k = 0; k < n; ++k) {
        q = out.reserve(4);
        out.commit(put_le(q, c[k]));
      }
    });
    return;
  }
  for (std::size_t i = 0; i < nv; ++i) {
    char* q = out.reserve(100);
    q = put_real(q, m.x[i]);
    *q++ = ' ';
    q = put_real(q, m.y[i]);
    *q++ = ' ';
    q = put_real(q, m.z[i]);
    for (const auto& a : m.attributes) {
      out.commit(q);
      q = out.reserve(40);
      *q++ = ' ';
      q = put_ascii_value(q, a.data.data() + i * scalar_size(a.type), a.type);
    }
    *q++ = '\n';
    out.commit(q);
  }
  write_counted_faces(out, m);
}

}  // namespace psm::io::detail
