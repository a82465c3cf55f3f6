#pragma once
// The seed inputs of the fuzz targets, made from generated shapes (engine/shapes.hpp) in every
// format and variant the readers accept: psm_fuzz_seeds writes them into a folder per target
// (fuzz/run.sh starts libFuzzer from there), and the regression test runs each through its
// target's checks in every build. Nothing here reads files.
#include "fuzz_checks.hpp"

#include "engine/shapes.hpp"
#include "io/mesh_io.hpp"

#include <cstddef>
#include <cstdint>
#include <limits>
#include <cstring>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace psm::fuzz {

using psm::shapes::Soup;

/// The shapes every format's seeds are made of.
inline std::vector<std::pair<std::string, Soup>> seed_shapes() {
  using namespace psm::shapes;
  std::vector<std::pair<std::string, Soup>> s;
  s.emplace_back("tetra", [] {
    Soup t;
    t.add(0, 0, 0), t.add(1, 0, 0), t.add(0, 1, 0), t.add(0, 0, 1);
    t.face(0, 2, 1), t.face(0, 1, 3), t.face(0, 3, 2), t.face(1, 2, 3);
    return t;
  }());
  s.emplace_back("ico0", icosphere(0));
  s.emplace_back("ico1", icosphere(1));
  s.emplace_back("cube1", cube(1));
  s.emplace_back("cube2", cube(2));
  s.emplace_back("plane3", plane(3));
  s.emplace_back("plane6_hole", plane(6, 0.2));
  s.emplace_back("torus", torus(1.0, 0.3, 8, 5));
  s.emplace_back("cylinder", cylinder(0.5, 1.0, 6, 2));
  s.emplace_back("bowtie", bowtie());
  Soup j = icosphere(1);
  jitter(j, 0.05, 7);
  s.emplace_back("ico1_jitter", std::move(j));
  return s;
}

/// A seed's bytes, from any of the forms make_seeds has them in.
struct SeedBytes {
  std::vector<std::uint8_t> b;
  SeedBytes(std::string_view s) : b(s.begin(), s.end()) {}
  SeedBytes(const char* s) : SeedBytes(std::string_view(s)) {}
  SeedBytes(const std::string& s) : SeedBytes(std::string_view(s)) {}
  SeedBytes(const std::vector<std::uint8_t>& v) : b(v) {}
  SeedBytes(const std::vector<std::byte>& v)
      : b(reinterpret_cast<const std::uint8_t*>(v.data()),
          reinterpret_cast<const std::uint8_t*>(v.data()) + v.size()) {}
};

