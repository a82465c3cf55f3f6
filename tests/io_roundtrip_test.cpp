// Round trips through every format on generated shapes: positions bit-exact (ASCII floats use
// the shortest text that reads back exactly), triangles exact, PLY attributes byte-exact, STL
// corners welded back to the original vertices.
#include "io_test_helpers.hpp"
#include "test_support.hpp"

#include <tbb/global_control.h>

#include <array>
#include <cmath>
#include <filesystem>
#include <limits>

namespace psm::test {
namespace {

using io::Format;

struct Case {
  const char* name;
  shapes::Soup soup;
};

std::vector<Case> shapes_under_test() {
  std::vector<Case> c;
  c.push_back({"icosphere", shapes::icosphere(2)});
  auto torus = shapes::torus(2.0, 0.5, 16, 9);
  shapes::jitter(torus, 0.01, 7);  // arbitrary mantissas: the ASCII writers must keep them all
  c.push_back({"noisy_torus", torus});
  c.push_back({"cube", shapes::cube(3, 10.0)});
  c.push_back({"plane_with_hole", shapes::plane(6, 0.2)});
  c.push_back({"bowtie", shapes::bowtie()});
  // Extremes of float32: denormals, the largest finite, negative zero, many digits.
  shapes::Soup x;
  x.x = {std::numeric_limits<float>::denorm_min(), -std::numeric_limits<float>::max(), -0.0f,
         0.1f, 1e-38f};
  x.y = {std::numeric_limits<float>::max(), 1.0f / 3.0f, 123456792.0f, -0.0f, 7e-45f};
  x.z = {-1.17549435e-38f, 2.5f, -0.0f, 16777217.0f, 3.4028235e38f};
  x.tri = {0, 1, 2, 2, 3, 4, 4, 0, 2};
  c.push_back({"float_extremes", x});
  return c;
}

const Format kAllFormats[] = {Format::ply_binary, Format::ply_ascii, Format::obj, Format::off,
                              Format::stl};

const char* format_name(Format f) {
  switch (f) {
    case Format::ply_binary: return "ply_binary";
    case Format::ply_ascii: return "ply_ascii";
    case Format::obj: return "obj";
    case Format::off: return "off";
    case Format::stl: return "stl";
  }
  return "?";
}

// STL has no shared vertices: check that every corner lands on a vertex with the original
// corner's exact position (-0 read as 0, the welder's rule), and that welding recovered one
// vertex per original position.
void expect_same_corners(const io::MeshData& got, const shapes::Soup& want) {
  ASSERT_EQ(got.triangles.size(), want.tri.size());
  const auto bits = [](float v) { return std::bit_cast<std::uint32_t>(v == 0 ? 0.0f : v); };
  for (std::size_t c = 0; c < want.tri.size(); ++c) {
    const Index g = got.triangles[c], w = want.tri[c];
    ASSERT_EQ(std::bit_cast<std::uint32_t>(got.x[g]), bits(want.x[w]));
    ASSERT_EQ(std::bit_cast<std::uint32_t>(got.y[g]), bits(want.y[w]));
    ASSERT_EQ(std::bit_cast<std::uint32_t>(got.z[g]), bits(want.z[w]));
  }
  EXPECT_EQ(got.x.size(), want.x.size());  // every shape here uses each (distinct) vertex
}

TEST(IoRoundTrip, EveryFormatInMemory) {
  for (const auto& [name, soup] : shapes_under_test())
    for (const Format f : kAllFormats) {
      SCOPED_TRACE(std::string(name) + " as " + format_name(f));
      const auto bytes = io::write_mesh_to_memory(f, soup.x, soup.y, soup.z, soup.tri);
      const io::MeshData m = io::read_mesh_from_memory(bytes, f, name);
      EXPECT_TRUE(valid_mesh(m));
      EXPECT_TRUE(m.warnings.empty()) << m.warnings.front();
      if (f == Format::stl) {
        expect_same_corners(m, soup);
      } else {
        EXPECT_TRUE(same_bits(m.x, soup.x));
        EXPECT_TRUE(same_bits(m.y, soup.y));
        EXPECT_TRUE(same_bits(m.z, soup.z));
        EXPECT_EQ(m.triangles, soup.tri);
      }
    }
}

TEST(IoRoundTrip, EveryFormatThroughFiles) {
  const auto dir = scratch_dir("io_roundtrip_files");
  const auto soup = shapes::torus(3.0, 1.0, 12, 7);
  const std::pair<const char*, io::WriteOptions> outputs[] = {
      {"t.ply", {}}, {"t_ascii.ply", {true, {}}}, {"t.obj", {}}, {"t.OFF", {}}, {"t.stl", {}}};
  for (const auto& [file, opt] : outputs) {
    SCOPED_TRACE(file);
    const std::string path = (dir / file).string();
    io::write_mesh(path, soup.x, soup.y, soup.z, soup.tri, {}, opt);
    const io::MeshData m = io::read_mesh(path);
    EXPECT_TRUE(valid_mesh(m));
    if (io::format_from_path(path) == Format::stl) {
      expect_same_corners(m, soup);
    } else {
      EXPECT_TRUE(same_bits(m.x, soup.x));
      EXPECT_EQ(m.triangles, soup.tri);
    }
  }
  EXPECT_EQ(slurp((dir / "t.ply").string()).substr(0, 31), "ply\nformat binary_little_endian");
  EXPECT_EQ(slurp((dir / "t_ascii.ply").string()).substr(0, 16), "ply\nformat ascii");
  // Only the outputs are left: no temporary files.
  EXPECT_EQ(std::distance(std::filesystem::directory_iterator(dir), {}), 5);
}

TEST(IoRoundTrip, FormatOptionOverridesTheExtension) {
  const auto dir = scratch_dir("io_format_override");
  const auto soup = shapes::icosphere(1);
  const std::string path = (dir / "mesh.data").string();
  EXPECT_THROW(io::write_mesh(path, soup.x, soup.y, soup.z, soup.tri), IoError);
  io::WriteOptions opt;
  opt.format = Format::off;
  io::write_mesh(path, soup.x, soup.y, soup.z, soup.tri, {}, opt);
  const std::string text = slurp(path);
  EXPECT_EQ(text.substr(0, 4), "OFF\n");
  const io::MeshData m = io::read_mesh_from_memory(text, Format::off, path);
  EXPECT_EQ(m.triangles, soup.tri);
}

TEST(IoRoundTrip, EmptyMeshInHeaderFormats) {
  for (const Format f : {Format::ply_binary, Format::ply_ascii, Format::off, Format::stl}) {
    SCOPED_TRACE(format_name(f));
    const auto bytes = io::write_mesh_to_memory(f, {}, {}, {}, {});
    const io::MeshData m = io::read_mesh_from_memory(bytes, f, "empty");
    EXPECT_TRUE(m.x.empty());
    EXPECT_TRUE(m.triangles.empty());
  }
  // OBJ has no header: a file with no statements is not taken for an empty mesh.
  const auto obj = io::write_mesh_to_memory(Format::obj, {}, {}, {}, {});
  EXPECT_NE(io_error_of([&] { io::read_mesh_from_memory(obj, Format::obj, "e.obj"); })
                .find("no vertices or faces"),
            std::string::npos);
}

// Several attribute types, carried byte-exact through binary and ASCII PLY.
std::vector<io::VertexAttribute> sample_attributes(std::size_t nv) {
  std::vector<io::VertexAttribute> a;
  auto add = [&](const char* name, io::ScalarType t, auto gen) {
    io::VertexAttribute v{name, t, std::vector<std::byte>(nv * io::scalar_size(t))};
    for (std::size_t i = 0; i < nv; ++i) {
      const auto value = gen(i);
      std::memcpy(v.data.data() + i * sizeof value, &value, sizeof value);
    }
    a.push_back(std::move(v));
  };
  add("red", io::ScalarType::u8, [](std::size_t i) { return std::uint8_t(i * 37); });
  add("green", io::ScalarType::u8, [](std::size_t i) { return std::uint8_t(255 - i); });
  add("blue", io::ScalarType::u8, [](std::size_t) { return std::uint8_t(0); });
  add("confidence", io::ScalarType::f32, [](std::size_t i) { return float(i) / 7.0f; });
  add("quality", io::ScalarType::f64, [](std::size_t i) { return std::sqrt(double(i)) * 1e-300; });
  add("label", io::ScalarType::i16, [](std::size_t i) { return std::int16_t(-int(i) * 3); });
  add("flags", io::ScalarType::u32, [](std::size_t i) { return std::uint32_t(4000000000u - i); });
  add("offset", io::ScalarType::i8, [](std::size_t i) { return std::int8_t(int(i % 200) - 100); });
  return a;
}

TEST(IoRoundTrip, PlyAttributesCarriedExactly) {
  const auto soup = shapes::icosphere(2);
  const auto attrs = sample_attributes(soup.x.size());
  for (const Format f : {Format::ply_binary, Format::ply_ascii}) {
    SCOPED_TRACE(format_name(f));
    const auto bytes = io::write_mesh_to_memory(f, soup.x, soup.y, soup.z, soup.tri, attrs);
    const io::MeshData m = io::read_mesh_from_memory(bytes, f, "attrs.ply");
    ASSERT_EQ(m.vertex_attributes.size(), attrs.size());
    for (std::size_t k = 0; k < attrs.size(); ++k) {
      EXPECT_EQ(m.vertex_attributes[k].name, attrs[k].name);
      EXPECT_EQ(m.vertex_attributes[k].type, attrs[k].type);
      EXPECT_TRUE(m.vertex_attributes[k].data == attrs[k].data) << attrs[k].name;
    }
    EXPECT_TRUE(same_bits(m.x, soup.x));
    // And once more: read, write, read gives the same bytes (what `psm convert` relies on).
    const auto again = io::write_mesh_to_memory(f, m);
    EXPECT_TRUE(again == bytes);
  }
  // Other formats drop attributes rather than fail; OBJ keeps the colour (v x y z r g b), the
  // uchar values scaled to 0..1, and a second round trip through OBJ keeps its bytes.
  const auto obj = io::write_mesh_to_memory(Format::obj, soup.x, soup.y, soup.z, soup.tri, attrs);
  const io::MeshData c = io::read_mesh_from_memory(obj, Format::obj, "a.obj");
  ASSERT_EQ(c.vertex_attributes.size(), 3u);
  for (int k = 0; k < 3; ++k) {
    const io::VertexAttribute& a = c.vertex_attributes[std::size_t(k)];
    EXPECT_EQ(a.name, attrs[std::size_t(k)].name);
    ASSERT_EQ(a.type, io::ScalarType::f32);
    for (std::size_t i = 0; i < soup.x.size(); i += 97) {
      float v;
      std::memcpy(&v, a.data.data() + 4 * i, 4);
      EXPECT_EQ(v, float(double(std::uint8_t(attrs[std::size_t(k)].data[i])) / 255)) << i;
    }
  }
  EXPECT_TRUE(io::write_mesh_to_memory(Format::obj, c) == obj);
  for (const Format f : {Format::off, Format::stl})
    EXPECT_TRUE(io::read_mesh_from_memory(
                    io::write_mesh_to_memory(f, soup.x, soup.y, soup.z, soup.tri, attrs), f, "a")
                    .vertex_attributes.empty());
}

TEST(IoRoundTrip, AttributeNamesAndSizesValidated) {
  const auto soup = shapes::icosphere(0);
  auto write = [&](std::vector<io::VertexAttribute> a) {
    return io_error_of([&] {
      io::write_mesh_to_memory(Format::ply_binary, soup.x, soup.y, soup.z, soup.tri, a);
    });
  };
  const std::vector<std::byte> ok(soup.x.size());
  EXPECT_NE(write({{"two words", io::ScalarType::u8, ok}}).find("not usable"), std::string::npos);
  EXPECT_NE(write({{"x", io::ScalarType::u8, ok}}).find("not usable"), std::string::npos);
  EXPECT_NE(write({{"a", io::ScalarType::u8, ok}, {"a", io::ScalarType::u8, ok}}).find("twice"),
            std::string::npos);
  EXPECT_NE(write({{"a", io::ScalarType::f32, ok}}).find("expected 12 values of 4 bytes"),
            std::string::npos);
}

TEST(IoRoundTrip, WriterRejectsInconsistentMeshes) {
  const auto s = shapes::icosphere(0);
  std::vector<Index> bad = s.tri;
  bad[5] = 12;
  EXPECT_NE(io_error_of([&] { io::write_mesh_to_memory(Format::obj, s.x, s.y, s.z, bad); })
                .find("triangle 1 has vertex index 12"),
            std::string::npos);
  std::vector<Real> y = s.y;
  y.pop_back();
  EXPECT_NE(io_error_of([&] { io::write_mesh_to_memory(Format::obj, s.x, y, s.z, s.tri); })
                .find("expected equal sizes"),
            std::string::npos);
  std::vector<Real> z = s.z;
  z[3] = std::numeric_limits<Real>::quiet_NaN();
  EXPECT_NE(io_error_of([&] { io::write_mesh_to_memory(Format::stl, s.x, s.y, z, s.tri); })
                .find("vertex 3 has a non-finite coordinate"),
            std::string::npos);
  const std::vector<Index> partial(s.tri.begin(), s.tri.begin() + 4);
  EXPECT_NE(io_error_of([&] { io::write_mesh_to_memory(Format::off, s.x, s.y, s.z, partial); })
                .find("multiple of 3"),
            std::string::npos);
}

TEST(IoRoundTrip, StlWeldsCornersOfACube) {
  const auto cube = shapes::cube(2);  // 6*4+2 = 26 vertices, 48 faces
  const auto bytes = io::write_mesh_to_memory(Format::stl, cube.x, cube.y, cube.z, cube.tri);
  ASSERT_EQ(bytes.size(), 84u + 50u * 48u);
  const io::MeshData m = io::read_mesh_from_memory(bytes, Format::stl, "cube.stl");
  EXPECT_EQ(m.x.size(), 26u);
  EXPECT_EQ(m.triangles.size(), 3u * 48u);
  // First-occurrence order: the first triangle's corners become vertices 0, 1, 2.
  EXPECT_EQ(m.triangles[0], 0u);
  EXPECT_EQ(m.triangles[1], 1u);
  EXPECT_EQ(m.triangles[2], 2u);
  expect_same_corners(m, cube);
}

TEST(IoRoundTrip, FormatFromPath) {
  EXPECT_EQ(io::format_from_path("a/b.PLY"), Format::ply_binary);
  EXPECT_EQ(io::format_from_path("x.Obj"), Format::obj);
  EXPECT_EQ(io::format_from_path("x.off"), Format::off);
  EXPECT_EQ(io::format_from_path("dir.v2/x.stl"), Format::stl);
  EXPECT_THROW(io::format_from_path("a.xyz"), IoError);
  EXPECT_THROW(io::format_from_path("dir.ply/mesh"), IoError);
}

// An OBJ's texture survives a write and a read exactly (the shortest text of each float), and
// the other formats ignore it; a texture that does not fit the mesh is refused before writing.
TEST(IoRoundTrip, ObjTextureRoundTrips) {
  const shapes::Soup soup = shapes::cube(2);
  const std::size_t nf = soup.tri.size() / 3;
  io::ObjTexture t;
  for (std::size_t k = 0; k < 10; ++k)
    t.uv.push_back(float(k) / 7.0f), t.uv.push_back(0.1f * float(k));
  for (std::size_t c = 0; c < 3 * nf; ++c)
    t.corner_uv.push_back(c % 5 == 4 ? io::kNoUv : Index(c % 10));
  t.materials = {"a", "b c"};
  t.mtllib = {"scan.mtl"};
  for (std::size_t f = 0; f < nf; ++f)  // none before the first, and again in between
    t.face_material.push_back(f < 3 || f % 7 == 0 ? io::kNoMaterial : Index(f % 2));
  const auto bytes =
      io::write_mesh_to_memory(Format::obj, soup.x, soup.y, soup.z, soup.tri, {}, &t);
  const io::MeshData m = io::read_mesh_from_memory(bytes, Format::obj, "t.obj");
  EXPECT_EQ(m.triangles, soup.tri);
  EXPECT_EQ(m.obj_texture.uv, t.uv);
  EXPECT_EQ(m.obj_texture.mtllib, t.mtllib);
  // Each face's material by name (the reader numbers them in order of first use).
  ASSERT_EQ(m.obj_texture.face_material.size(), nf);
  for (std::size_t f = 0; f < nf; ++f) {
    const Index a = t.face_material[f], b = m.obj_texture.face_material[f];
    ASSERT_EQ(a == io::kNoMaterial, b == io::kNoMaterial) << f;
    if (a != io::kNoMaterial) {
      EXPECT_EQ(m.obj_texture.materials.at(b), t.materials[a]) << f;
    }
  }
  // A face with a corner without vt is written without any (OBJ has no partial corner forms).
  for (std::size_t f = 0; f < nf; ++f) {
    const bool full = t.corner_uv[3 * f] != io::kNoUv && t.corner_uv[3 * f + 1] != io::kNoUv &&
                      t.corner_uv[3 * f + 2] != io::kNoUv;
    for (int k = 0; k < 3; ++k)
      EXPECT_EQ(m.obj_texture.corner_uv[3 * f + k], full ? t.corner_uv[3 * f + k] : io::kNoUv)
          << f;
  }
  const auto ply =
      io::write_mesh_to_memory(Format::ply_ascii, soup.x, soup.y, soup.z, soup.tri, {}, &t);
  EXPECT_TRUE(io::read_mesh_from_memory(ply, Format::ply_ascii, "t.ply").obj_texture.empty());
  io::ObjTexture bad = t;
  bad.corner_uv.pop_back();
  EXPECT_THROW(io::write_mesh_to_memory(Format::obj, soup.x, soup.y, soup.z, soup.tri, {}, &bad),
               IoError);
  bad = t;
  bad.face_material[4] = 2;
  EXPECT_THROW(io::write_mesh_to_memory(Format::obj, soup.x, soup.y, soup.z, soup.tri, {}, &bad),
               IoError);
  bad = t;
  bad.materials[1] = "two\nlines";
  EXPECT_THROW(io::write_mesh_to_memory(Format::obj, soup.x, soup.y, soup.z, soup.tri, {}, &bad),
               IoError);
  // Only OBJ output reads (and checks) the texture: the other formats write the mesh.
  for (const Format f : {Format::ply_binary, Format::off, Format::stl})
    EXPECT_NO_THROW(io::write_mesh_to_memory(f, soup.x, soup.y, soup.z, soup.tri, {}, &bad));
}

// ---- polygons ------------------------------------------------------------------------------

// The face lines of an OBJ, as written ("f ..." each).
std::vector<std::string> face_lines(const std::vector<std::byte>& bytes) {
  std::vector<std::string> out;
  std::string text(reinterpret_cast<const char*>(bytes.data()), bytes.size()), line;
  for (std::size_t b = 0, e; b < text.size(); b = e + 1) {
    e = text.find('\n', b);
    if (e == std::string::npos) e = text.size();
    if (text.compare(b, 2, "f ") == 0) out.push_back(text.substr(b, e - b));
  }
  return out;
}

TEST(IoRoundTrip, QuadsAndPolygonsAreWrittenBack) {
  // A quad, a triangle, a convex pentagon and a concave hexagon (an L whose fan from its first
  // corner folds, so it is ear-clipped), over a plane grid of 4 x 3 points: psm moves vertices
  // and keeps faces, so every writer but STL writes them as the file had them, not their
  // triangles.
  std::string obj;
  for (int j = 0; j < 3; ++j)
    for (int i = 0; i < 4; ++i) obj += "v " + std::to_string(i) + " " + std::to_string(j) + " 0\n";
  // Vertex (i, j) is 1 + i + 4 j.
  obj += "f 1 2 6 5\nf 2 3 6\nf 3 4 8 7 6\nf 7 6 10 9 1 3\n";
  const io::MeshData m = io::read_mesh_from_memory(obj, Format::obj, "p.obj");
  ASSERT_EQ(m.polygons.size(), 3u);
  EXPECT_EQ(m.polygons.offsets, (std::vector<Index>{0, 4, 9, 15}));
  EXPECT_EQ(m.polygons.corners,
            (std::vector<Index>{0, 1, 5, 4, 2, 3, 7, 6, 5, 6, 5, 9, 8, 0, 2}));
  EXPECT_EQ(m.polygons.first, (std::vector<Index>{0, 3, 6}));
  EXPECT_EQ(m.polygons.end, (std::vector<Index>{2, 6, 10}));
  EXPECT_EQ(m.triangles.size(), 3u * 10);
  const std::vector<Index> fan = {6, 5, 9, 6, 9, 8, 6, 8, 0, 6, 0, 2};
  EXPECT_NE(std::vector<Index>(m.triangles.begin() + 18, m.triangles.end()), fan);
  EXPECT_EQ(face_lines(io::write_mesh_to_memory(Format::obj, m)),
            (std::vector<std::string>{"f 1 2 6 5", "f 2 3 6", "f 3 4 8 7 6", "f 7 6 10 9 1 3"}));
  for (const Format f : {Format::ply_binary, Format::ply_ascii, Format::obj, Format::off}) {
    SCOPED_TRACE(format_name(f));
    const io::MeshData back =
        io::read_mesh_from_memory(io::write_mesh_to_memory(f, m), f, "back");
    EXPECT_EQ(back.triangles, m.triangles);  // the hexagon clipped the same way again
    EXPECT_EQ(back.polygons.offsets, m.polygons.offsets);
    EXPECT_EQ(back.polygons.corners, m.polygons.corners);
    EXPECT_EQ(back.polygons.first, m.polygons.first);
    EXPECT_EQ(back.polygons.end, m.polygons.end);
  }
  const io::MeshData stl =
      io::read_mesh_from_memory(io::write_mesh_to_memory(Format::stl, m), Format::stl, "s");
  EXPECT_TRUE(stl.polygons.empty());
  EXPECT_EQ(stl.triangles.size(), m.triangles.size());
  // A file of triangles keeps no polygons.
  EXPECT_TRUE(io::read_mesh_from_memory(std::string("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"),
                                        Format::obj, "t.obj")
                  .polygons.empty());
  // A polygon of 300 corners (a disc fan-triangulated about its first corner): PLY counts it
  // with a uint list.
  std::string disc = "OFF\n300 1 0\n";
  for (int k = 0; k < 300; ++k)
    disc += std::to_string(std::cos(k * 0.0209)) + " " + std::to_string(std::sin(k * 0.0209)) +
            " 0\n";
  disc += "300";
  for (int k = 0; k < 300; ++k) disc += " " + std::to_string(k);
  const io::MeshData d = io::read_mesh_from_memory(disc + "\n", Format::off, "d.off");
  ASSERT_EQ(d.polygons.size(), 1u);
  for (const Format f : {Format::ply_binary, Format::ply_ascii}) {
    const auto bytes = io::write_mesh_to_memory(f, d);
    const std::string head(reinterpret_cast<const char*>(bytes.data()), 400);
    EXPECT_NE(head.find("property list uint int vertex_indices"), std::string::npos);
    EXPECT_EQ(io::read_mesh_from_memory(bytes, f, "d.ply").polygons.corners, d.polygons.corners);
  }
}

TEST(IoRoundTrip, PolygonsFollowTheDroppedTriangles) {
  // Quads around two degenerate ones: "1 1 2 2" loses both of its triangles (and goes), "5 6 6
  // 7" one of them (it stays, with the triangle left); the ranges after them move down.
  std::string obj;
  for (int k = 0; k < 8; ++k)
    obj += "v " + std::to_string(k % 4) + " " + std::to_string(k / 4) + " 0\n";
  obj += "f 1 2 6 5\nf 1 1 2 2\nf 2 3 7 6\nf 5 6 6 7\nf 3 4 8 7\n";
  const io::MeshData m = io::read_mesh_from_memory(obj, Format::obj, "q.obj");
  EXPECT_EQ(m.triangles.size(), 3u * 7);
  EXPECT_EQ(m.polygons.first, (std::vector<Index>{0, 2, 4, 5}));
  EXPECT_EQ(m.polygons.end, (std::vector<Index>{2, 4, 5, 7}));
  EXPECT_EQ(m.polygons.offsets, (std::vector<Index>{0, 4, 8, 12, 16}));
  EXPECT_EQ(face_lines(io::write_mesh_to_memory(Format::obj, m)),
            (std::vector<std::string>{"f 1 2 6 5", "f 2 3 7 6", "f 5 6 6 7", "f 3 4 8 7"}));
  EXPECT_FALSE(m.warnings.empty());
}

TEST(IoRoundTrip, TexturedQuadsKeepTheirCorners) {
  const std::string obj =
      "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 2 0 0\nv 2 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n"
      "vt 0.5 0.5\nusemtl a\nf 1/1 2/2 3/3 4/4\nusemtl b\nf 2/5 5/1 6/2 3/3\nf 1 3 4\n";
  const io::MeshData m = io::read_mesh_from_memory(obj, Format::obj, "t.obj");
  ASSERT_EQ(m.polygons.size(), 2u);
  EXPECT_EQ(face_lines(io::write_mesh_to_memory(Format::obj, m)),
            (std::vector<std::string>{"f 1/1 2/2 3/3 4/4", "f 2/5 5/1 6/2 3/3", "f 1 3 4"}));
  const auto bytes = io::write_mesh_to_memory(Format::obj, m);
  const std::string text(reinterpret_cast<const char*>(bytes.data()), bytes.size());
  EXPECT_NE(text.find("usemtl a\nf 1/1 2/2 3/3 4/4\nusemtl b\nf 2/5"), std::string::npos);
  // A polygon through one vertex twice with two coordinates keeps both; one with a corner
  // without any is written without (OBJ has no partial corner forms), its triangles too.
  const std::string pinched =
      "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 2 2 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n"
      "vt 0.5 0.5\nf 1/1 2/2 3/3 2/4 4/5\nf 1/1 3/3 4 5/5\n";
  const io::MeshData q = io::read_mesh_from_memory(pinched, Format::obj, "p.obj");
  const auto qb = io::write_mesh_to_memory(Format::obj, q);
  EXPECT_EQ(face_lines(qb), (std::vector<std::string>{"f 1/1 2/2 3/3 2/4 4/5", "f 1 3 4 5"}));
  const io::MeshData back = io::read_mesh_from_memory(qb, Format::obj, "back.obj");
  EXPECT_EQ(std::vector<Index>(back.obj_texture.corner_uv.begin(),
                               back.obj_texture.corner_uv.begin() + 9),
            std::vector<Index>(q.obj_texture.corner_uv.begin(),
                               q.obj_texture.corner_uv.begin() + 9));
}

TEST(IoRoundTrip, ObjectsGroupsAndSmoothingGroupsAreWrittenBack) {
  // A part of a CAD export keeps its name through psm: each face's o, g and s, the lines written
  // where they change (a quad's from its first triangle); faces before any are in none.
  const std::string obj =
      "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3\no car\ng body paint\ns 1\nf 1 3 4\n"
      "g wheel\ns off\nf 2 3 4\nf 1 2 3 4\no bike\nf 1 2 4\ng\nf 1 2 3\n";
  const io::MeshData m = io::read_mesh_from_memory(obj, Format::obj, "g.obj");
  ASSERT_EQ(m.obj_texture.face_group.size(), 7u);
  const auto& g = m.obj_texture.groups;
  auto lines = [&](std::size_t f) { return g.at(m.obj_texture.face_group[f]); };
  using L = std::array<std::string, 3>;
  EXPECT_EQ(lines(0), (L{"", "", ""}));
  EXPECT_EQ(lines(1), (L{"o car", "g body paint", "s 1"}));
  EXPECT_EQ(lines(2), (L{"o car", "g wheel", "s off"}));
  EXPECT_EQ(lines(4), lines(2));
  EXPECT_EQ(lines(5), (L{"o bike", "g wheel", "s off"}));
  EXPECT_EQ(lines(6), (L{"o bike", "g", "s off"}));
  const auto bytes = io::write_mesh_to_memory(Format::obj, m);
  const std::string text(reinterpret_cast<const char*>(bytes.data()), bytes.size());
  EXPECT_NE(text.find("f 1 2 3\no car\ng body paint\ns 1\nf 1 3 4\ng wheel\ns off\nf 2 3 4\n"
                      "f 1 2 3 4\no bike\nf 1 2 4\ng\nf 1 2 3\n"),
            std::string::npos)
      << text;
  const io::MeshData back = io::read_mesh_from_memory(bytes, Format::obj, "back.obj");
  EXPECT_EQ(back.obj_texture.groups, g);
  EXPECT_EQ(back.obj_texture.face_group, m.obj_texture.face_group);
  // A statement continued on the next line ('\' ending its line) is read whole, and written on
  // one line (written as read, the backslash would swallow the face after it: a fuzz finding).
  const io::MeshData c = io::read_mesh_from_memory(
      std::string("v 0 0 0\nv 1 0 0\nv 0 1 0\ng a \\\n  b\\\nf 1 2 3\nusemtl m\\\nf 1 3 2\n"
                  "f 2 1 3\n"),
      Format::obj, "c.obj");
  ASSERT_EQ(c.triangles.size(), 3u);  // the lines after the continuations are not faces
  EXPECT_EQ(c.obj_texture.groups.back()[1], "g a b f 1 2 3");
  EXPECT_EQ(c.obj_texture.materials, (std::vector<std::string>{"m f 1 3 2"}));
  const auto cb = io::write_mesh_to_memory(Format::obj, c);
  const io::MeshData cr = io::read_mesh_from_memory(cb, Format::obj, "cr.obj");
  EXPECT_EQ(cr.triangles, c.triangles);
  EXPECT_EQ(cr.obj_texture.groups, c.obj_texture.groups);
  EXPECT_EQ(cr.obj_texture.materials, c.obj_texture.materials);
  // A backslash left at the end of a statement (two, over an empty line) is dropped: written,
  // it would continue the line and swallow the next (mtllib: the first vertex).
  for (const char* head :
       {"g a\\\\\n\n", "mtllib a\\\\\n\n", "usemtl m\\\\\r\n\r\n", "o \\\\\n \n"}) {
    SCOPED_TRACE(head);
    const io::MeshData e = io::read_mesh_from_memory(
        std::string(head) + "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", Format::obj, "e.obj");
    const io::MeshData er =
        io::read_mesh_from_memory(io::write_mesh_to_memory(Format::obj, e), Format::obj, "er");
    EXPECT_EQ(er.x, e.x);
    EXPECT_EQ(er.triangles, e.triangles);
    EXPECT_EQ(er.obj_texture.groups, e.obj_texture.groups);
    EXPECT_EQ(er.obj_texture.materials, e.obj_texture.materials);
    EXPECT_EQ(er.obj_texture.mtllib, e.obj_texture.mtllib);
  }
  // A degenerate face dropped takes its entry along; the rest stay with their faces.
  const io::MeshData d = io::read_mesh_from_memory(
      std::string("v 0 0 0\nv 1 0 0\nv 0 1 0\ng a\nf 1 1 2\ng b\nf 1 2 3\n"), Format::obj,
      "d.obj");
  ASSERT_EQ(d.obj_texture.face_group.size(), 1u);
  EXPECT_EQ(d.obj_texture.groups[d.obj_texture.face_group[0]][1], "g b");
  // Lines that would not read back are refused.
  io::ObjTexture bad = m.obj_texture;
  bad.groups[1][1] = "gx";
  EXPECT_THROW(io::write_mesh_to_memory(Format::obj, m.x, m.y, m.z, m.triangles, {}, &bad,
                                        nullptr, &m.polygons),
               IoError);
  bad = m.obj_texture, bad.face_group[2] = 99;
  EXPECT_THROW(io::write_mesh_to_memory(Format::obj, m.x, m.y, m.z, m.triangles, {}, &bad,
                                        nullptr, &m.polygons),
               IoError);
  // A line unset from one face to the next (the file would keep the old one), and a line or
  // name ending in a backslash (it would continue onto the next line).
  bad = m.obj_texture, bad.face_group[2] = 0;  // face 1 in "o car", face 2 in no object
  EXPECT_THROW(io::write_mesh_to_memory(Format::obj, m.x, m.y, m.z, m.triangles, {}, &bad,
                                        nullptr, &m.polygons),
               IoError);
  bad = m.obj_texture, bad.groups[1][1] = "g body\\";
  EXPECT_THROW(io::write_mesh_to_memory(Format::obj, m.x, m.y, m.z, m.triangles, {}, &bad,
                                        nullptr, &m.polygons),
               IoError);
  bad = m.obj_texture, bad.mtllib = {"a.mtl\\"};
  EXPECT_THROW(io::write_mesh_to_memory(Format::obj, m.x, m.y, m.z, m.triangles, {}, &bad,
                                        nullptr, &m.polygons),
               IoError);
}

TEST(IoRoundTrip, WriterRejectsInconsistentPolygons) {
  const shapes::Soup s = shapes::cube(1);  // 12 triangles
  io::Polygons p;
  p.offsets = {0, 4}, p.corners = {0, 1, 2, 3}, p.first = {0}, p.end = {2};
  auto write = [&](const io::Polygons& q) {
    return io::write_mesh_to_memory(Format::obj, s.x, s.y, s.z, s.tri, {}, nullptr, nullptr, &q);
  };
  EXPECT_NO_THROW(write(p));
  io::Polygons bad = p;
  bad.corners[2] = 99;  // no such vertex
  EXPECT_THROW(write(bad), IoError);
  bad = p, bad.end = {13};  // past the triangles
  EXPECT_THROW(write(bad), IoError);
  bad = p, bad.offsets = {0, 3}, bad.corners = {0, 1, 2};  // a triangle is no polygon
  EXPECT_THROW(write(bad), IoError);
  bad = p, bad.offsets = {0, 4, 8}, bad.corners = {0, 1, 2, 3, 4, 5, 6, 7}, bad.first = {0, 1},
  bad.end = {2, 3};  // overlapping ranges
  EXPECT_THROW(write(bad), IoError);
  bad = p, bad.offsets = {0, 5};  // offsets past the corners
  EXPECT_THROW(write(bad), IoError);
  bad = p, bad.offsets = {1, 4};  // not from 0
  EXPECT_THROW(write(bad), IoError);
  // Offsets whose + 4 would wrap in 32 bits (then read some 4G corners).
  bad = p, bad.offsets = {0, 0xFFFFFFFEu, 4}, bad.first = {0, 2}, bad.end = {1, 3};
  EXPECT_THROW(write(bad), IoError);
  // Corner texture coordinates: one a corner, each a vt of the texture (checked with one).
  io::ObjTexture t;
  t.uv = {0, 0, 1, 0, 1, 1};
  bad = p, bad.corner_uv = {0, 1, 2};
  EXPECT_THROW(io::write_mesh_to_memory(Format::obj, s.x, s.y, s.z, s.tri, {}, &t, nullptr, &bad),
               IoError);
  bad.corner_uv = {0, 1, 2, 3};
  EXPECT_THROW(io::write_mesh_to_memory(Format::obj, s.x, s.y, s.z, s.tri, {}, &t, nullptr, &bad),
               IoError);
  bad.corner_uv = {0, 1, 2, io::kNoUv};
  EXPECT_NO_THROW(
      io::write_mesh_to_memory(Format::obj, s.x, s.y, s.z, s.tri, {}, &t, nullptr, &bad));
  // STL writes triangles and does not look at them.
  EXPECT_NO_THROW(io::write_mesh_to_memory(Format::stl, s.x, s.y, s.z, s.tri, {}, nullptr,
                                           nullptr, &bad));
}

// ---- attributes that follow the positions --------------------------------------------------

// The refreshed normals are the same bits for any thread count (a mesh of several chunks).
TEST(IoAttributes, RefreshedNormalsDoNotDependOnTheThreadCount) {
  const shapes::Soup soup = shapes::icosphere(6);  // 40,962 vertices: 5 chunks of 8,192
  const Mesh m = shapes::mesh(soup);
  const std::size_t n = m.num_vertices();
  std::vector<Real> x(m.x.begin(), m.x.end()), y(m.y.begin(), m.y.end()),
      z(m.z.begin(), m.z.end());
  for (std::size_t i = 0; i < n; i += 3) x[i] *= 1.01f;
  const auto run = [&](int threads) {
    tbb::global_control gc(tbb::global_control::max_allowed_parallelism, std::size_t(threads));
    std::vector<io::VertexAttribute> a;
    for (const char* name : {"nx", "ny", "nz"})
      a.push_back(io::VertexAttribute{name, io::ScalarType::f32,
                                      std::vector<std::byte>(4 * n, std::byte{0})});
    EXPECT_EQ(io::refresh_normal_attributes(a, view(m), x, y, z),
              io::NormalAttributes::recomputed);
    return a;
  };
  const auto one = run(1), two = run(2);
  for (int d = 0; d < 3; ++d) EXPECT_EQ(one[d].data, two[d].data) << d;
}

template <class T>
io::VertexAttribute attribute_of(const std::string& name, io::ScalarType type,
                                 const std::vector<T>& v) {
  io::VertexAttribute a{name, type, std::vector<std::byte>(v.size() * sizeof(T))};
  std::memcpy(a.data.data(), v.data(), a.data.size());
  return a;
}
template <class T>
std::vector<T> values_of(const io::VertexAttribute& a) {
  std::vector<T> v(a.data.size() / sizeof(T));
  std::memcpy(v.data(), a.data.data(), a.data.size());
  return v;
}

// nx, ny, nz become the normals of the moved surface where a star moved, stay where none did,
// keep the file's orientation and type; other attributes stay; types that cannot hold a unit
// normal are kept; without all three nothing happens.
TEST(IoAttributes, NormalsFollowTheMovedPositions) {
  const shapes::Soup soup = shapes::icosphere(2);
  const Mesh m = shapes::mesh(soup);
  const MeshView before = view(m);
  const std::size_t n = m.num_vertices();
  std::vector<float> rx(n), ry(n), rz(n);  // the file's normals: radial (outward)
  for (std::size_t i = 0; i < n; ++i) {
    const float r = std::sqrt(m.x[i] * m.x[i] + m.y[i] * m.y[i] + m.z[i] * m.z[i]);
    rx[i] = m.x[i] / r, ry[i] = m.y[i] / r, rz[i] = m.z[i] / r;
  }
  // Moved: every vertex along its radius by a varying amount.
  std::vector<Real> x(n), y(n), z(n);
  for (std::size_t i = 0; i < n; ++i) {
    const float s = 1.0f + 0.05f * float(shapes::hash_unit(3, Index(i)));
    x[i] = m.x[i] * s, y[i] = m.y[i] * s, z[i] = m.z[i] * s;
  }
  MeshView moved = before;
  moved.x = x, moved.y = y, moved.z = z;
  std::vector<float> ex(n), ey(n), ez(n);
  vertex_normals(moved, ex, ey, ez);
  std::vector<double> dx(n), dy(n), dz(n);
  vertex_normals(moved, Span<double>(dx), Span<double>(dy), Span<double>(dz));
  const std::vector<std::uint8_t> red(n, 7);
  for (const bool flipped : {false, true}) {
    const float sg = flipped ? -1.0f : 1.0f;
    std::vector<float> ox(n), oy(n), oz(n);
    for (std::size_t i = 0; i < n; ++i) ox[i] = sg * rx[i], oy[i] = sg * ry[i], oz[i] = sg * rz[i];
    std::vector<io::VertexAttribute> a{attribute_of("red", io::ScalarType::u8, red),
                                       attribute_of("nx", io::ScalarType::f32, ox),
                                       attribute_of("ny", io::ScalarType::f32, oy),
                                       attribute_of("nz", io::ScalarType::f32, oz)};
    ASSERT_EQ(io::refresh_normal_attributes(a, before, x, y, z), io::NormalAttributes::recomputed);
    EXPECT_EQ(values_of<std::uint8_t>(a[0]), red);
    const auto gx = values_of<float>(a[1]), gy = values_of<float>(a[2]),
               gz = values_of<float>(a[3]);
    for (std::size_t i = 0; i < n; ++i) {
      EXPECT_EQ(gx[i], sg * ex[i]) << i;
      EXPECT_EQ(gy[i], sg * ey[i]) << i;
      EXPECT_EQ(gz[i], sg * ez[i]) << i;
    }
  }
  // Double attributes stay double.
  {
    std::vector<double> ox(rx.begin(), rx.end()), oy(ry.begin(), ry.end()),
        oz(rz.begin(), rz.end());
    std::vector<io::VertexAttribute> a{attribute_of("nx", io::ScalarType::f64, ox),
                                       attribute_of("ny", io::ScalarType::f64, oy),
                                       attribute_of("nz", io::ScalarType::f64, oz)};
    ASSERT_EQ(io::refresh_normal_attributes(a, before, x, y, z), io::NormalAttributes::recomputed);
    EXPECT_EQ(a[0].type, io::ScalarType::f64);
    EXPECT_EQ(values_of<double>(a[0]), dx);  // computed in double, not rounded to float
    EXPECT_EQ(values_of<double>(a[2]), dz);
  }
  // Only vertex 0 moves: its star's normals change, every other vertex keeps the file's.
  {
    std::vector<Real> px(m.x.begin(), m.x.end()), py(m.y.begin(), m.y.end()),
        pz(m.z.begin(), m.z.end());
    px[0] *= 1.1f, py[0] *= 1.1f, pz[0] *= 1.1f;
    std::vector<io::VertexAttribute> a{attribute_of("nx", io::ScalarType::f32, rx),
                                       attribute_of("ny", io::ScalarType::f32, ry),
                                       attribute_of("nz", io::ScalarType::f32, rz)};
    ASSERT_EQ(io::refresh_normal_attributes(a, before, px, py, pz),
              io::NormalAttributes::recomputed);
    const auto gx = values_of<float>(a[0]);
    std::vector<bool> in_star(n, false);
    in_star[0] = true;
    for (Index k = m.vv_offsets[0]; k < m.vv_offsets[1]; ++k) in_star[m.vv[k]] = true;
    std::size_t changed = 0;
    for (std::size_t i = 0; i < n; ++i) {
      if (!in_star[i]) {
        EXPECT_EQ(gx[i], rx[i]) << i;
      }
      changed += gx[i] != rx[i];
    }
    EXPECT_GT(changed, 3u);  // the moved vertex's neighbours tilt
  }
  // One NaN among inward normals does not decide the orientation: still all inward.
  {
    std::vector<float> ix(n), iy(n), iz(n);
    for (std::size_t i = 0; i < n; ++i) ix[i] = -rx[i], iy[i] = -ry[i], iz[i] = -rz[i];
    ix[7] = std::numeric_limits<float>::quiet_NaN();
    std::vector<io::VertexAttribute> a{attribute_of("nx", io::ScalarType::f32, ix),
                                       attribute_of("ny", io::ScalarType::f32, iy),
                                       attribute_of("nz", io::ScalarType::f32, iz)};
    ASSERT_EQ(io::refresh_normal_attributes(a, before, x, y, z), io::NormalAttributes::recomputed);
    const auto gz = values_of<float>(a[2]);
    for (std::size_t i = 0; i < n; ++i) EXPECT_EQ(gz[i], -ez[i]) << i;
  }
  // Two parts, each keeping its own orientation: beside the sphere with outward normals a small
  // one (42 vertices) whose normals point inward keeps them inward (one vote for the whole file
  // had turned it outward with the majority).
  {
    shapes::Soup two = soup;
    const shapes::Soup small = shapes::icosphere(1);
    const Index off = two.num_vertices();
    for (Index i = 0; i < small.num_vertices(); ++i)
      two.add(small.x[i] + 5, small.y[i], small.z[i]);
    for (std::size_t k = 0; k < small.tri.size(); k += 3)
      two.face(off + small.tri[k], off + small.tri[k + 1], off + small.tri[k + 2]);
    const Mesh m2 = shapes::mesh(two);
    const std::size_t n2 = m2.num_vertices();
    std::vector<float> ox(n2), oy(n2), oz(n2);
    std::vector<Real> x2(n2), y2(n2), z2(n2);
    for (std::size_t i = 0; i < n2; ++i) {
      const bool second = i >= std::size_t(off);
      const float cx = second ? 5.0f : 0.0f, px = m2.x[i] - cx;
      const float r = std::sqrt(px * px + m2.y[i] * m2.y[i] + m2.z[i] * m2.z[i]);
      const float sg = second ? -1.0f : 1.0f;
      ox[i] = sg * px / r, oy[i] = sg * m2.y[i] / r, oz[i] = sg * m2.z[i] / r;
      const float s = 1.0f + 0.05f * float(shapes::hash_unit(5, Index(i)));
      x2[i] = cx + px * s, y2[i] = m2.y[i] * s, z2[i] = m2.z[i] * s;
    }
    MeshView moved2 = view(m2);
    moved2.x = x2, moved2.y = y2, moved2.z = z2;
    std::vector<float> e2x(n2), e2y(n2), e2z(n2);
    vertex_normals(moved2, e2x, e2y, e2z);
    std::vector<io::VertexAttribute> a{attribute_of("nx", io::ScalarType::f32, ox),
                                       attribute_of("ny", io::ScalarType::f32, oy),
                                       attribute_of("nz", io::ScalarType::f32, oz)};
    ASSERT_EQ(io::refresh_normal_attributes(a, view(m2), x2, y2, z2),
              io::NormalAttributes::recomputed);
    const auto gx = values_of<float>(a[0]);
    for (std::size_t i = 0; i < n2; ++i)
      EXPECT_EQ(gx[i], (i >= std::size_t(off) ? -1.0f : 1.0f) * e2x[i]) << i;
  }
  // Quantised normals are kept; without nz nothing is done; a wrong size is an error.
  {
    const std::vector<std::int8_t> q(n, 1);
    std::vector<io::VertexAttribute> a{attribute_of("nx", io::ScalarType::i8, q),
                                       attribute_of("ny", io::ScalarType::i8, q),
                                       attribute_of("nz", io::ScalarType::i8, q)};
    EXPECT_EQ(io::refresh_normal_attributes(a, before, x, y, z), io::NormalAttributes::kept);
    EXPECT_EQ(values_of<std::int8_t>(a[1]), q);
    std::vector<io::VertexAttribute> two{attribute_of("nx", io::ScalarType::f32, rx),
                                         attribute_of("ny", io::ScalarType::f32, ry)};
    EXPECT_EQ(io::refresh_normal_attributes(two, before, x, y, z), io::NormalAttributes::absent);
    EXPECT_EQ(values_of<float>(two[0]), rx);
    std::vector<io::VertexAttribute> bad{attribute_of("nx", io::ScalarType::f32, rx),
                                         attribute_of("ny", io::ScalarType::f32, ry),
                                         attribute_of("nz", io::ScalarType::f32,
                                                      std::vector<float>(n - 1))};
    EXPECT_THROW(io::refresh_normal_attributes(bad, before, x, y, z), IoError);
  }
}

}  // namespace
}  // namespace psm::test
