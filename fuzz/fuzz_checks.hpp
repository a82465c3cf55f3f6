#pragma once
// The properties every fuzz target checks, one function per target, shared by the libFuzzer
// entry points (fuzz_*.cpp) and by the unit test that replays the committed regression corpus
// (tests/fuzz_regression_test.cpp), so a crash found once stays a failing test.
//
// Expected outcomes are a result or psm::IoError (readers) / psm::InvalidInput (mesh building,
// smoothing). Anything else - another exception, a sanitizer report, a violated property - is a
// finding: PSM_FUZZ_CHECK prints what was violated and aborts.

#include "engine/laplacian.hpp"
#include "engine/mesh.hpp"
#include "engine/psm.hpp"
#include "engine/types.hpp"
#include "io/mesh_io.hpp"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#define PSM_FUZZ_CHECK(cond, ...)                                                    \
  do {                                                                               \
    if (!(cond)) {                                                                   \
      std::fprintf(stderr, "psm fuzz: %s:%d: check failed: %s: ", __FILE__, __LINE__, #cond); \
      std::fprintf(stderr, __VA_ARGS__);                                             \
      std::fprintf(stderr, "\n");                                                    \
      std::abort();                                                                  \
    }                                                                                \
  } while (0)

namespace psm::fuzz {

// ---- readers ----------------------------------------------------------------------------------

/// What a reader returned must be a valid mesh: equal coordinate sizes, positions finite but at
/// the listed nonfinite_vertices (ascending, used by no face), indices in range, no face
/// repeating an index, attributes of #V values.
inline void check_mesh_data(const io::MeshData& d, const char* what) {
  const std::size_t nv = d.x.size();
  PSM_FUZZ_CHECK(d.y.size() == nv && d.z.size() == nv, "%s: coordinate sizes differ", what);
  PSM_FUZZ_CHECK(d.triangles.size() % 3 == 0, "%s: %zu corner indices", what,
                 d.triangles.size());
  std::vector<std::uint8_t> listed(nv, 0);
  for (std::size_t k = 0; k < d.nonfinite_vertices.size(); ++k) {
    const Index v = d.nonfinite_vertices[k];
    PSM_FUZZ_CHECK(v < nv && (k == 0 || d.nonfinite_vertices[k - 1] < v),
                   "%s: nonfinite_vertices[%zu] out of range or order", what, k);
    listed[v] = 1;
  }
  for (std::size_t i = 0; i < nv; ++i)
    PSM_FUZZ_CHECK(
        listed[i] != (std::isfinite(d.x[i]) && std::isfinite(d.y[i]) && std::isfinite(d.z[i])),
        "%s: vertex %zu is %s", what, i, listed[i] ? "listed as non-finite" : "not finite");
  for (std::size_t f = 0; f < d.triangles.size() / 3; ++f) {
    const Index a = d.triangles[3 * f], b = d.triangles[3 * f + 1], c = d.triangles[3 * f + 2];
    PSM_FUZZ_CHECK(a < nv && b < nv && c < nv, "%s: face %zu index out of range", what, f);
    PSM_FUZZ_CHECK(a != b && b != c && a != c, "%s: face %zu repeats an index", what, f);
    PSM_FUZZ_CHECK(!listed[a] && !listed[b] && !listed[c], "%s: face %zu uses a non-finite vertex",
                   what, f);
  }
  for (const auto& a : d.vertex_attributes)
    PSM_FUZZ_CHECK(a.data.size() == nv * io::scalar_size(a.type),
                   "%s: attribute '%s' has %zu bytes for %zu vertices", what, a.name.c_str(),
                   a.data.size(), nv);
  const io::ObjTexture& t = d.obj_texture;
  const std::size_t nf = d.triangles.size() / 3;
  PSM_FUZZ_CHECK(t.uv.size() % 2 == 0 && (t.corner_uv.empty() || t.corner_uv.size() == 3 * nf) &&
                     (t.face_material.empty() || t.face_material.size() == nf),
                 "%s: OBJ texture sizes %zu %zu %zu for %zu faces", what, t.uv.size(),
                 t.corner_uv.size(), t.face_material.size(), nf);
  for (const Index c : t.corner_uv)
    PSM_FUZZ_CHECK(c == io::kNoUv || c < t.uv.size() / 2, "%s: corner uv %u out of range", what,
                   unsigned(c));
  for (const Index f : t.face_material)
    PSM_FUZZ_CHECK(f == io::kNoMaterial || f < t.materials.size(),
                   "%s: face material %u out of range", what, unsigned(f));
  PSM_FUZZ_CHECK(t.face_group.empty() || t.face_group.size() == nf,
                 "%s: %zu face groups for %zu faces", what, t.face_group.size(), nf);
  for (const Index g : t.face_group)
    PSM_FUZZ_CHECK(g < t.groups.size(), "%s: face group %u out of range", what, unsigned(g));
  // Polygons: 4 or more corners in range each, over increasing nonempty triangle ranges.
  const io::Polygons& p = d.polygons;
  const std::size_t np = p.size();
  PSM_FUZZ_CHECK(p.end.size() == np && (np == 0 ? p.offsets.size() <= 1
                                                : p.offsets.size() == np + 1 &&
                                                      p.offsets[np] == p.corners.size()),
                 "%s: polygon arrays of %zu offsets, %zu corners, %zu / %zu ranges", what,
                 p.offsets.size(), p.corners.size(), np, p.end.size());
  for (std::size_t k = 0; k < np; ++k) {
    PSM_FUZZ_CHECK(p.offsets[k + 1] >= p.offsets[k] + 4 && p.first[k] < p.end[k] &&
                       p.end[k] <= nf && (k == 0 || p.first[k] >= p.end[k - 1]),
                   "%s: polygon %zu is inconsistent", what, k);
    for (Index c = p.offsets[k]; c < p.offsets[k + 1]; ++c)
      PSM_FUZZ_CHECK(p.corners[c] < nv, "%s: polygon %zu index out of range", what, k);
  }
}

/// An OBJ texture as a round trip keeps it: each triangle's three texture coordinates (none
/// unless all corners of its face have one: its three, or its polygon's) and its material's
/// name.
inline void check_same_texture(const io::MeshData& d, const io::MeshData& r, const char* what) {
  const io::ObjTexture &a = d.obj_texture, &b = r.obj_texture;
  PSM_FUZZ_CHECK(a.uv == b.uv && a.mtllib == b.mtllib, "%s: vt or mtllib change", what);
  const auto uv = [](const io::ObjTexture& t, std::size_t c) {
    return t.corner_uv.empty() ? io::kNoUv : t.corner_uv[c];
  };
  // A triangle keeps its coordinates where its face has one at every corner: its own three,
  // or all of its polygon's (a polygon is written whole).
  std::vector<char> face_full(d.triangles.size() / 3);
  for (std::size_t f = 0; f < face_full.size(); ++f)
    face_full[f] = uv(a, 3 * f) != io::kNoUv && uv(a, 3 * f + 1) != io::kNoUv &&
                   uv(a, 3 * f + 2) != io::kNoUv;
  const io::Polygons& p = d.polygons;
  for (std::size_t k = 0; k < p.size(); ++k) {
    bool all = !p.corner_uv.empty();
    for (Index c = p.offsets[k]; all && c < p.offsets[k + 1]; ++c)
      all = p.corner_uv[c] != io::kNoUv;
    for (Index f = p.first[k]; f < p.end[k]; ++f) face_full[f] = all;
  }
  for (std::size_t f = 0; f < d.triangles.size() / 3; ++f) {
    const bool full = face_full[f];
    for (std::size_t k = 0; k < 3; ++k)
      PSM_FUZZ_CHECK(uv(b, 3 * f + k) == (full ? uv(a, 3 * f + k) : io::kNoUv),
                     "%s: face %zu's texture coordinates change", what, f);
    const auto name = [](const io::ObjTexture& t, std::size_t g) -> const std::string* {
      if (t.face_material.empty() || t.face_material[g] == io::kNoMaterial) return nullptr;
      return &t.materials[t.face_material[g]];
    };
    const std::string *ma = name(a, f), *mb = name(b, f);
    PSM_FUZZ_CHECK((!ma && !mb) || (ma && mb && *ma == *mb), "%s: face %zu's material changes",
                   what, f);
    const auto group = [](const io::ObjTexture& t, std::size_t g) {
      return t.face_group.empty() ? std::array<std::string, 3>{} : t.groups[t.face_group[g]];
    };
    PSM_FUZZ_CHECK(group(a, f) == group(b, f), "%s: face %zu's o, g or s changes", what, f);
  }
}

/// Bit for bit, but any NaN for any NaN (text formats write "nan" without a payload).
inline bool same_floats(const std::vector<Real>& a, const std::vector<Real>& b) {
  if (a.size() != b.size()) return false;
  for (std::size_t i = 0; i < a.size(); ++i)
    if (std::bit_cast<std::uint32_t>(a[i]) != std::bit_cast<std::uint32_t>(b[i]) &&
        !(std::isnan(a[i]) && std::isnan(b[i])))
      return false;
  return true;
}

/// read(write(d)) == d, bit for bit (positions, faces, attributes).
inline void check_round_trip(const io::MeshData& d, io::Format out, const char* what) {
  std::vector<std::byte> bytes;
  try {
    bytes = io::write_mesh_to_memory(out, d);
  } catch (const IoError& e) {
    PSM_FUZZ_CHECK(false, "%s: a mesh the reader returned cannot be written: %s", what, e.what());
  }
  io::MeshData r;
  try {
    r = io::read_mesh_from_memory(Span<const std::byte>(bytes), out, "round-trip");
  } catch (const IoError& e) {
    // An empty mesh writes a file the readers refuse as "no faces" only when it has vertices;
    // a reader result with vertices always has faces, so any error here is a finding.
    PSM_FUZZ_CHECK(false, "%s: written mesh does not read back: %s", what, e.what());
  }
  PSM_FUZZ_CHECK(same_floats(d.x, r.x) && same_floats(d.y, r.y) && same_floats(d.z, r.z),
                 "%s: positions change in a round trip", what);
  PSM_FUZZ_CHECK(d.triangles == r.triangles, "%s: faces change in a round trip", what);
  PSM_FUZZ_CHECK(d.nonfinite_vertices == r.nonfinite_vertices,
                 "%s: the non-finite vertices change in a round trip", what);
  PSM_FUZZ_CHECK(d.polygons.offsets == r.polygons.offsets &&
                     d.polygons.corners == r.polygons.corners &&
                     d.polygons.first == r.polygons.first && d.polygons.end == r.polygons.end,
                 "%s: polygons change in a round trip", what);
  if (out == io::Format::obj) check_same_texture(d, r, what);
  // An OBJ's vertex colours (float red, green, blue, as its reader makes them) go through OBJ.
  auto obj_colours = [](const io::MeshData& m) {
    const char* names[3] = {"red", "green", "blue"};
    if (m.vertex_attributes.size() != 3) return false;
    for (int k = 0; k < 3; ++k)
      if (m.vertex_attributes[std::size_t(k)].name != names[k] ||
          m.vertex_attributes[std::size_t(k)].type != io::ScalarType::f32)
        return false;
    return true;
  };
  if (out == io::Format::obj && obj_colours(d)) {
    PSM_FUZZ_CHECK(obj_colours(r), "%s: vertex colours lost in a round trip", what);
    for (std::size_t k = 0; k < 3; ++k)
      PSM_FUZZ_CHECK(d.vertex_attributes[k].data == r.vertex_attributes[k].data,
                     "%s: vertex colours change in a round trip", what);
  }
  if (out == io::Format::ply_binary || out == io::Format::ply_ascii) {
    PSM_FUZZ_CHECK(d.ply_comments == r.ply_comments, "%s: header comments change in a round trip",
                   what);
    PSM_FUZZ_CHECK(d.vertex_attributes.size() == r.vertex_attributes.size(),
                   "%s: attribute count changes in a round trip", what);
    for (std::size_t k = 0; k < d.vertex_attributes.size(); ++k) {
      const auto &a = d.vertex_attributes[k], &b = r.vertex_attributes[k];
      PSM_FUZZ_CHECK(a.name == b.name && a.type == b.type && a.data.size() == b.data.size(),
                     "%s: attribute '%s' changes in a round trip", what, a.name.c_str());
      // Text cannot carry a NaN's sign and payload bits: there any NaN reads back as NaN.
      const bool text = out == io::Format::ply_ascii;
      const std::size_t sz = io::scalar_size(a.type);
      for (std::size_t i = 0; i < a.data.size(); i += sz) {
        bool same = std::memcmp(a.data.data() + i, b.data.data() + i, sz) == 0;
        if (!same && text && a.type == io::ScalarType::f32) {
          float u, v;
          std::memcpy(&u, a.data.data() + i, 4), std::memcpy(&v, b.data.data() + i, 4);
          same = std::isnan(u) && std::isnan(v);
        } else if (!same && text && a.type == io::ScalarType::f64) {
          double u, v;
          std::memcpy(&u, a.data.data() + i, 8), std::memcpy(&v, b.data.data() + i, 8);
          same = std::isnan(u) && std::isnan(v);
        }
        PSM_FUZZ_CHECK(same, "%s: attribute '%s' value %zu changes in a round trip", what,
                       a.name.c_str(), i / sz);
      }
    }
  }
}

/// One input for a reader: IoError is an expected outcome; otherwise the result is a valid
/// mesh that build_mesh accepts and that survives a write/read round trip.
inline void reader_one_input(const std::uint8_t* data, std::size_t size, io::Format format) {
  io::MeshData d;
  try {
    d = io::read_mesh_from_memory(
        Span<const std::byte>(reinterpret_cast<const std::byte*>(data), size), format, "fuzz");
  } catch (const IoError&) {
    return;
  }
  check_mesh_data(d, "reader");
  try {
    io::MeshData s = d;  // with finite stand-ins for the non-finite vertices no face uses
    const std::vector<Real> read = io::stand_in_nonfinite(s);
    const Mesh m = build_mesh(Span<const Real>(s.x), Span<const Real>(s.y),
                              Span<const Real>(s.z), Span<const Index>(s.triangles));
    PSM_FUZZ_CHECK(m.num_vertices() == d.x.size(), "build_mesh changed the vertex count");
    io::restore_nonfinite(s.nonfinite_vertices, read, s.x, s.y, s.z);
    PSM_FUZZ_CHECK(same_floats(s.x, d.x) && same_floats(s.y, d.y) && same_floats(s.z, d.z),
                   "restore_nonfinite does not give the positions read back");
  } catch (const InvalidInput& e) {
    PSM_FUZZ_CHECK(false, "build_mesh rejects what a reader returned: %s", e.what());
  } catch (const IoError& e) {
    PSM_FUZZ_CHECK(false, "stand_in_nonfinite rejects what a reader returned: %s", e.what());
  }
  // A reader result with vertices has faces (point clouds are rejected); an empty one is not
  // a mesh any writer/reader pair is meant to carry.
  if (d.triangles.empty()) return;
  check_round_trip(d, io::Format::ply_binary, "ply binary");
  check_round_trip(d, io::Format::ply_ascii, "ply ascii");
  if (format == io::Format::obj || format == io::Format::off) check_round_trip(d, format, "same");
}

// ---- build_mesh + smoothing from arbitrary bytes ------------------------------------------------

/// A small vertex/face list and smoothing parameters decoded from bytes (every byte string is
/// some input; missing bytes read as 0):
///   [0] flags: bits 0-1 coordinate encoding (0: int8, 1: float32 bits, 2: int16, 3: int8 with
///       every 4th vertex duplicated from the previous one: coincident vertices), bit 2 boundary
///       free, bit 3 kernel paper, bit 4 conductance continuous, bit 5 pin vertex 0, bit 6 (with
///       bit 3 clear) Variant::robust for up to 3 iterations with its risk-based stop, bit 7
///       its mollified curvature
///   [1] scale exponent s: integer coordinates are multiplied by 2^(s - 128) (float overflow to
///       inf is possible and must be rejected by build_mesh)
///   [2] tau_rel = 10^((b - 128) / 10), [3] lambda_rel the same (about 1e-13 to 1e13)
///   [4] vertex count nv (0..255), [5] laplacian step (b + 1) / 256 in (0, 1]
///   then nv * 3 coordinates, then faces as 3 bytes each (indices may be out of range).
struct FuzzMesh {
  std::vector<Real> x, y, z;
  std::vector<Index> tri;
  SmoothParams psm;
  double laplacian_step = 0.5;
  std::vector<std::uint8_t> pinned;
};

inline FuzzMesh decode_mesh(const std::uint8_t* data, std::size_t size) {
  std::size_t pos = 0;
  auto byte = [&]() -> std::uint8_t { return pos < size ? data[pos++] : 0; };
  FuzzMesh fm;
  const std::uint8_t flags = byte(), sexp = byte(), tau_b = byte(), lambda_b = byte();
  const std::size_t nv = byte();
  fm.laplacian_step = (double(byte()) + 1.0) / 256.0;
  const int enc = flags & 3;
  const double scale = std::ldexp(1.0, int(sexp) - 128);
  auto coord = [&]() -> Real {
    if (enc == 1) {
      std::uint32_t bits = 0;
      for (int k = 0; k < 4; ++k) bits |= std::uint32_t(byte()) << (8 * k);
      Real v;
      std::memcpy(&v, &bits, sizeof v);
      return v;
    }
    if (enc == 2) {
      const std::uint16_t lo = byte(), hi = byte();
      return Real(double(std::int16_t(std::uint16_t(lo | (hi << 8)))) * scale);
    }
    return Real(double(std::int8_t(byte())) * scale);
  };
  for (std::size_t i = 0; i < nv; ++i) {
    if (enc == 3 && i % 4 == 3) {
      fm.x.push_back(fm.x.back());
      fm.y.push_back(fm.y.back());
      fm.z.push_back(fm.z.back());
      continue;
    }
    fm.x.push_back(coord());
    fm.y.push_back(coord());
    fm.z.push_back(coord());
  }
  while (pos + 3 <= size) {
    fm.tri.push_back(data[pos]);
    fm.tri.push_back(data[pos + 1]);
    fm.tri.push_back(data[pos + 2]);
    pos += 3;
  }
  fm.psm.iterations = 1;
  fm.psm.tau_rel = std::pow(10.0, (double(tau_b) - 128.0) / 10.0);
  fm.psm.lambda_rel = std::pow(10.0, (double(lambda_b) - 128.0) / 10.0);
  fm.psm.boundary = flags & 4 ? Boundary::free : Boundary::fixed;
  fm.psm.kernel = flags & 8 ? Kernel::paper : Kernel::heat;
  fm.psm.conductance = flags & 16 ? Conductance::continuous : Conductance::printed;
  if ((flags & 32) && nv > 0) {
    fm.pinned.assign(nv, 0);
    fm.pinned[0] = 1;
  }
  if ((flags & 64) && !(flags & 8)) {  // Variant::robust (kernel heat) with its risk-based stop
    fm.psm.variant = Variant::robust;
    fm.psm.iterations = 3;
    fm.psm.mollify = flags & 128 ? 1 : 0;
  }
  return fm;
}

/// Encodes a mesh of at most 255 vertices with int16 coordinates (the inverse of decode_mesh
/// for encoding 2; seeds). Coordinates are rounded to multiples of 2^(s - 128).
inline std::vector<std::uint8_t> encode_mesh(const std::vector<Real>& x, const std::vector<Real>& y,
                                             const std::vector<Real>& z,
                                             const std::vector<Index>& tri, std::uint8_t flags,
                                             std::uint8_t scale_exp, std::uint8_t tau_b = 128,
                                             std::uint8_t lambda_b = 121) {
  std::vector<std::uint8_t> b = {std::uint8_t((flags & ~3u) | 2u), scale_exp, tau_b, lambda_b,
                                 std::uint8_t(std::min<std::size_t>(x.size(), 255)), 127};
  const double inv = std::ldexp(1.0, 128 - int(scale_exp));
  auto put = [&](Real v) {
    const long q = std::lround(std::clamp(double(v) * inv, -32768.0, 32767.0));
    const auto u = std::uint16_t(std::int16_t(q));
    b.push_back(std::uint8_t(u & 0xff));
    b.push_back(std::uint8_t(u >> 8));
  };
  for (std::size_t i = 0; i < x.size() && i < 255; ++i) put(x[i]), put(y[i]), put(z[i]);
  for (const Index v : tri) b.push_back(std::uint8_t(v));
  return b;
}

/// out[i] must lie in the bounding box of the closed ring of i at the input positions (a convex
/// combination of them), up to float rounding.
inline void check_in_ring_box(const MeshView& m, const std::vector<Real>& ox,
                              const std::vector<Real>& oy, const std::vector<Real>& oz,
                              const char* who) {
  const Index nv = m.num_vertices();
  const Span<const Real> in[3] = {m.x, m.y, m.z};
  const std::vector<Real>* out[3] = {&ox, &oy, &oz};
  for (Index i = 0; i < nv; ++i)
    for (int c = 0; c < 3; ++c) {
      const double v = (*out[c])[i];
      PSM_FUZZ_CHECK(std::isfinite(v), "%s: vertex %u coordinate %d is not finite", who, i, c);
      double lo = in[c][i], hi = lo, mag = std::abs(lo);
      for (Index s = m.vv_offsets[i]; s < m.vv_offsets[i + 1]; ++s) {
        const double w = in[c][m.vv[s]];
        lo = std::min(lo, w);
        hi = std::max(hi, w);
        mag = std::max(mag, std::abs(w));
      }
      const double tol = 4e-7 * mag + 1e-37;  // a few float ulps of the ring's magnitude
      PSM_FUZZ_CHECK(v >= lo - tol && v <= hi + tol,
                     "%s: vertex %u coordinate %d = %.9g outside its ring's range [%.9g, %.9g]",
                     who, i, c, v, lo, hi);
    }
}

/// One input for build_mesh + one PSM iteration + one Laplacian iteration.
inline void smooth_one_input(const std::uint8_t* data, std::size_t size) {
  FuzzMesh fm = decode_mesh(data, size);
  Mesh mesh;
  try {
    mesh = build_mesh(fm.x, fm.y, fm.z, fm.tri);
  } catch (const InvalidInput&) {
    return;
  }
  const MeshView v = view(mesh);
  const Index nv = mesh.num_vertices();
  PSM_FUZZ_CHECK(nv == fm.x.size(), "build_mesh changed the vertex count");
  PSM_FUZZ_CHECK(mesh.vv_offsets.size() == std::size_t(nv) + 1 &&
                     mesh.vv_offsets.back() == mesh.vv.size(),
                 "CSR offsets inconsistent");
  for (Index i = 0; i < nv; ++i)
    for (Index s = mesh.vv_offsets[i]; s < mesh.vv_offsets[i + 1]; ++s) {
      PSM_FUZZ_CHECK(mesh.vv[s] < nv && mesh.vv[s] != i, "ring of %u has a bad entry", i);
      PSM_FUZZ_CHECK(s == mesh.vv_offsets[i] || mesh.vv[s - 1] < mesh.vv[s],
                     "ring of %u not sorted and unique", i);
    }
  (void)mesh_stats(v);

  std::vector<Real> ox(nv), oy(nv), oz(nv);
  fm.psm.pinned = fm.pinned;
  try {
    const SmoothStats st = smooth(v, fm.psm, ox, oy, oz);
    PSM_FUZZ_CHECK(std::isfinite(st.max_displacement), "psm: max_displacement not finite");
    if (fm.psm.variant == Variant::paper) {
      check_in_ring_box(v, ox, oy, oz, "psm");
    } else {  // the back step leaves the ring's hull on purpose: finite, and the stop in range
      for (Index i = 0; i < nv; ++i)
        PSM_FUZZ_CHECK(std::isfinite(ox[i]) && std::isfinite(oy[i]) && std::isfinite(oz[i]),
                       "psm robust: vertex %u not finite", i);
      PSM_FUZZ_CHECK(st.iterations_run >= 0 && st.iterations_run <= fm.psm.iterations &&
                         std::isfinite(st.noise_sigma) && st.noise_sigma >= 0,
                     "psm robust: iterations_run %d, noise_sigma %g", st.iterations_run,
                     st.noise_sigma);
    }
  } catch (const InvalidInput&) {
    // A clear refusal (e.g. tau_rel * e^2 outside the double range) is an expected outcome.
  }
  LaplacianParams lp;
  lp.iterations = 1;
  lp.lambda = fm.laplacian_step;
  lp.boundary = fm.psm.boundary;
  lp.pinned = fm.pinned;
  const BaselineStats ls = laplacian_smooth(v, lp, ox, oy, oz);
  PSM_FUZZ_CHECK(std::isfinite(ls.max_displacement), "laplacian: max_displacement not finite");
  check_in_ring_box(v, ox, oy, oz, "laplacian");
}

}  // namespace psm::fuzz