/// Calls sink(target, name, bytes) for every seed: target is a fuzz target's name (ply, obj,
/// off, stl, smooth), name a file name for it, bytes a std::vector<std::uint8_t>.
template <class Sink>
void make_seeds(Sink&& sink) {
  auto put = [&](const char* target, const std::string& name, const SeedBytes& bytes) {
    sink(std::string(target), name, bytes.b);
  };
  using psm::io::Format;
  for (const auto& named : seed_shapes()) {
    const std::string& name = named.first;
    const Soup& s = named.second;
    auto bytes = [&](Format f) { return psm::io::write_mesh_to_memory(f, s.x, s.y, s.z, s.tri); };
    put("ply", name + "_binary.ply", bytes(Format::ply_binary));
    put("ply", name + "_ascii.ply", bytes(Format::ply_ascii));
    put("obj", name + ".obj", bytes(Format::obj));
    put("off", name + ".off", bytes(Format::off));
    put("stl", name + "_binary.stl", bytes(Format::stl));
    // The smooth target's byte format, at two scales and with each flag.
    const std::uint8_t flags[] = {0, 4, 8, 16, 32, 64, 64 | 128 | 4};
    for (const std::uint8_t fl : flags)
      put("smooth", name + "_f" + std::to_string(fl) + ".bin",
          psm::fuzz::encode_mesh(s.x, s.y, s.z, s.tri, fl, 128 - 12));
    put("smooth", name + "_tiny.bin",
        psm::fuzz::encode_mesh(s.x, s.y, s.z, s.tri, 0, 128 - 12 - 100, 20, 230));
  }

  // A PLY with attributes (colour, quality, a skipped list) and extra elements.
  psm::io::VertexAttribute red{"red", psm::io::ScalarType::u8, {}},
      q{"quality", psm::io::ScalarType::f64, {}};
  const Soup t = psm::shapes::icosphere(0);
  for (psm::Index i = 0; i < t.num_vertices(); ++i) {
    red.data.push_back(std::byte(i * 20));
    const double v = i * 0.25;
    const auto* p = reinterpret_cast<const std::byte*>(&v);
    q.data.insert(q.data.end(), p, p + sizeof v);
  }
  const std::vector<psm::io::VertexAttribute> attrs = {red, q};
  put("ply", "attrs_binary.ply",
      psm::io::write_mesh_to_memory(Format::ply_binary, t.x, t.y, t.z, t.tri, attrs));
  put("ply", "attrs_ascii.ply",
      psm::io::write_mesh_to_memory(Format::ply_ascii, t.x, t.y, t.z, t.tri, attrs));
  {  // vertices no face uses with NaN and infinite coordinates (a scanner's empty grid points)
    Soup g = psm::shapes::icosphere(0);
    const psm::Index a = g.add(0, 0, 0), b = g.add(0, 0, 0);
    g.x[a] = std::numeric_limits<psm::Real>::quiet_NaN();
    g.y[b] = -std::numeric_limits<psm::Real>::infinity();
    auto bytes = [&](Format f) { return psm::io::write_mesh_to_memory(f, g.x, g.y, g.z, g.tri); };
    put("ply", "empty_points_binary.ply", bytes(Format::ply_binary));
    put("ply", "empty_points_ascii.ply", bytes(Format::ply_ascii));
    put("obj", "empty_points.obj", bytes(Format::obj));
    put("off", "empty_points.off", bytes(Format::off));
  }
  put("ply", "extras_ascii.ply",
      "ply\nformat ascii 1.0\ncomment made by psm_fuzz_seeds\nobj_info x\n"
      "element vertex 4\nproperty double x\nproperty double y\nproperty double z\n"
      "property list uchar float texcoord\nproperty short s\n"
      "element face 2\nproperty list uint int vertex_indices\nproperty uchar flags\n"
      "element edge 1\nproperty int vertex1\nproperty int vertex2\nend_header\n"
      "0 0 0 2 0.5 0.5 -3\n1 0 0 0 7\n1 1 0 1 0.25 1\n0 1 0 0 0\n"
      "4 0 1 2 3 9\n3 0 2 3 1\n0 1\n");
  {  // big-endian binary: one quad as a 4-gon, ushort count and uint indices, float coordinates
    std::string b = "ply\nformat binary_big_endian 1.0\nelement vertex 4\nproperty float x\n"
                    "property float y\nproperty float z\nelement face 1\n"
                    "property list ushort uint vertex_indices\nend_header\n";
    auto be32 = [&](std::uint32_t v) {
      for (int k = 3; k >= 0; --k) b.push_back(char((v >> (8 * k)) & 0xff));
    };
    const float p[4][3] = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}};
    for (const auto& v : p)
      for (const float c : v) {
        std::uint32_t u;
        std::memcpy(&u, &c, 4);
        be32(u);
      }
    b.push_back(0), b.push_back(4);
    for (std::uint32_t i = 0; i < 4; ++i) be32(i);
    put("ply", "quad_big_endian.ply", b);
  }
  put("obj", "forms.obj",
      "# corner forms, polygons, relative indices\nmtllib x.mtl\no thing\ng group\n"
      "v 0 0 0\nv 1 0 0 1\nv 1 1 0 0.5 0.5 0.5\nv 0 1 0\nvt 0 0\nvn 0 0 1\ns off\n"
      "usemtl m\nf 1/1 2/1 3/1\nf 1//1 3//1 4//1\nf -4/1/1 -3/1/1 -1/1/1\nf 1 2 3 4\n"
      "l 1 2\nfoo bar\n");
  put("ply", "tristrips.ply",
      "ply\nformat ascii 1.0\nelement vertex 6\nproperty float x\nproperty float y\n"
      "property float z\nelement tristrips 1\nproperty list int int vertex_indices\n"
      "end_header\n0 0 0\n0 1 0\n1 0 0\n1 1 0\n2 0 0\n2 1 0\n9 0 1 2 3 3 4 -1 4 5\n");
  put("obj", "vertex_colours.obj",
      "# the vertex-colour extension\nv 0 0 0 1 0 0\nv 1 0 0 0 1 0\nv 1 1 0 0 0 1\n"
      "v 0 1 0 0.5 0.25 -0\nf 1 2 3 4\n");
  put("off", "coff_quads.off",
      "# comment\nCOFF\n5 2 0\n0 0 0 255 0 0 255\n1 0 0 0 255 0 255\n1 1 0 0 0 255 255\n"
      "0 1 0 1 1 1 1\n0.5 0.5 1 0 0 0 0\n4 0 1 2 3 0.5 0.5 0.5\n3 0 1 4\n");
  put("off", "counts_next_line.off", "OFF\n# counts follow\n3 1\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n");
  put("stl", "tetra_ascii.stl",
      "solid t\n facet normal 0 0 -1\n  outer loop\n   vertex 0 0 0\n   vertex 0 1 0\n"
      "   vertex 1 0 0\n  endloop\n endfacet\n facet normal 0 -1 0\n  outer loop\n"
      "   vertex 0 0 0\n   vertex 1 0 0\n   vertex 0 0 1\n  endloop\n endfacet\n"
      " facet normal -1 0 0\n  outer loop\n   vertex 0 0 0\n   vertex 0 0 1\n   vertex 0 1 0\n"
      "  endloop\n endfacet\n facet normal 1 1 1\n  outer loop\n   vertex 1 0 0\n"
      "   vertex 0 1 0\n   vertex 0 0 1\n  endloop\n endfacet\nendsolid t\n");
  // Raw-float and coincident-vertex encodings of the smooth target.
  {
    std::vector<std::uint8_t> b = {1, 128, 128, 121, 4, 127};
    const float p[4][3] = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1e-30f}};
    for (const auto& v : p)
      for (const float c : v) {
        std::uint8_t u[4];
        std::memcpy(u, &c, 4);
        b.insert(b.end(), u, u + 4);
      }
    const std::uint8_t f[] = {0, 2, 1, 0, 1, 3, 0, 3, 2, 1, 2, 3};
    b.insert(b.end(), f, f + sizeof f);
    put("smooth", "raw_floats.bin", b);
    std::vector<std::uint8_t> c = {3, 120, 128, 121, 8, 255, 0, 0, 0, 10, 0, 0, 0, 10, 0,
                                   0, 0, 10, 10, 10, 0, 5, 5, 5, 0, 1, 2, 0, 2, 3, 4, 5, 6, 5, 6, 7};
    put("smooth", "coincident.bin", c);
  }
}

}  // namespace psm::fuzz
