#pragma once
// The bad-geometry cases of issue 5, shared by the library test (robustness_test.cpp) and the
// command-line test (robustness_cli_test.cpp). Every case is a valid input for build_mesh
// (distinct indices, finite coordinates); what is bad is the geometry or the topology.

#include "shapes.hpp"

#include <cmath>
#include <cstdint>
#include <cstring>
#include <string>
#include <utility>
#include <vector>

namespace psm::robust {

using shapes::Soup;

inline Soup one_triangle() {
  Soup s;
  s.add(0, 0, 0), s.add(1, 0, 0), s.add(0, 1, 0);
  s.face(0, 1, 2);
  return s;
}

// Four collinear points: every face has three distinct indices and zero area.
inline Soup all_collinear() {
  Soup s;
  for (int i = 0; i < 4; ++i) s.add(i, 2 * i, -i);
  s.face(0, 1, 2), s.face(1, 3, 2), s.face(0, 3, 1), s.face(0, 2, 3);
  return s;
}

// A closed tetrahedron whose four corners sit on one point.
inline Soup all_coincident() {
  Soup s;
  for (int i = 0; i < 4; ++i) s.add(0.5, 0.5, 0.5);
  s.face(0, 2, 1), s.face(0, 1, 3), s.face(0, 3, 2), s.face(1, 2, 3);
  return s;
}

// A plane grid whose third row is moved onto the second: the faces between them are collinear.
inline Soup collinear_rows() {
  Soup s = shapes::plane(6);
  for (Index i = 0; i < s.num_vertices(); ++i)
    if (std::abs(s.y[i] - 2.0f / 6.0f) < 1e-6f) s.y[i] = 1.0f / 6.0f;
  return s;
}

// A sphere with pairs of distinct vertices at the same position (zero-length edges).
inline Soup coincident_pairs() {
  Soup s = shapes::icosphere(2);
  for (Index i = 0; i + 1 < s.num_vertices(); i += 7) {
    s.x[i + 1] = s.x[i], s.y[i + 1] = s.y[i], s.z[i + 1] = s.z[i];
  }
  return s;
}

inline Soup duplicate_faces() {
  Soup s = shapes::icosphere(2);
  for (Index f = 0; f < 20; ++f) s.face(s.tri[3 * f], s.tri[3 * f + 1], s.tri[3 * f + 2]);
  for (Index f = 20; f < 30; ++f) s.face(s.tri[3 * f], s.tri[3 * f + 2], s.tri[3 * f + 1]);
  return s;
}

// Edge 0-1 shared by `pages` triangles (a non-manifold "book").
inline Soup book(int pages) {
  Soup s;
  s.add(0, 0, 0), s.add(0, 0, 1);
  for (int k = 0; k < pages; ++k) {
    const double a = 2 * 3.14159265358979 * k / pages;
    s.face(0, 1, s.add(std::cos(a), std::sin(a), 0.5));
  }
  return s;
}

// Two closed tetrahedra touching at one vertex (a closed bow-tie), plus the open bow-tie.
inline Soup bowties() {
  Soup s = shapes::bowtie();
  const Index o = s.add(5, 0, 0);
  const Index a = s.add(6, 0, 0), b = s.add(5, 1, 0), c = s.add(5, 0, 1);
  const Index d = s.add(4, 0, 0), e = s.add(5, -1, 0), f = s.add(5, 0, -1);
  s.face(o, b, a), s.face(o, a, c), s.face(o, c, b), s.face(a, b, c);
  s.face(o, e, d), s.face(o, d, f), s.face(o, f, e), s.face(d, e, f);
  return s;
}

// A vertex of valence 300 (a flat fan) and a closed cone with a 300-valent apex.
inline Soup big_fans() {
  Soup s;
  const int n = 300;
  const Index c = s.add(0, 0, 0);
  for (int k = 0; k < n; ++k) {
    const double a = 2 * 3.14159265358979 * k / n;
    s.add(std::cos(a), std::sin(a), 0.01 * (k % 3));
  }
  for (int k = 0; k < n; ++k) s.face(c, Index(1 + k), Index(1 + (k + 1) % n));
  const Index apex = s.add(3, 0, 1), base = s.add(3, 0, 0);
  std::vector<Index> ring;
  for (int k = 0; k < n; ++k) {
    const double a = 2 * 3.14159265358979 * k / n;
    ring.push_back(s.add(3 + std::cos(a), std::sin(a), 0));
  }
  for (int k = 0; k < n; ++k) {
    s.face(apex, ring[k], ring[(k + 1) % n]);
    s.face(base, ring[(k + 1) % n], ring[k]);
  }
  return s;
}

inline Soup with_isolated() {
  Soup s = shapes::icosphere(2);
  s.add(0, 0, 0);
  s.add(1e30, -1e30, 1e30);  // far away: must not disturb e or the bounding box
  s.add(1e-30, 0, 0);
  for (int k = 0; k < 10; ++k) s.add(2 + k, 0, 0);
  return s;
}

inline Soup inconsistent_orientation() {
  Soup s = shapes::icosphere(2);
  shapes::jitter(s, 0.02, 3);
  for (Index f = 0; f < s.num_faces(); f += 2) std::swap(s.tri[3 * f + 1], s.tri[3 * f + 2]);
  return s;
}

inline Soup scaled(double k) {
  Soup s = shapes::icosphere(2);
  shapes::jitter(s, 0.03, 5);
  for (Index i = 0; i < s.num_vertices(); ++i) {
    s.x[i] = Real(s.x[i] * k), s.y[i] = Real(s.y[i] * k), s.z[i] = Real(s.z[i] * k);
  }
  return s;
}

// `n` separate jittered tetrahedra of edge about `size`, one per grid cell: n components.
inline Soup tetra_dust(int n, double size, bool open) {
  Soup s;
  for (int k = 0; k < n; ++k) {
    const double ox = k % 50, oy = (k / 50) % 50, oz = k / 2500;
    auto p = [&](double x, double y, double z, int c) {
      const double j = 0.2 * size * shapes::hash_unit(11, 4ull * k + c);
      return s.add(ox + size * x + j, oy + size * y - j, oz + size * z + j);
    };
    const Index a = p(0, 0, 0, 0), b = p(1, 0, 0, 1), c = p(0, 1, 0, 2), d = p(0, 0, 1, 3);
    s.face(a, c, b);
    if (open) continue;  // a lone triangle: all boundary
    s.face(a, b, d), s.face(a, d, c), s.face(b, c, d);
  }
  return s;
}

// A sphere plus many components a million times smaller: relative units come from the mean
// edge, which these components barely move.
inline Soup mixed_scales() {
  Soup s = shapes::icosphere(2);
  const Soup dust = tetra_dust(300, 1e-6, false);
  const Index o = s.num_vertices();
  for (Index i = 0; i < dust.num_vertices(); ++i) s.add(dust.x[i] + 3, dust.y[i], dust.z[i]);
  for (const Index c : dust.tri) s.tri.push_back(c + o);
  return s;
}

/// Every case, named.
inline std::vector<std::pair<std::string, Soup>> bad_geometry_cases() {
  std::vector<std::pair<std::string, Soup>> c;
  c.emplace_back("empty", Soup{});
  c.emplace_back("one_triangle", one_triangle());
  c.emplace_back("all_collinear", all_collinear());
  c.emplace_back("all_coincident", all_coincident());
  c.emplace_back("collinear_rows", collinear_rows());
  c.emplace_back("coincident_pairs", coincident_pairs());
  c.emplace_back("duplicate_faces", duplicate_faces());
  c.emplace_back("book3", book(3));
  c.emplace_back("book12", book(12));
  c.emplace_back("bowties", bowties());
  c.emplace_back("fans", big_fans());
  c.emplace_back("isolated", with_isolated());
  c.emplace_back("inconsistent_orientation", inconsistent_orientation());
  c.emplace_back("scale_1e30", scaled(1e30));
  c.emplace_back("scale_1e-30", scaled(1e-30));
  c.emplace_back("tetra_dust", tetra_dust(3000, 0.3, false));
  c.emplace_back("triangle_dust", tetra_dust(3000, 0.3, true));
  c.emplace_back("mixed_scales", mixed_scales());
  return c;
}

// Files of about 1 kB whose headers declare about 4e9 faces or 10 GB of vertices.
inline std::vector<std::pair<std::string, std::string>> huge_header_files() {
  std::vector<std::pair<std::string, std::string>> f;
  const std::string pad(900, '0');
  auto ply = [&](const std::string& fmt, const std::string& nv, const std::string& nf) {
    return "ply\nformat " + fmt + " 1.0\nelement vertex " + nv +
           "\nproperty float x\nproperty float y\nproperty float z\nelement face " + nf +
           "\nproperty list uchar int vertex_indices\nend_header\n" + pad;
  };
  f.emplace_back("faces_4e9_binary.ply", ply("binary_little_endian", "3", "4000000000"));
  f.emplace_back("faces_4e9_ascii.ply", ply("ascii", "3", "4000000000"));
  f.emplace_back("faces_2p32m2_binary.ply", ply("binary_little_endian", "3", "4294967294"));
  f.emplace_back("vertices_10GB_binary.ply", ply("binary_big_endian", "900000000", "1"));
  f.emplace_back("vertices_2p64_ascii.ply", ply("ascii", "18446744073709551615", "1"));
  f.emplace_back("faces_4e9.off", "OFF\n3 4000000000 0\n0 0 0\n1 0 0\n0 1 0\n" + pad);
  f.emplace_back("vertices_10GB.off", "OFF\n1000000000 1 0\n0 0 0\n1 0 0\n0 1 0\n" + pad);
  {
    std::string stl(84, '\0');  // binary STL: 80-byte header, then the count
    const std::uint32_t n = 0xFFFFFFFFu;
    std::memcpy(&stl[80], &n, 4);
    stl += std::string(1000, '\x01');
    f.emplace_back("triangles_2p32.stl", stl);
  }
  return f;
}

}  // namespace psm::robust
