// Each reader on hand-written files: the variants of each format it must accept (big-endian
// PLY, extra properties and elements, polygons, OBJ corner forms and negative indices, OFF
// colours and comments, ASCII STL), and the errors it must give, with line or byte offset.
#include "io_test_helpers.hpp"

#include <gmock/gmock.h>
#include <tbb/global_control.h>

#include <array>

namespace psm::test {
namespace {

using io::Format;
using ::testing::AllOf;
using ::testing::HasSubstr;

io::MeshData read(const std::string& text, Format f, const std::string& name = "t") {
  return io::read_mesh_from_memory(text, f, name);
}
std::string error(const std::string& text, Format f, const std::string& name = "t") {
  return io_error_of([&] { read(text, f, name); });
}

const std::vector<Index> kQuadAndPentagon = {0, 1, 2, 0, 2, 3, 1, 4, 5, 1, 5, 6, 1, 6, 2};

// ---- PLY --------------------------------------------------------------------------------

const std::string kPlyHead = "ply\nformat ascii 1.0\n";

TEST(IoPly, BigEndianAllScalarTypes) {
  // x as double, y as float, z as short; attributes of the other types; list count ushort with
  // uint indices; a quad. Everything big-endian, written here byte by byte.
  ByteWriter b(true);
  b.text("ply\nformat binary_big_endian 1.0\ncomment hand-made\nobj_info nothing\n"
         "element vertex 4\nproperty float64 x\nproperty float32 y\nproperty int16 z\n"
         "property int8 a\nproperty uint8 b\nproperty uint16 c\nproperty int32 d\n"
         "property uint e\nelement face 1\nproperty list ushort uint vertex_indices\n"
         "end_header\n");
  for (int i = 0; i < 4; ++i)
    b.put(double(i) + 0.25).put(float(-i)).put(std::int16_t(100 * i)).put(std::int8_t(-i))
        .put(std::uint8_t(200 + i)).put(std::uint16_t(60000 + i)).put(std::int32_t(-70000 * i))
        .put(std::uint32_t(3000000000u + i));
  b.put(std::uint16_t(4)).put(0u).put(1u).put(2u).put(3u);
  const auto m = read(b.str(), Format::ply_binary);
  ASSERT_TRUE(valid_mesh(m));
  EXPECT_EQ(m.x, (std::vector<Real>{0.25f, 1.25f, 2.25f, 3.25f}));
  EXPECT_EQ(m.y, (std::vector<Real>{0.0f, -1.0f, -2.0f, -3.0f}));
  EXPECT_EQ(m.z, (std::vector<Real>{0.0f, 100.0f, 200.0f, 300.0f}));
  EXPECT_EQ(m.triangles, (std::vector<Index>{0, 1, 2, 0, 2, 3}));
  ASSERT_EQ(m.vertex_attributes.size(), 5u);
  auto value = [&](std::size_t k, std::size_t i, auto zero) {
    decltype(zero) v;
    std::memcpy(&v, m.vertex_attributes[k].data.data() + i * sizeof v, sizeof v);
    return v;
  };
  EXPECT_EQ(m.vertex_attributes[0].type, io::ScalarType::i8);
  EXPECT_EQ(value(0, 3, std::int8_t()), -3);
  EXPECT_EQ(value(1, 2, std::uint8_t()), 202);
  EXPECT_EQ(value(2, 1, std::uint16_t()), 60001);
  EXPECT_EQ(value(3, 3, std::int32_t()), -210000);
  EXPECT_EQ(value(4, 2, std::uint32_t()), 3000000002u);
  EXPECT_EQ(m.vertex_attributes[4].name, "e");
}

TEST(IoPly, BigEndianFloatVertices) {
  // The common layout, but big-endian: not the native fast path.
  ByteWriter b(true);
  b.text("ply\nformat binary_big_endian 1.0\nelement vertex 3\nproperty float x\n"
         "property float y\nproperty float z\nelement face 1\n"
         "property list uchar int vertex_indices\nend_header\n");
  b.put(1.5f).put(2.5f).put(-3.5f).put(0.1f).put(0.2f).put(0.3f).put(7.0f).put(8.0f).put(9.0f);
  b.put(std::uint8_t(3)).put(2).put(0).put(1);
  const auto m = read(b.str(), Format::ply_binary);
  EXPECT_EQ(m.x, (std::vector<Real>{1.5f, 0.1f, 7.0f}));
  EXPECT_EQ(m.z, (std::vector<Real>{-3.5f, 0.3f, 9.0f}));
  EXPECT_EQ(m.triangles, (std::vector<Index>{2, 0, 1}));
}

// The same mesh with extra face properties around the index list and extra elements, in ASCII
// and little-endian binary: both must skip them record by record.
// A PLY header's comment and obj_info lines (provenance, MeshLab's "comment TextureFile ...")
// are read, whole and in order, and written back to PLY before the writer's own comment, which
// the reader does not keep: a file read and written again keeps its bytes. Lines that would not
// be header lines of their own are refused.
TEST(IoPly, HeaderCommentsAreCarried) {
  const std::string text = "ply\nformat ascii 1.0\ncomment source: a scanner\n"
                           "obj_info\tmade 2026\ncomment written by psm\ncomment\n"
                           "comment TextureFile t.png  \r\nelement vertex 3\nproperty float x\n"
                           "property float y\nproperty float z\nelement face 1\n"
                           "property list uchar int vertex_indices\nend_header\n"
                           "0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n";
  const auto m = read(text, Format::ply_ascii);
  EXPECT_EQ(m.ply_comments, (std::vector<std::string>{"comment source: a scanner",
                                                      "obj_info made 2026", "comment",
                                                      "comment TextureFile t.png"}));
  for (const Format f : {Format::ply_ascii, Format::ply_binary}) {
    const auto bytes = io::write_mesh_to_memory(f, m);
    const std::string out(reinterpret_cast<const char*>(bytes.data()), bytes.size());
    EXPECT_THAT(out, HasSubstr(" 1.0\ncomment source: a scanner\nobj_info made 2026\ncomment\n"
                               "comment TextureFile t.png\ncomment written by psm\nelement"));
    const auto again = read(out, f);
    EXPECT_EQ(again.ply_comments, m.ply_comments);
    EXPECT_TRUE(io::write_mesh_to_memory(f, again) == bytes);
  }
  const auto obj = io::write_mesh_to_memory(Format::obj, m);  // OBJ has no place for them
  EXPECT_EQ(std::string(reinterpret_cast<const char*>(obj.data()), obj.size()).find("scanner"),
            std::string::npos);
  for (const char* bad : {"comment a\nend_header", "foo", "commentary"}) {
    io::MeshData b = m;
    b.ply_comments = {bad};
    EXPECT_THAT(io_error_of([&] { io::write_mesh_to_memory(Format::ply_binary, b); }),
                HasSubstr("is not usable (expected 'comment ...' or 'obj_info ...' on one line)"));
    EXPECT_NO_THROW(io::write_mesh_to_memory(Format::obj, b));
  }
}

// Triangle strips (a "tristrips" element, as older Stanford and Cyberware scans have them):
// each run between -1s gives its triangles with the strip's orientation kept (every second one
// reversed); the degenerate triangles that join strips are skipped without a warning; an index
// out of range is still an error; a face element, when there is one, is read instead.
TEST(IoPly, TriangleStrips) {
  const std::string v6 = "0 0 0\n0 1 0\n1 0 0\n1 1 0\n2 0 0\n2 1 0\n";
  const std::string head = "ply\nformat ascii 1.0\nelement vertex 6\nproperty float x\n"
                           "property float y\nproperty float z\n";
  const std::string strips = "element tristrips 1\nproperty list int int vertex_indices\n";
  // One strip of 6, a join (5 5 4: degenerate), then a strip of 3.
  const auto m = read(head + strips + "end_header\n" + v6 + "13 0 1 2 3 4 5 5 4 -1 4 2 5 -1\n",
                      Format::ply_ascii);
  const std::vector<Index> want = {0, 1, 2, 2, 1, 3, 2, 3, 4, 4, 3, 5, 4, 2, 5};
  EXPECT_EQ(m.triangles, want);
  EXPECT_TRUE(m.warnings.empty()) << m.warnings[0];
  ByteWriter b;
  b.text("ply\nformat binary_little_endian 1.0\nelement vertex 6\nproperty float x\n"
         "property float y\nproperty float z\nelement tristrips 2\n"
         "property list uchar uint vertex_indices\nend_header\n");
  for (const float c : {0.f, 0.f, 0.f, 0.f, 1.f, 0.f, 1.f, 0.f, 0.f, 1.f, 1.f, 0.f, 2.f, 0.f, 0.f,
                        2.f, 1.f, 0.f})
    b.put(c);
  b.put(std::uint8_t(7));
  for (const std::uint32_t v : {0u, 1u, 2u, 3u, 4u, 5u, 0xFFFFFFFFu}) b.put(v);
  b.put(std::uint8_t(3)).put(4u).put(2u).put(5u);
  EXPECT_EQ(read(b.str(), Format::ply_binary).triangles, want);
  EXPECT_THAT(error(head + strips + "end_header\n" + v6 + "4 0 1 2 6\n", Format::ply_ascii),
              HasSubstr("line 16: face 0 has vertex index 6; expected 0 to 6 - 1"));
  EXPECT_THAT(error(head + strips + "end_header\n" + v6 + "4 0 1 2 -2\n", Format::ply_ascii),
              HasSubstr("has vertex index -2"));
  EXPECT_THAT(error(head + strips + "end_header\n" + v6 + "5 0 0 1 -1 2\n", Format::ply_ascii),
              HasSubstr("6 vertices but no faces"));  // every strip degenerate or short
  const auto faces = read(head + "element face 1\nproperty list uchar int vertex_indices\n" +
                          strips + "end_header\n" + v6 + "3 0 2 1\n4 0 1 2 3\n",
                          Format::ply_ascii);
  EXPECT_EQ(faces.triangles, (std::vector<Index>{0, 2, 1}));
}

TEST(IoPly, ExtraFacePropertiesAndElementsSkipped) {
  const std::string header_tail =
      "element vertex 7\nproperty float x\nproperty float y\nproperty float z\n"
      "element material 2\nproperty list uchar float coefficients\nproperty uchar id\n"
      "element face 2\nproperty uchar red\nproperty list uchar int vertex_indices\n"
      "property list int float texcoord\nproperty double quality\n"
      "element edge 1\nproperty int vertex1\nproperty int vertex2\nend_header\n";
  std::string ascii = kPlyHead + header_tail;
  for (int i = 0; i < 7; ++i) ascii += std::to_string(i) + " " + std::to_string(i * 2) + " 0.5\n";
  ascii += "3 0.5 1 2 9\n0 4\n";
  ascii += "255 4 0 1 2 3 2 0.5 0.25 1e-3\n\n7 5 1 4 5 6 2 0 0.5\n";
  ascii += "0 6\n";
  ByteWriter b;
  b.text("ply\nformat binary_little_endian 1.0\n" + header_tail);
  for (int i = 0; i < 7; ++i) b.put(float(i)).put(float(i * 2)).put(0.5f);
  b.put(std::uint8_t(3)).put(0.5f).put(1.0f).put(2.0f).put(std::uint8_t(9));
  b.put(std::uint8_t(0)).put(std::uint8_t(4));
  b.put(std::uint8_t(255)).put(std::uint8_t(4)).put(0).put(1).put(2).put(3);
  b.put(2).put(0.5f).put(0.25f).put(1e-3);
  b.put(std::uint8_t(7)).put(std::uint8_t(5)).put(1).put(4).put(5).put(6).put(2);
  b.put(0).put(0.5);
  b.put(0).put(6);
  for (const auto& [text, f] : {std::pair{ascii, Format::ply_ascii}, {b.str(), Format::ply_binary}}) {
    SCOPED_TRACE(f == Format::ply_ascii ? "ascii" : "binary");
    const auto m = read(text, f);
    ASSERT_TRUE(valid_mesh(m));
    EXPECT_EQ(m.x.size(), 7u);
    EXPECT_EQ(m.y[6], 12.0f);
    EXPECT_EQ(m.triangles, kQuadAndPentagon);
    EXPECT_TRUE(m.vertex_attributes.empty());
    ASSERT_EQ(m.warnings.size(), 1u);
    EXPECT_THAT(m.warnings[0], HasSubstr("face properties ignored: red, texcoord, quality"));
  }
}

TEST(IoPly, TrailingBytesAreIgnoredWithAWarning) {
  const auto mesh = shapes::icosphere(0);
  const std::string ply = text_of(
      io::write_mesh_to_memory(Format::ply_binary, mesh.x, mesh.y, mesh.z, mesh.tri));
  const auto m = read(ply + "xyz", Format::ply_binary);
  EXPECT_EQ(m.triangles, mesh.tri);
  ASSERT_EQ(m.warnings.size(), 1u);
  EXPECT_EQ(m.warnings[0], "3 bytes after the last element ignored");
  // ASCII: trailing blank lines are not worth a warning, trailing text is.
  const std::string ascii = text_of(
      io::write_mesh_to_memory(Format::ply_ascii, mesh.x, mesh.y, mesh.z, mesh.tri));
  EXPECT_TRUE(read(ascii + "\n\n  \n", Format::ply_ascii).warnings.empty());
  EXPECT_EQ(read(ascii + "junk\n", Format::ply_ascii).warnings.at(0),
            "5 bytes after the last element ignored");
}

TEST(IoPly, FaceElementBeforeVertexElement) {
  const auto m = read(kPlyHead +
                          "element face 1\nproperty list uchar uint vertex_index\n"
                          "element vertex 3\nproperty float z\nproperty float y\nproperty float x\n"
                          "end_header\n3 2 1 0\n1 2 3\n4 5 6\n7 8 9\n",
                      Format::ply_ascii);
  EXPECT_EQ(m.x, (std::vector<Real>{3, 6, 9}));
  EXPECT_EQ(m.z, (std::vector<Real>{1, 4, 7}));
  EXPECT_EQ(m.triangles, (std::vector<Index>{2, 1, 0}));
}

TEST(IoPly, AsciiAttributesAndCrLf) {
  const auto m = read("ply\r\nformat ascii 1.0\r\nelement vertex 3\r\nproperty float x\r\n"
                      "property float y\r\nproperty float z\r\nproperty uchar red\r\n"
                      "property float confidence\r\nproperty list uchar int ignored\r\n"
                      "element face 1\r\nproperty list uchar int vertex_indices\r\nend_header\r\n"
                      "0 0 0 255 0.5 0\r\n1 0 0 7 +1e-7 2 5 5\r\n0 1 0 0 -0.25 1 9\r\n"
                      "3 0 1 2\r\n",
                      Format::ply_ascii);
  ASSERT_TRUE(valid_mesh(m));
  ASSERT_EQ(m.vertex_attributes.size(), 2u);
  EXPECT_EQ(m.vertex_attributes[0].data,
            (std::vector<std::byte>{std::byte(255), std::byte(7), std::byte(0)}));
  float c[3];
  std::memcpy(c, m.vertex_attributes[1].data.data(), sizeof c);
  EXPECT_EQ(c[1], 1e-7f);
  EXPECT_EQ(c[2], -0.25f);
  EXPECT_THAT(m.warnings.at(0), HasSubstr("vertex list properties ignored: ignored"));
}

TEST(IoPly, Errors) {
  const std::string vertex3 =
      "element vertex 3\nproperty float x\nproperty float y\nproperty float z\n";
  const std::string face1 = "element face 1\nproperty list uchar int vertex_indices\n";
  const std::string body = "0.0 0.0 0.0\n1.0 0.0 0.0\n0.0 1.0 0.0\n3 0 1 2\n";
  EXPECT_THAT(error("plx\n", Format::ply_ascii, "a.ply"),
              HasSubstr("a.ply: line 1: not a PLY file"));
  EXPECT_THAT(error("ply\nformat ascii 1.0\n" + vertex3, Format::ply_ascii),
              HasSubstr("without 'end_header'"));
  EXPECT_THAT(error("ply\nformat text 1.0\n", Format::ply_ascii),
              HasSubstr("line 2: unknown format 'text'"));
  EXPECT_THAT(error(kPlyHead + "element vertex 3\nproperty flt x\n", Format::ply_ascii),
              HasSubstr("line 4: unknown property type 'flt'"));
  EXPECT_THAT(error(kPlyHead + "element vertex 3\nproperty list float int x\n", Format::ply_ascii),
              HasSubstr("list count type 'float' is not an integer type"));
  EXPECT_THAT(error(kPlyHead + vertex3 + "property float x\n", Format::ply_ascii),
              HasSubstr("line 7: property 'x' is declared twice"));
  EXPECT_THAT(error(kPlyHead + "vertex 3\n", Format::ply_ascii),
              HasSubstr("line 3: unknown header keyword 'vertex'"));
  EXPECT_THAT(error(kPlyHead + "element vertex 3\nproperty float x\nproperty float y\n" + face1 +
                        "end_header\n",
                    Format::ply_ascii),
              HasSubstr("no scalar property 'z'"));
  EXPECT_THAT(error(kPlyHead + vertex3 + "element face 1\nproperty list uchar float vertex_indices\n"
                        "end_header\n" + body,
                    Format::ply_ascii),
              HasSubstr("expected an integer type"));
  EXPECT_THAT(error(kPlyHead + vertex3 + face1 + "end_header\n0.0 0.0 0.0\n1.0 0.0\n0.0 1.0 0.0\n3 0 1 2\n",
                    Format::ply_ascii, "bunny.ply"),
              HasSubstr("bunny.ply: line 11: vertex 1: expected 3 values, got 2"));
  EXPECT_THAT(error(kPlyHead + vertex3 + face1 + "end_header\n0 0 0 0\n" + body,
                    Format::ply_ascii),
              HasSubstr("line 10: vertex 0: expected the end of the line"));
  EXPECT_THAT(error(kPlyHead + vertex3 + face1 + "end_header\n0.0 0.0 0.0\n1.0 0.0 x\n0.0 1.0 0.0\n3 0 1 2\n",
                    Format::ply_ascii),
              HasSubstr("line 11: expected a number, found 'x'"));
  EXPECT_THAT(error(kPlyHead + vertex3 + face1 + "end_header\n0 0 0\n1 0 0\nnan 1 0\n3 0 1 2\n",
                    Format::ply_ascii),
              HasSubstr("line 12: vertex 2 has a non-finite coordinate"));
  EXPECT_THAT(error(kPlyHead + vertex3 + face1 + "end_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n",
                    Format::ply_ascii),
              HasSubstr("line 13: face 0 has vertex index 3; expected 0 to 3 - 1"));
  EXPECT_THAT(error(kPlyHead + vertex3 + face1 + "end_header\n0 0 0\n1 0 0\n0 1 0\n2 0 1    \n",
                    Format::ply_ascii),
              HasSubstr("all 1 face(s) have fewer than 3 vertices (points or lines; the first: "
                        "face 0 (2 vertices) at line 13)"));
  EXPECT_THAT(error(kPlyHead + vertex3 + face1 + "end_header\n0 0 0\n1 0 0\n0 1 0\n4 0 1 2\n",
                    Format::ply_ascii),
              HasSubstr("face 0: expected 4 vertex indices, got 3"));
  EXPECT_THAT(error(kPlyHead + vertex3 + face1 + "end_header\n0.0 0.0 0.0\n1.0 0.0 0.0\n0.0 1.0 0.0\n",
                    Format::ply_ascii),
              HasSubstr("the file ends after 0 of 1 'face' elements"));
  EXPECT_THAT(error(kPlyHead + "element vertex 4294967295\nproperty float x\nproperty float y\n"
                        "property float z\n" + face1 + "end_header\n" + body,
                    Format::ply_ascii),
              HasSubstr("line 3: the header declares 4294967295 'vertex' elements, more than the limit"));
  EXPECT_THAT(error(kPlyHead + "element vertex 1000\nproperty float x\nproperty float y\n"
                        "property float z\n" + face1 + "end_header\n" + body,
                    Format::ply_ascii),
              HasSubstr("declares 1000 'vertex' elements"));
  EXPECT_THAT(error(kPlyHead + vertex3 + "end_header\n" + body, Format::ply_ascii),
              HasSubstr("no 'face' element"));
  EXPECT_THAT(error(kPlyHead + "element face 0\nproperty list uchar int vertex_indices\n"
                        "end_header\n", Format::ply_ascii),
              HasSubstr("no 'vertex' element"));
}

// Faces of fewer than 3 vertices (an empty list, a point, a line, as some exporters write
// them) have no triangle: each reader checks their indices, skips them and names the first in
// one warning; a file of nothing else has no triangle and fails. Their count is checked
// against the body at the size of an empty face, so a body of short faces is not "truncated".
TEST(IoRead, FacesOfFewerThanThreeVerticesAreSkipped) {
  const std::vector<Index> two = {0, 1, 2, 1, 3, 2};  // the two triangles of every file below
  const char* warning = "skipped 3 face(s) of fewer than 3 vertices (points or lines; the first: ";
  auto check = [&](const std::string& text, Format f, const std::string& first) {
    SCOPED_TRACE(first);
    const auto m = read(text, f);
    ASSERT_TRUE(valid_mesh(m));
    EXPECT_EQ(m.x.size(), 4u);
    EXPECT_EQ(m.triangles, two);
    ASSERT_EQ(m.warnings.size(), 1u);
    EXPECT_EQ(m.warnings[0], warning + first + ")");
  };
  const std::string v4 = "0 0 0\n1 0 0\n0 1 0\n1 1 0\n";
  check("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 2 3\nf 2 4\nf 4\nf\nf 2 4 3\n", Format::obj,
        "face 2 (2 vertices) at line 6");
  check("OFF\n4 5 0\n" + v4 + "3 0 1 2\n2 1 3\n1 3\n0\n3 1 3 2\n", Format::off,
        "face 1 (2 vertices) at line 8");
  const std::string head = "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\n"
                           "property float y\nproperty float z\nelement face 5\n"
                           "property list uchar int vertex_indices\nend_header\n";
  check(head + v4 + "3 0 1 2\n0\n2 1 3\n1 3\n3 1 3 2\n", Format::ply_ascii,
        "face 1 (0 vertices) at line 15");
  // Binary, the usual layout (uchar count, int indices: its parallel triangle path gives way
  // to the serial loop) and another (ushort count, a face property after the list).
  for (const bool usual : {true, false}) {
    ByteWriter b;
    b.text(std::string("ply\nformat binary_little_endian 1.0\nelement vertex 4\n"
                       "property float x\nproperty float y\nproperty float z\nelement face 5\n") +
           (usual ? "property list uchar int vertex_indices\n"
                  : "property list ushort uint vertex_indices\nproperty uchar flag\n") +
           "end_header\n");
    const std::size_t body = b.str().size();
    for (const float p : {0.f, 0.f, 0.f, 1.f, 0.f, 0.f, 0.f, 1.f, 0.f, 1.f, 1.f, 0.f}) b.put(p);
    const std::vector<std::vector<std::int32_t>> faces = {{0, 1, 2}, {1, 3}, {}, {3}, {1, 3, 2}};
    std::size_t second = 0;  // the byte where face 1 starts
    for (const auto& f : faces) {
      if (&f == &faces[1]) second = b.str().size();
      usual ? (void)b.put(std::uint8_t(f.size())) : (void)b.put(std::uint16_t(f.size()));
      for (const std::int32_t v : f) b.put(v);
      if (!usual) b.put(std::uint8_t(7));
    }
    ASSERT_EQ(second, body + 48 + (usual ? 13 : 15));
    const auto m = read(b.str(), Format::ply_binary);
    std::vector<std::string> w = m.warnings;
    if (!usual) {  // the flag is ignored, with its own warning
      ASSERT_EQ(w.size(), 2u);
      EXPECT_EQ(w[0], "face properties ignored: flag");
      w.erase(w.begin());
    }
    EXPECT_EQ(m.triangles, two);
    ASSERT_EQ(w.size(), 1u);
    EXPECT_EQ(w[0], warning + ("face 1 (2 vertices) at byte " + std::to_string(second)) + ")");
  }
  // ASCII STL: a facet of two vertices between two triangles (its corners stay as vertices).
  const std::string stl = "solid s\n"
                          "facet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\n"
                          "vertex 0 1 0\nendloop\nendfacet\n"
                          "facet normal 0 0 1\nouter loop\nvertex 1 0 0\nvertex 1 1 0\n"
                          "endloop\nendfacet\n"
                          "facet normal 0 0 1\nouter loop\nvertex 1 0 0\nvertex 1 1 0\n"
                          "vertex 0 1 0\nendloop\nendfacet\nendsolid s\n";
  const auto m = read(stl, Format::stl);
  EXPECT_EQ(m.triangles, (std::vector<Index>{0, 1, 2, 1, 3, 2}));
  ASSERT_EQ(m.warnings.size(), 1u);
  EXPECT_EQ(m.warnings[0], "skipped 1 face(s) of fewer than 3 vertices (points or lines; the "
                           "first: facet 1 (2 vertices) at line 9)");
  // Nothing but short faces: no triangle. A short face's indices are still checked, and an
  // OFF count must be a count.
  EXPECT_THAT(error(head + v4 + "0\n2 0 1\n1 3\n0\n0\n", Format::ply_ascii),
              HasSubstr("all 5 face(s) have fewer than 3 vertices (points or lines; the first: "
                        "face 0 (0 vertices) at line 14)"));
  EXPECT_THAT(error("OFF\n4 2 0\n" + v4 + "2 0 1\n1 3\n", Format::off),
              HasSubstr("all 2 face(s) have fewer than 3 vertices (points or lines; the first: "
                        "face 0 (2 vertices) at line 7): no triangle, not a mesh"));
  EXPECT_THAT(error("OFF\n4 2 0\n" + v4 + "3 0 1 2\n2 1 4\n", Format::off),
              HasSubstr("line 8: face 1 has vertex index 4; expected 0 to 4 - 1"));
  EXPECT_THAT(error("OFF\n4 2 0\n" + v4 + "3 0 1 2\n-2 1 3\n", Format::off),
              HasSubstr("line 8: face 1: expected a vertex count (an integer >= 0)"));
  EXPECT_THAT(error(head + v4 + "3 0 1 2\n2 1 7\n0\n0\n0\n", Format::ply_ascii),
              HasSubstr("line 15: face 1 has vertex index 7"));
  // Short faces and faces that repeat an index, nothing else: no triangle either (it had read
  // as a mesh of vertices only, which psm wrote and then refused to read).
  EXPECT_THAT(error("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 1 2\nf 1 2\n", Format::obj, "d.obj"),
              HasSubstr("d.obj: all 1 face(s) repeat a vertex index (first: triangle 0 with "
                        "vertices (0-based) 0 0 1): no triangle, not a mesh"));
  // Many empty faces in a body that holds no triangle of them (1 byte a face): read.
  ByteWriter b;
  b.text("ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\n"
         "property float y\nproperty float z\nelement face 100001\n"
         "property list uchar int vertex_indices\nend_header\n");
  for (const float p : {0.f, 0.f, 0.f, 1.f, 0.f, 0.f, 0.f, 1.f, 0.f}) b.put(p);
  b.put(std::uint8_t(3)).put(0).put(1).put(2);
  for (int f = 0; f < 100000; ++f) b.put(std::uint8_t(0));
  const auto e = read(b.str(), Format::ply_binary);
  EXPECT_EQ(e.triangles, (std::vector<Index>{0, 1, 2}));
  ASSERT_EQ(e.warnings.size(), 1u);
  EXPECT_THAT(e.warnings[0], ::testing::StartsWith("skipped 100000 face(s) of fewer than 3"));
}

// An element of fixed records after an element of lists: the header's check counts the lists at
// their smallest, so the fixed records are checked when they are skipped (the fuzzer found a
// skip past the end of the file, then a face element read beyond it).
TEST(IoPly, AFixedElementAfterListsIsCheckedWhenSkipped) {
  ByteWriter b;
  b.text("ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\n"
         "property float y\nproperty float z\nelement extra 2\nproperty list uchar int stuff\n"
         "element fixed 4\nproperty float a\nproperty float b\nelement face 1\n"
         "property list uchar int vertex_indices\nend_header\n");
  for (const float c : {0.f, 0.f, 0.f, 1.f, 0.f, 0.f, 0.f, 1.f, 0.f}) b.put(c);
  for (int r = 0; r < 2; ++r) {  // two lists of 6 ints: 50 bytes, counted as 2 by the header
    b.put(std::uint8_t(6));
    for (int k = 0; k < 6; ++k) b.put(k);
  }
  for (int k = 0; k < 3; ++k) b.put(0.5f).put(0.25f);  // 3 of the 4 fixed records
  b.put(std::uint8_t(3)).put(0);  // and 5 bytes, which the header's check let pass
  const std::size_t fixed4 = b.str().size() - 5;  // where the 4th fixed record would start
  EXPECT_THAT(error(b.str(), Format::ply_binary),
              HasSubstr("byte " + std::to_string(fixed4) +
                        ": the file ends inside fixed 3 of 4 (expected 8 more bytes, found 5)"));
}

TEST(IoPly, BinaryErrorsNameTheByteOffset) {
  ByteWriter b;
  const std::string header = "ply\nformat binary_little_endian 1.0\nelement vertex 3\n"
                             "property float x\nproperty float y\nproperty float z\n"
                             "element face 2\nproperty list uchar int vertex_indices\nend_header\n";
  b.text(header);
  for (int i = 0; i < 9; ++i) b.put(float(i));
  b.put(std::uint8_t(3)).put(0).put(1).put(2);
  b.put(std::uint8_t(3)).put(0).put(-1).put(2);
  const std::size_t face1 = header.size() + 36 + 13;
  EXPECT_THAT(error(b.str(), Format::ply_binary),
              HasSubstr("byte " + std::to_string(face1) + ": face 1 has vertex index -1"));
  // Cut inside the second face.
  const std::string cut = b.str().substr(0, face1 + 6);
  EXPECT_THAT(error(cut, Format::ply_binary),
              HasSubstr("byte " + std::to_string(face1 + 1) +
                        ": the file ends inside face 1 of 2 (expected 12 more bytes, found 5)"));
  ByteWriter nan;
  nan.text(header);
  for (int i = 0; i < 9; ++i) nan.put(i == 4 ? std::numeric_limits<float>::infinity() : float(i));
  nan.put(std::uint8_t(3)).put(0).put(1).put(2).put(std::uint8_t(3)).put(0).put(1).put(2);
  EXPECT_THAT(error(nan.str(), Format::ply_binary),
              HasSubstr("byte " + std::to_string(header.size() + 12) +
                        ": vertex 1 has a non-finite coordinate"));
  ByteWriter big;  // a list count beyond the end of the file
  big.text("ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\n"
           "property float y\nproperty float z\nelement face 1\n"
           "property list uint int vertex_indices\nend_header\n");
  for (int i = 0; i < 9; ++i) big.put(float(i));
  big.put(0xFFFFFFF0u).put(0).put(1).put(2);
  EXPECT_THAT(error(big.str(), Format::ply_binary), HasSubstr("the file ends inside face 0 of 1"));
}

TEST(IoPly, PolygonsTriangulatedAsciiAndBinary) {
  std::string ascii = kPlyHead +
                      "element vertex 7\nproperty float x\nproperty float y\nproperty float z\n"
                      "element face 2\nproperty list uchar int vertex_indices\nend_header\n";
  for (int i = 0; i < 7; ++i) ascii += std::to_string(i) + " 0 " + std::to_string(i % 2) + "\n";
  ascii += "4 0 1 2 3\n5 1 4 5 6 2\n";
  EXPECT_EQ(read(ascii, Format::ply_ascii).triangles, kQuadAndPentagon);
  ByteWriter b;
  b.text("ply\nformat binary_little_endian 1.0\nelement vertex 7\nproperty float x\n"
         "property float y\nproperty float z\nelement face 3\n"
         "property list uchar int vertex_indices\nend_header\n");
  for (int i = 0; i < 7; ++i) b.put(float(i)).put(0.0f).put(float(i % 2));
  b.put(std::uint8_t(4)).put(0).put(1).put(2).put(3);
  b.put(std::uint8_t(5)).put(1).put(4).put(5).put(6).put(2);
  b.put(std::uint8_t(3)).put(6).put(5).put(4);  // the fast path again after polygons
  auto want = kQuadAndPentagon;
  want.insert(want.end(), {6, 5, 4});
  EXPECT_EQ(read(b.str(), Format::ply_binary).triangles, want);
}

// The binary fast paths parse vertices and triangles over parallel ranges of 65536 records: a
// mesh of several ranges with its defect in a late range reads, or fails, exactly as the serial
// loops would, naming the first bad record, for any thread count.
TEST(IoPly, BinaryFastPathsOverSeveralRangesMatchTheSerialReader) {
  const int nv = 200000, nf = 2 * nv - 4;  // more than 3 ranges of each
  auto ply = [&](int nan_vertex, int bad_face, int quad_face, std::size_t* offset) {
    ByteWriter b;
    const std::string header = "ply\nformat binary_little_endian 1.0\nelement vertex " +
                               std::to_string(nv) +
                               "\nproperty float x\nproperty float y\nproperty float z\n"
                               "element face " + std::to_string(nf) +
                               "\nproperty list uchar int vertex_indices\nend_header\n";
    b.text(header);
    for (int i = 0; i < nv; ++i)
      b.put(i == nan_vertex ? std::numeric_limits<float>::quiet_NaN() : float(i % 997))
          .put(float(i / 997))
          .put(float((i * 7) % 13));
    std::size_t at = header.size() + 12 * std::size_t(nv);
    for (int f = 0; f < nf; ++f) {
      if (f == quad_face) {
        b.put(std::uint8_t(4)).put(f % nv).put((f + 1) % nv).put((f + 2) % nv).put((f + 3) % nv);
        at += 17;
        continue;
      }
      if (f == bad_face) *offset = at;
      b.put(std::uint8_t(3)).put(f % nv).put(f == bad_face ? nv : (f + 1) % nv).put((f + 2) % nv);
      at += 13;
    }
    if (nan_vertex >= 0) *offset = header.size() + 12 * std::size_t(nan_vertex);
    return b.str();
  };
  std::size_t off = 0;
  for (const int threads : {1, 2, 4}) {
    SCOPED_TRACE(threads);
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, threads);
    const io::MeshData m = read(ply(-1, -1, -1, &off), Format::ply_binary);
    ASSERT_TRUE(valid_mesh(m));
    ASSERT_EQ(m.triangles.size(), 3 * std::size_t(nf));
    EXPECT_EQ(m.x[150001], float(150001 % 997));
    EXPECT_EQ(m.triangles[3 * 140000 + 1], 140001u);
    // A quad late in the element: the serial loops take over and triangulate it.
    const io::MeshData q = read(ply(-1, -1, 170000, &off), Format::ply_binary);
    ASSERT_EQ(q.triangles.size(), 3 * std::size_t(nf + 1));
    EXPECT_EQ(q.triangles[3 * 170000 + 2], 170002u);
    EXPECT_EQ(q.triangles[3 * 170001 + 2], 170003u);
    EXPECT_EQ(q.triangles[3 * 170002], 170001u);  // face 170001 after the quad's two triangles
    // A quad as the last face: its first 13 bytes alone look like a valid triangle record.
    const io::MeshData last = read(ply(-1, -1, nf - 1, &off), Format::ply_binary);
    ASSERT_EQ(last.triangles.size(), 3 * std::size_t(nf + 1));
    EXPECT_EQ(last.triangles.back(), Index((nf + 2) % nv));
    const std::string bad_vertex = ply(150000, -1, -1, &off);
    EXPECT_THAT(error(bad_vertex, Format::ply_binary),
                HasSubstr("byte " + std::to_string(off) + ": vertex 150000 has a non-finite"));
    const std::string bad_face = ply(-1, 140000, -1, &off);
    EXPECT_THAT(error(bad_face, Format::ply_binary),
                HasSubstr("byte " + std::to_string(off) + ": face 140000 has vertex index " +
                          std::to_string(nv)));
  }
}

// The duplicate-face search runs over parallel chunks of faces and parts of the vertex range: a
// repeat across chunks (in another index order) is found, counted once per repeating face, and the
// first repeat in file order is named, for any thread count; a mesh without repeats gets no
// warning.
TEST(IoPly, DuplicateFacesAcrossChunksAreCountedAndTheFirstIsNamed) {
  const int nv = 100000;
  auto ply = [&](const std::vector<std::array<int, 3>>& extra) {
    const int nf = nv - 2 + int(extra.size());
    ByteWriter b;
    b.text("ply\nformat binary_little_endian 1.0\nelement vertex " + std::to_string(nv) +
           "\nproperty float x\nproperty float y\nproperty float z\nelement face " +
           std::to_string(nf) + "\nproperty list uchar int vertex_indices\nend_header\n");
    for (int i = 0; i < nv; ++i) b.put(float(i)).put(float(i % 3)).put(0.0f);
    for (int f = 0; f < nv - 2; ++f) b.put(std::uint8_t(3)).put(f).put(f + 1).put(f + 2);
    for (const auto& t : extra) b.put(std::uint8_t(3)).put(t[0]).put(t[1]).put(t[2]);
    return b.str();
  };
  const std::string clean = ply({}), dup = ply({{7, 5, 6}, {70002, 70000, 70001}, {6, 7, 5}});
  for (const int threads : {1, 2, 4}) {
    SCOPED_TRACE(threads);
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, threads);
    EXPECT_TRUE(read(clean, Format::ply_binary).warnings.empty());
    const io::MeshData m = read(dup, Format::ply_binary);
    ASSERT_EQ(m.warnings.size(), 1u);
    EXPECT_THAT(m.warnings[0], HasSubstr("3 face(s) repeat the vertices of an earlier face"));
    EXPECT_THAT(m.warnings[0],
                HasSubstr("first: triangle " + std::to_string(nv - 2) +
                          " has the vertices of triangle 5, 0-based: 5 6 7"));
  }
}

// ---- OBJ --------------------------------------------------------------------------------

TEST(IoObj, CornerFormsNegativeIndicesAndIgnoredStatements) {
  const std::string obj =
      "# comment\nmtllib missing.mtl\no thing\ng group\ns 1\nusemtl red\n"
      "v 0 0 0\nv 1 0 0 1.0\nv 1 1 0 0.5 0.5 0.5\nv 0 1 0\n"
      "vt 0 0\nvt 1 0\nvn 0 0 1\nvp 0.5\n"
      "f 1/1 2/2 3/1\n"          // v/vt
      "f 1//1 3//1 4//1\n"       // v//vn
      "f -4/1/1 -2/2/1 -1/1/1\n" // v/vt/vn, relative
      "v 2 2 2\nv 3 3 3\n"
      "f\t5 6 -6  \r\n"          // tabs, CRLF, trailing blanks
      "l 1 2\n";
  const auto m = read(obj, Format::obj);
  ASSERT_TRUE(valid_mesh(m));
  EXPECT_EQ(m.x.size(), 6u);
  EXPECT_EQ(m.x[1], 1.0f);
  EXPECT_EQ(m.z[2], 0.0f);
  EXPECT_EQ(m.triangles, (std::vector<Index>{0, 1, 2, 0, 2, 3, 0, 2, 3, 4, 5, 0}));
  // One vertex of six has a colour: not kept. Triangles 1 and 2 have the same vertex set:
  // kept, with a warning.
  EXPECT_TRUE(m.vertex_attributes.empty());
  ASSERT_EQ(m.warnings.size(), 2u);
  EXPECT_EQ(m.warnings[0], "vertex colours (v x y z r g b) on 1 of 6 vertices: not kept");
  EXPECT_THAT(m.warnings[1], HasSubstr("1 face(s) repeat the vertices of an earlier face"));
  EXPECT_THAT(m.warnings[1], HasSubstr("triangle 2 has the vertices of triangle 1"));
}

// The vertex-colour extension (MeshLab's and photogrammetry tools' OBJ): r g b after x y z on
// every vertex become float attributes red, green, blue, written back as read; a w, four extra
// values, words or a non-finite value are no colour (and no error), as before.
TEST(IoObj, VertexColoursAreKept) {
  const std::string faces = "f 1 2 3\nf 2 4 3\n";
  const auto m = read("v 0 0 0 1 0 0\nv 1 0 0 0 1 0.25\nv 0 1 0 0 0 1 # c\nv 1 1 0 .5 .5 .5\n" +
                      faces, Format::obj);
  ASSERT_EQ(m.vertex_attributes.size(), 3u);
  EXPECT_TRUE(m.warnings.empty());
  auto value = [&](std::size_t k, std::size_t i) {
    float v;
    std::memcpy(&v, m.vertex_attributes[k].data.data() + 4 * i, 4);
    return v;
  };
  EXPECT_EQ(m.vertex_attributes[1].name, "green");
  EXPECT_EQ(value(0, 0), 1.0f);
  EXPECT_EQ(value(2, 1), 0.25f);
  EXPECT_EQ(value(1, 3), 0.5f);
  const auto bytes = io::write_mesh_to_memory(Format::obj, m);
  const std::string text(reinterpret_cast<const char*>(bytes.data()), bytes.size());
  EXPECT_THAT(text, HasSubstr("\nv 1 0 0 0 1 0.25\nv 0 1 0 0 0 1\n"));
  // Integer colours other than uchar and ushort have no agreed range: OBJ writes no colour.
  io::MeshData ints = m;
  for (auto& a : ints.vertex_attributes) a.type = io::ScalarType::i32;  // the same 4 bytes
  EXPECT_EQ(io::obj_colour(ints.vertex_attributes)[0], nullptr);
  const auto ib = io::write_mesh_to_memory(Format::obj, ints);
  EXPECT_THAT(std::string(reinterpret_cast<const char*>(ib.data()), ib.size()),
              HasSubstr("\nv 1 0 0\nv 0 1 0\n"));
  // A comment glued to the last value ends it, as on a face line.
  EXPECT_EQ(read("v 0 0 0 1 0 0#a\nv 1 0 0 0 1 0\nv 0 1 0 0 0 1 #b\nv 1 1 0 1 1 1\n" + faces,
                 Format::obj)
                .vertex_attributes.size(),
            3u);
  EXPECT_TRUE(io::write_mesh_to_memory(Format::obj, read(text, Format::obj)) == bytes);
  for (const std::string tail : {" 1", " 1 2 3 4", " a b c", " 1 nan 0", " 1 2"}) {
    SCOPED_TRACE(tail);
    const auto n = read("v 0 0 0" + tail + "\nv 1 0 0" + tail + "\nv 0 1 0" + tail +
                        "\nv 1 1 0" + tail + "\n" + faces, Format::obj);
    EXPECT_TRUE(n.vertex_attributes.empty());
    EXPECT_TRUE(n.warnings.empty()) << n.warnings[0];
    EXPECT_EQ(n.x[1], 1.0f);
  }
}

TEST(IoObj, ACommentEndsAFaceLine) {
  const auto m = read("v 0 0 0\nv 1 0 0 # x\nv 0 1 0\nf 1 2 3 # a triangle\nf 1 3 2#\n",
                      Format::obj);
  EXPECT_EQ(m.triangles, (std::vector<Index>{0, 1, 2, 0, 2, 1}));
  EXPECT_THAT(error("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 # 3\n", Format::obj),
              HasSubstr("face 1 (2 vertices) at line 4"));
  // Glued to a number too, in OBJ and OFF (whose comments also start with '#'); PLY has no
  // comments in its body, so there it is still an error.
  const auto glued = read("v 0 0 0#a\nv 1 0 0.5#\nv 0 1 0\nvt 0.25 1#t\nf 1/1 2/1 3/1\n",
                          Format::obj);
  EXPECT_EQ(glued.z[1], 0.5f);
  EXPECT_EQ(glued.obj_texture.uv, (std::vector<float>{0.25f, 1.0f}));
  EXPECT_EQ(read("OFF\n3 1 0#c\n0 0 0#x\n1 0 0\n0 1 0\n3 0 1 2#y\n", Format::off).triangles,
            (std::vector<Index>{0, 1, 2}));
  EXPECT_THAT(error(kPlyHead + "element vertex 3\nproperty float x\nproperty float y\n"
                        "property float z\nelement face 1\nproperty list uchar int "
                        "vertex_indices\nend_header\n0 0 0#\n1 0 0\n0 1 0\n3 0 1 2\n",
                    Format::ply_ascii),
              HasSubstr("expected a number, found '0#'"));
}

// A backslash ending a line continues the statement on the next (the OBJ format's line
// continuation, which exporters use for long face lines): blank or glued, with CRLF, in vertex
// lines (colours included) and in statements psm ignores. Comment lines and a backslash inside a
// trailing comment do not continue (a Windows path in a comment must not swallow the next line),
// a backslash inside a line is an error as before, and messages name the physical line.
TEST(IoObj, ABackslashEndingALineContinuesIt) {
  const std::string quad = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\n";
  const std::vector<Index> fan = {0, 1, 2, 0, 2, 3};
  EXPECT_EQ(read(quad + "f 1 2 \\\n  3 4\n", Format::obj).triangles, fan);
  EXPECT_EQ(read(quad + "f 1 2\\\n3 4\n", Format::obj).triangles, fan);
  EXPECT_EQ(read(quad + "f 1 2 \\ \r\n 3 \\\r\n 4\r\n", Format::obj).triangles, fan);
  EXPECT_EQ(read(quad + "f 1/1 2/1 \\\n 3/1 4/1\nvt 0 0\n", Format::obj).triangles, fan);
  const auto v = read("v 0 0 \\\n 0.5\nv 1 0 0 \\\n 0.25 0.5 1\nv 0 1 0 1 1 1\nf 1 2 3\n",
                      Format::obj);
  EXPECT_EQ(v.z[0], 0.5f);
  EXPECT_EQ(v.triangles, (std::vector<Index>{0, 1, 2}));
  const auto g = read(quad + "g one \\\n two\nf 1 2 3 4 \\\n", Format::obj);
  EXPECT_EQ(g.triangles, fan);
  EXPECT_TRUE(g.warnings.empty()) << g.warnings.front();
  // Comments: "# C:\models\" and "f ... # a\" end where they end.
  const auto c = read("# C:\\models\\\n" + quad + "f 1 2 3 4 # a\\\nf 1 3 4\n", Format::obj);
  EXPECT_EQ(c.x.size(), 4u);
  EXPECT_EQ(c.triangles, (std::vector<Index>{0, 1, 2, 0, 2, 3, 0, 2, 3}));
  EXPECT_THAT(error(quad + "f 1 2 \\ 3 4\n", Format::obj), HasSubstr("line 5"));
  EXPECT_THAT(error(quad + "f 1 2 \\\n 3 9\n", Format::obj),
              AllOf(HasSubstr("line 6"), HasSubstr("vertex index 9")));
  // Other formats have no continuation.
  EXPECT_THAT(error("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 \\\n0\n3 0 1 2\n", Format::off),
              HasSubstr("line 5"));
}

// A textured OBJ: vt (a w dropped, v optional), each corner's vt fanned with its polygon,
// relative vt indices, materials in order of first use, faces before any usemtl without one,
// mtllib lines; a dropped degenerate face takes its corners and material with it. Normals (vn)
// are not kept.
TEST(IoObj, TextureCoordinatesAndMaterialsAreKept) {
  const std::string obj =
      "mtllib a.mtl b.mtl\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 2 0 0\n"
      "vt 0 0\nvt 0.5 0 0.25\nvt 0.5 1\nvt 0.25\nvn 0 0 1\n"
      "f 1 2 5\n"                          // no vt, no material
      "usemtl skin\nf 1/1/1 2/2/1 3/3/1 4/4/1\n"  // a quad: two triangles
      "usemtl bone\nf 2/-3 5/-1 3/-2\n"   // relative vt
      "f 1/1 1/2 2/3\n"                    // repeats vertex 1: dropped
      "usemtl skin\nf 3//1 4//1 5//1\n";  // v//vn: no vt
  const auto m = read(obj, Format::obj);
  ASSERT_TRUE(valid_mesh(m));
  const io::ObjTexture& t = m.obj_texture;
  EXPECT_EQ(t.uv, (std::vector<float>{0, 0, 0.5f, 0, 0.5f, 1, 0.25f, 0}));
  EXPECT_EQ(m.triangles, (std::vector<Index>{0, 1, 4, 0, 1, 2, 0, 2, 3, 1, 4, 2, 2, 3, 4}));
  const Index n = io::kNoUv;
  EXPECT_EQ(t.corner_uv, (std::vector<Index>{n, n, n, 0, 1, 2, 0, 2, 3, 1, 3, 2, n, n, n}));
  EXPECT_EQ(t.materials, (std::vector<std::string>{"skin", "bone"}));
  EXPECT_EQ(t.face_material, (std::vector<Index>{io::kNoMaterial, 0, 0, 1, 0}));
  EXPECT_EQ(t.mtllib, (std::vector<std::string>{"a.mtl b.mtl"}));
  // With vt lines but no corner using one, and no usemtl: no corners or materials kept.
  const auto plain = read("v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nf 1 2 3\n", Format::obj);
  EXPECT_TRUE(plain.obj_texture.corner_uv.empty());
  EXPECT_TRUE(plain.obj_texture.face_material.empty());
  // A corner's vt that does not exist: the mesh is read, that corner without one, a warning.
  const auto odd = read("v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nf 1/1 2/2 3/1\nf 1/0 3/1 2/-3\n",
                        Format::obj);
  EXPECT_EQ(odd.obj_texture.corner_uv, (std::vector<Index>{0, n, 0, n, 0, n}));
  ASSERT_EQ(odd.warnings.size(), 2u);  // (and the two faces repeat one vertex set)
  EXPECT_THAT(odd.warnings[0], HasSubstr("3 corner(s) refer to texture coordinates that do not "
                                         "exist (first at line 5: vt index 2)"));
  // vt lines that cannot be read keep their numbers as 0 0, with a warning.
  const auto junk = read("v 0 0 0\nv 1 0 0\nv 0 1 0\nvt\nvt abc\nvt 1e50 0\nvt 0.5 0.5\n"
                         "f 1/4 2/1 3/3\n",
                         Format::obj);
  EXPECT_EQ(junk.obj_texture.uv, (std::vector<float>{0, 0, 0, 0, 0, 0, 0.5f, 0.5f}));
  EXPECT_EQ(junk.obj_texture.corner_uv, (std::vector<Index>{3, 0, 2}));
  ASSERT_EQ(junk.warnings.size(), 1u);
  EXPECT_THAT(junk.warnings[0], HasSubstr("read 3 texture coordinate line(s) without a finite u "
                                          "(and v) as 0 0 (first at line 4)"));
}

TEST(IoObj, PolygonsAndUnknownStatements) {
  std::string obj;
  for (int i = 0; i < 7; ++i) obj += "v " + std::to_string(i) + " 0 " + std::to_string(i % 2) + "\n";
  obj += "f 1 2 3 4\nf 2 5 6 7 3\ncurv 0 1 2\n";
  const auto m = read(obj, Format::obj);
  EXPECT_EQ(m.triangles, kQuadAndPentagon);
  ASSERT_EQ(m.warnings.size(), 2u);
  EXPECT_THAT(m.warnings[0], HasSubstr("ignored 1 line(s) with unknown statements"));
  EXPECT_THAT(m.warnings[0], HasSubstr("line 10: 'curv'"));
  // The zigzag positions make both polygons cross themselves, and one's fan folds: kept.
  EXPECT_THAT(m.warnings[1], HasSubstr("1 polygon(s) fold over (or flatten a triangle) when fanned"));
}

// A concave polygon (an L of six corners) is ear-clipped in its plane, in every reader that
// reads polygons (OBJ, OFF, ASCII and binary PLY, ASCII STL): four triangles, each with the
// polygon's winding, covering its area exactly (the fan from its first corner folded over:
// area 4 against 3). The L comes after a triangle (its triangles do not start at 0) and, in a
// second file, lies in the plane x = 5 and winds the other way. An OBJ's corner texture
// coordinates follow their corners, also after a face without any.
TEST(IoRead, ConcavePolygonsAreEarClipped) {
  const double l[6][2] = {{2, 0}, {2, 1}, {1, 1}, {1, 2}, {0, 2}, {0, 0}};  // counter-clockwise
  for (const bool side : {false, true}) {
    SCOPED_TRACE(side ? "plane x = 5, clockwise" : "plane z = 0");
    // Vertices 0-5 the L, 6 one more corner for a triangle.
    std::vector<std::array<float, 3>> p;
    for (const auto& q : l)
      p.push_back(side ? std::array<float, 3>{5, float(q[1]), float(q[0])}
                       : std::array<float, 3>{float(q[0]), float(q[1]), 0});
    p.push_back(side ? std::array<float, 3>{5, -1, 0} : std::array<float, 3>{3, 0, 0});
    std::string v;
    for (const auto& q : p)
      v += std::to_string(q[0]) + " " + std::to_string(q[1]) + " " + std::to_string(q[2]) + "\n";
    std::string obj, vt;
    for (const auto& q : p)
      obj += "v " + std::to_string(q[0]) + " " + std::to_string(q[1]) + " " +
             std::to_string(q[2]) + "\n";
    for (int i = 0; i < 7; ++i) vt += "vt 0." + std::to_string(i) + " 0\n";
    const std::string faces = "3 0 5 6\n6 0 1 2 3 4 5\n";
    const std::string ply_head = "element vertex 7\nproperty float x\nproperty float y\n"
                                 "property float z\nelement face 2\nproperty list uchar int "
                                 "vertex_indices\nend_header\n";
    ByteWriter b;
    b.text("ply\nformat binary_little_endian 1.0\n" + ply_head);
    for (const auto& q : p) b.put(q[0]).put(q[1]).put(q[2]);
    b.put(std::uint8_t(3)).put(0).put(5).put(6);
    b.put(std::uint8_t(6)).put(0).put(1).put(2).put(3).put(4).put(5);
    std::string stl = "solid l\nfacet normal 0 0 0\nouter loop\n";
    for (int i = 0; i < 6; ++i)
      stl += "vertex " + std::to_string(p[std::size_t(i)][0]) + " " +
             std::to_string(p[std::size_t(i)][1]) + " " + std::to_string(p[std::size_t(i)][2]) +
             "\n";
    stl += "endloop\nendfacet\nendsolid l\n";
    const io::MeshData meshes[] = {
        read(obj + vt + "f 1 6 7\nf 1/1 2/2 3/3 4/4 5/5 6/6\n", Format::obj),
        read("OFF\n7 2 0\n" + v + faces, Format::off),
        read(kPlyHead + ply_head + v + faces, Format::ply_ascii),
        read(b.str(), Format::ply_binary),
        read(stl, Format::stl)};
    for (const io::MeshData& m : meshes) {
      const bool has_triangle = m.triangles.size() == 15;
      ASSERT_TRUE(has_triangle || m.triangles.size() == 12);  // STL: the L alone
      EXPECT_TRUE(m.warnings.empty());
      const std::size_t f0 = has_triangle ? 1 : 0;
      double area = 0;
      for (std::size_t f = f0; f < f0 + 4; ++f) {
        const Index a = m.triangles[3 * f], bb = m.triangles[3 * f + 1],
                    c = m.triangles[3 * f + 2];
        // Signed area in the L's own (x, y), or (z, y) for the second file: there the L winds
        // clockwise seen from +x, the projection's other sign.
        const auto ax = [&](Index i) { return side ? m.z[i] : m.x[i]; };
        const double z =
            (ax(bb) - ax(a)) * (m.y[c] - m.y[a]) - (m.y[bb] - m.y[a]) * (ax(c) - ax(a));
        EXPECT_GT(z, 0) << f;
        area += 0.5 * z;
      }
      EXPECT_DOUBLE_EQ(area, 3.0);
    }
    const io::ObjTexture& t = meshes[0].obj_texture;
    ASSERT_EQ(t.corner_uv.size(), 15u);
    for (std::size_t c = 0; c < 3; ++c) EXPECT_EQ(t.corner_uv[c], io::kNoUv);
    for (std::size_t c = 3; c < 15; ++c) EXPECT_EQ(t.corner_uv[c], meshes[0].triangles[c]) << c;
  }
  // A convex hexagon keeps the fan; and a bent quad (a surface, not a folded outline).
  const auto convex = read("OFF\n6 1 0\n2 0 0\n3 1 0\n2 2 0\n0 2 0\n-1 1 0\n0 0 0\n"
                           "6 0 1 2 3 4 5\n",
                           Format::off);
  EXPECT_EQ(convex.triangles, (std::vector<Index>{0, 1, 2, 0, 2, 3, 0, 3, 4, 0, 4, 5}));
  // A convex pentagon whose corner 1 lies on the edge from corner 0 to 2 (in decimal; a hair
  // inside or outside it in float): its fan's first triangle would have no area (a sliver that
  // leaves corner 1 without ring area), so it is ear-clipped, every triangle with area, and the
  // polygon's area and winding kept (a straight corner is never an ear).
  for (const char* corner : {"0.369 0.082 0", "0.333 0.074 0", "0.45 0.1 0"}) {
    const auto flat = read(std::string("OFF\n5 1 0\n0 0 0\n") + corner +
                               "\n0.9 0.2 0\n0.9 1 0\n0 1 0\n5 0 1 2 3 4\n",
                           Format::off);
    ASSERT_EQ(flat.triangles.size(), 9u) << corner;
    EXPECT_NE(flat.triangles, (std::vector<Index>{0, 1, 2, 0, 2, 3, 0, 3, 4})) << corner;
    double total = 0;
    for (std::size_t t = 0; t < 3; ++t) {
      const Index* c = flat.triangles.data() + 3 * t;
      auto d = [&](int k, const std::vector<psm::Real>& q) { return double(q[c[k]]) - q[c[0]]; };
      const double z = d(1, flat.x) * d(2, flat.y) - d(1, flat.y) * d(2, flat.x);
      EXPECT_GT(0.5 * z, 0.05) << corner << " triangle " << t;  // counter-clockwise, with area
      total += 0.5 * z;
    }
    EXPECT_NEAR(total, 0.81, 1e-6) << corner;  // 0.9 * 1 - 0.9 * 0.2 / 2
  }
  const auto bent = read("v 0 0 0\nv 1 1 0\nv 0 2 0\nv 1.2 1.1 1.7\nf 1 2 3 4\n", Format::obj);
  EXPECT_EQ(bent.triangles, (std::vector<Index>{0, 1, 2, 0, 2, 3}));
}

TEST(IoObj, DegenerateFacesDroppedWithAWarning) {
  const auto m = read("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 1 2\nf 2 3 3\n", Format::obj);
  EXPECT_EQ(m.triangles, (std::vector<Index>{0, 1, 2}));
  ASSERT_EQ(m.warnings.size(), 1u);
  EXPECT_THAT(m.warnings[0], HasSubstr("dropped 2 face(s) that repeat a vertex index"));
}

TEST(IoObj, DuplicatesInABigFanAreFoundAndTheFirstIsNamed) {
  // A fan of 40 triangles around vertex 1 (one bucket far above the pairwise limit), with
  // triangle 5 repeated (rotated) as triangle 40, and triangle 2 repeated (reversed) as 41.
  std::string obj = "v 0 0 0\n";
  for (int i = 0; i <= 40; ++i) obj += "v " + std::to_string(i) + " 1 0\n";
  for (int i = 0; i < 40; ++i) obj += "f 1 " + std::to_string(i + 2) + " " + std::to_string(i + 3) + "\n";
  obj += "f 7 8 1\nf 5 4 1\n";
  const auto m = read(obj, Format::obj);
  EXPECT_EQ(m.triangles.size(), 3u * 42u);
  ASSERT_EQ(m.warnings.size(), 1u);
  EXPECT_THAT(m.warnings[0], ::testing::StartsWith("2 face(s) repeat the vertices"));
  EXPECT_THAT(m.warnings[0], HasSubstr("triangle 40 has the vertices of triangle 5, 0-based: 0 6 7"));
}

TEST(IoObj, Errors) {
  const std::string v3 = "v 0 0 0\nv 1 0 0\nv 0 1 0\n";
  EXPECT_THAT(error(v3 + "f 1 2\n", Format::obj, "m.obj"),
              HasSubstr("m.obj: all 1 face(s) have fewer than 3 vertices (points or lines; the "
                        "first: face 1 (2 vertices) at line 4): no triangle"));
  EXPECT_THAT(error(v3 + "f 1 2 3\nf 1 4\n", Format::obj),
              HasSubstr("line 5: face 2: vertex index 4 is out of range"));
  EXPECT_THAT(error(v3 + "f 1 2 4\n", Format::obj),
              HasSubstr("line 4: face 1: vertex index 4 is out of range (3 vertices"));
  EXPECT_THAT(error(v3 + "f 1 2 -4\n", Format::obj), HasSubstr("vertex index -4 is out of range"));
  EXPECT_THAT(error(v3 + "f 0 1 2\n", Format::obj), HasSubstr("vertex index 0"));
  EXPECT_THAT(error(v3 + "f 1 2 3x\n", Format::obj), HasSubstr("malformed corner '3x'"));
  EXPECT_THAT(error(v3 + "f 1 2 a\n", Format::obj), HasSubstr("expected a vertex index"));
  EXPECT_THAT(error("v 0 0\n", Format::obj, "bunny.obj"),
              HasSubstr("bunny.obj: line 1: vertex 1: expected 3 coordinates, got 2"));
  EXPECT_THAT(error("v 0 inf 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", Format::obj),
              HasSubstr("line 1: vertex 1 has a non-finite coordinate (0, inf, 0) and a face "
                        "uses it"));
  EXPECT_THAT(error("v 0 0 0\nv 1 0 0\nv 0 0 1e39\nf 1 2 3\n", Format::obj),
              HasSubstr("line 3: vertex 3 has a non-finite"));
  EXPECT_THAT(error(v3, Format::obj), HasSubstr("3 vertices but no faces"));
  EXPECT_THAT(error("# nothing\n", Format::obj), HasSubstr("no vertices or faces"));
}

// ---- OFF --------------------------------------------------------------------------------

TEST(IoOff, HeadersColoursCommentsPolygons) {
  const std::string body7 = "0 0 0\n1 0 1\n2 0 0\n3 0 1\n4 0 0\n5 0 1\n6 0 0\n";
  const auto plain = read("OFF\n# counts next\n7 2 0\n" + body7 + "4 0 1 2 3\n5 1 4 5 6 2\n",
                          Format::off);
  EXPECT_EQ(plain.triangles, kQuadAndPentagon);
  EXPECT_EQ(plain.x[6], 6.0f);
  // COFF: RGBA per vertex; a colour per face; counts on the header line; blank lines.
  std::string coff = "COFF 7 2 9\n\n";
  for (int i = 0; i < 7; ++i) coff += std::to_string(i) + " 0 0 255 0 0 255 # red\n";
  coff += "4 0 1 2 3 0.5 0.5 0.5\n\n5 1 4 5 6 2 1 0 0 1\n";
  const auto coff_mesh = read(coff, Format::off);
  EXPECT_EQ(coff_mesh.triangles, kQuadAndPentagon);
  // NOFF: a normal per vertex; no edge count.
  const auto noff = read("NOFF\n3 1\n0 0 0 0 0 1\n1 0 0 0 0 1\n0 1 0 0 0 1\n3 0 1 2\n",
                         Format::off);
  EXPECT_EQ(noff.triangles, (std::vector<Index>{0, 1, 2}));
  EXPECT_EQ(noff.x[1], 1.0f);
  // What their headers announce is dropped with a word; plain OFF has nothing to say of it.
  auto announced = [](const io::MeshData& m) {
    return std::count_if(m.warnings.begin(), m.warnings.end(), [](const std::string& w) {
      return w.find("colours, normals or texture coordinates it announces are not read") !=
             std::string::npos;
    });
  };
  EXPECT_EQ(announced(coff_mesh), 1);
  EXPECT_EQ(announced(noff), 1);
  EXPECT_EQ(announced(plain), 0);
  EXPECT_THAT(coff_mesh.warnings, testing::Contains(HasSubstr("header 'COFF': the per-vertex")));
  // Face colours (which no header announces) and values after x y z under a plain OFF header are
  // dropped with a word each, naming the first line; a comment after the values is neither.
  auto values_after = [](const io::MeshData& m) {
    return std::count_if(m.warnings.begin(), m.warnings.end(), [](const std::string& w) {
      return w.find("have values after") != std::string::npos;
    });
  };
  EXPECT_EQ(values_after(plain), 0);
  EXPECT_EQ(values_after(noff), 0) << "NOFF's normals are announced: one word";
  EXPECT_EQ(values_after(coff_mesh), 1) << "COFF's vertex colours are announced: one word";
  EXPECT_THAT(coff_mesh.warnings,
              testing::Contains(HasSubstr("2 of 2 faces have values after their vertex indices "
                                          "(the first at line 10: a face colour, or more "
                                          "indices than the face's count)")));
  const auto coloured = read("OFF\n3 1 0\n0 0 0 # a comment\n1 0 0 255 0 0\n0 1 0 0 255 0\n"
                             "3 0 1 2 # a comment\n", Format::off);
  EXPECT_EQ(coloured.triangles, (std::vector<Index>{0, 1, 2}));
  ASSERT_EQ(coloured.warnings.size(), 1u);
  EXPECT_THAT(coloured.warnings[0], HasSubstr("2 of 3 vertices have values after x y z (the first "
                                              "at line 4: colours, normals or the like"));
}

TEST(IoOff, KeywordJoinedToTheVertexCount) {
  // "OFF3 1 0" as some exporters write it (ModelNet's files): read, with a warning.
  const auto m = read("OFF3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n", Format::off);
  EXPECT_EQ(m.x.size(), 3u);
  EXPECT_EQ(m.triangles, (std::vector<Index>{0, 1, 2}));
  ASSERT_EQ(m.warnings.size(), 1u);
  EXPECT_THAT(m.warnings[0], HasSubstr("header 'OFF3' read as 'OFF' then the vertex count"));
  EXPECT_THAT(error("OFFx 1 0\n", Format::off), HasSubstr("expected an OFF header"));
  EXPECT_THAT(error("COFF3 1 0\n", Format::off), HasSubstr("found 'COFF3'"));
}

TEST(IoOff, Errors) {
  EXPECT_THAT(error("PLY\n", Format::off, "a.off"), HasSubstr("a.off: line 1: expected an OFF header"));
  EXPECT_THAT(error("4OFF\n", Format::off), HasSubstr("not supported"));
  EXPECT_THAT(error("OFF BINARY\n", Format::off), HasSubstr("binary OFF is not supported"));
  EXPECT_THAT(error("OFF\n3\n", Format::off), HasSubstr("line 2: expected the vertex and face counts"));
  EXPECT_THAT(error("OFF\n3 -1 0\n", Format::off), HasSubstr("non-negative"));
  EXPECT_THAT(error("OFF\n3 1 0\n0.0 0.0 0.0\n1.0 0.0\n0.0 0.0 0.0\n3 0 1 2\n", Format::off),
              HasSubstr("line 4: vertex 1: expected 3 coordinates, got 2"));
  EXPECT_THAT(error("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 5\n", Format::off),
              HasSubstr("line 6: face 0 has vertex index 5"));
  EXPECT_THAT(error("OFF\n3 1 0\n0.0 0.0 0.0\n1.0 0.0 0.0\n0.0 1.0 0.0\n", Format::off),
              HasSubstr("the file ends after 0 of 1 faces"));
  EXPECT_THAT(error("OFF\n5000000000 1 0\n", Format::off), HasSubstr("5000000000 vertices, more than the limit"));
  EXPECT_THAT(error("OFF\n300 1 0\n0 0 0\n", Format::off),
              HasSubstr("line 2: the header declares 300 vertices"));
  EXPECT_THAT(error("OFF\n3 0 0\n0 0 0\n1 0 0\n0 1 0\n", Format::off),
              HasSubstr("3 vertices but no faces"));
}

// ---- STL --------------------------------------------------------------------------------

TEST(IoStl, AsciiWeldsAndTriangulates) {
  const std::string stl =
      "solid two\n facet normal 0 0 1\n  outer loop\n   vertex 0 0 0\n   vertex 1 0 0\n"
      "   vertex 1 1 0\n  endloop\n endfacet\n"
      " FACET NORMAL 0 0 1\n  OUTER LOOP\n   VERTEX 0 0 0\n   VERTEX 1 1 0\n   VERTEX 0 1 0\n"
      "  ENDLOOP\n ENDFACET\nendsolid two\n"
      "solid quad\nfacet normal 0 0 0 outer loop vertex 0 0 1 vertex 1 0 1 vertex 1 1 1\n"
      "vertex 0 1 1 endloop endfacet\nendsolid\n";
  const auto m = read(stl, Format::stl);
  ASSERT_TRUE(valid_mesh(m));
  EXPECT_EQ(m.x.size(), 8u);
  EXPECT_EQ(m.triangles, (std::vector<Index>{0, 1, 2, 0, 2, 3, 4, 5, 6, 4, 6, 7}));
}

TEST(IoStl, WeldingIsExactAndSliversAreDropped) {
  // Corners weld when their floats are equal: -0.0 is 0.0 (exporters print either for one
  // corner: a crack otherwise), 1e-45 (the smallest denormal) is not 0 (the rule is exact, not
  // geometric).
  const std::string stl =
      "solid s\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\n"
      "endloop\nendfacet\nfacet normal 0 0 1\nouter loop\nvertex -0 0 -0.0\nvertex 1 0 0\n"
      "vertex 0 -1 0\nendloop\nendfacet\n"
      "facet normal 0 0 1\nouter loop\nvertex 1e-45 0 0\nvertex 1 0 0\nvertex 0 -1 0\n"
      "endloop\nendfacet\n"
      "facet normal 0 0 0\nouter loop\nvertex 1 0 0\nvertex 1 0 0\nvertex 0 1 0\n"
      "endloop\nendfacet\nendsolid s\n";
  const auto m = read(stl, Format::stl, "s.stl");
  EXPECT_EQ(m.x.size(), 5u);
  EXPECT_EQ(m.triangles, (std::vector<Index>{0, 1, 2, 0, 1, 3, 4, 1, 3}));
  EXPECT_FALSE(std::signbit(m.x[0]) || std::signbit(m.z[0]));
  ASSERT_EQ(m.warnings.size(), 1u);
  EXPECT_THAT(m.warnings[0], HasSubstr("dropped 1 face(s) that repeat a vertex index"));
  // Binary: the same corner as 0 and as -0 (sign bit only) is one vertex.
  ByteWriter b;
  b.text(std::string(80, ' ')).put(std::uint32_t(2));
  const float tri[2][9] = {{0, 0, 0, 1, 0, 0, 0, 1, 0}, {-0.0f, 0, 0, 0, -1, 0, 1, 0, 0}};
  for (const auto& t : tri) {
    b.put(0.0f).put(0.0f).put(1.0f);
    for (const float v : t) b.put(v);
    b.put(std::uint16_t(0));
  }
  const auto mb = read(b.str(), Format::stl, "b.stl");
  EXPECT_EQ(mb.x.size(), 4u);
  EXPECT_EQ(mb.triangles, (std::vector<Index>{0, 1, 2, 0, 3, 1}));
}

TEST(IoStl, BinaryStartingWithSolidIsBinary) {
  ByteWriter b;
  std::string header = "solid but actually binary";
  header.resize(80, ' ');
  b.text(header).put(std::uint32_t(2));
  const float tri[2][9] = {{0, 0, 0, 1, 0, 0, 0, 1, 0}, {1, 0, 0, 1, 1, 0, 0, 1, 0}};
  for (const auto& t : tri) {
    b.put(0.0f).put(0.0f).put(1.0f);
    for (const float v : t) b.put(v);
    b.put(std::uint16_t(0));
  }
  const auto m = read(b.str(), Format::stl);
  EXPECT_EQ(m.x.size(), 4u);
  EXPECT_EQ(m.triangles, (std::vector<Index>{0, 1, 2, 1, 3, 2}));
  // The same with two bytes too many still reads as binary, with a warning.
  const auto padded = read(b.str() + std::string(2, '\0'), Format::stl);
  EXPECT_EQ(padded.triangles, m.triangles);
  EXPECT_THAT(padded.warnings.at(0), HasSubstr("2 bytes after the last triangle"));
  EXPECT_EQ(m.warnings.size(), 0u);
}

// A nonzero attribute byte count (a colour in VisCAM's and Materialise's dialects) is not read,
// and says so once, naming the first triangle that has one and its byte offset.
TEST(IoStl, AttributeBytesAreWarnedAbout) {
  ByteWriter b;
  b.text(std::string(80, ' ')).put(std::uint32_t(3));
  const float tri[3][9] = {
      {0, 0, 0, 1, 0, 0, 0, 1, 0}, {1, 0, 0, 1, 1, 0, 0, 1, 0}, {1, 0, 0, 2, 0, 0, 1, 1, 0}};
  const std::uint16_t attribute[3] = {0, 0x801f, 0x7c00};  // no colour, then blue and red
  for (int t = 0; t < 3; ++t) {
    b.put(0.0f).put(0.0f).put(1.0f);
    for (const float v : tri[t]) b.put(v);
    b.put(attribute[t]);
  }
  const auto m = read(b.str(), Format::stl);
  EXPECT_EQ(m.triangles.size(), 9u);
  ASSERT_EQ(m.warnings.size(), 1u);
  EXPECT_THAT(m.warnings[0], HasSubstr("2 of 3 triangles have a nonzero attribute byte count "
                                       "(the first is triangle 1, byte 182;"));
}

TEST(IoStl, Errors) {
  EXPECT_THAT(error("solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0\n",
                    Format::stl, "p.stl"),
              HasSubstr("p.stl: line 5: facet 0: vertex: expected 3 coordinates, got 2"));
  EXPECT_THAT(error("solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\n"
                    "endloop\nendfacet\nendsolid\n",
                    Format::stl),
              HasSubstr("all 1 face(s) have fewer than 3 vertices (points or lines; the first: "
                        "facet 0 (2 vertices) at line 2)"));
  EXPECT_THAT(error("solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 nan 0\n", Format::stl),
              HasSubstr("line 4: facet 0: vertex has a non-finite coordinate"));
  EXPECT_THAT(error("solid x\nfacet normal 0 0 1\n", Format::stl), HasSubstr("expected 'outer'"));
  EXPECT_THAT(error("solid x\n", Format::stl), HasSubstr("without 'endsolid'"));
  EXPECT_THAT(error("garbage", Format::stl), HasSubstr("too short for binary STL"));
  ByteWriter b;
  b.text(std::string(80, 'x')).put(std::uint32_t(1000));
  b.text(std::string(50, '\0'));
  EXPECT_THAT(error(b.str(), Format::stl),
              HasSubstr("byte 80: binary STL header declares 1000 triangles (50084 bytes), but "
                        "the file has 134 bytes"));
  ByteWriter inf;
  inf.text(std::string(80, ' ')).put(std::uint32_t(1));
  for (int i = 0; i < 3; ++i) inf.put(0.0f);
  for (int i = 0; i < 9; ++i) inf.put(i == 7 ? std::numeric_limits<float>::infinity() : float(i));
  inf.put(std::uint16_t(0));
  EXPECT_THAT(error(inf.str(), Format::stl),
              HasSubstr("byte 120: triangle 0 corner 2 has a non-finite coordinate"));
}

// A UTF-8 byte-order mark before the text of any text format is skipped (it had shifted an
// OBJ's vertex numbering with only a warning); a binary STL whose header begins with the same
// three bytes stays binary.
TEST(IoRead, AByteOrderMarkIsSkipped) {
  const std::string bom = "\xEF\xBB\xBF";
  const auto obj = read(bom + "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\n", Format::obj);
  EXPECT_EQ(obj.x.size(), 4u);
  EXPECT_EQ(obj.triangles, (std::vector<Index>{0, 1, 2}));
  EXPECT_TRUE(obj.warnings.empty());
  EXPECT_EQ(read(bom + "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n", Format::off).x.size(), 3u);
  const std::string ply = kPlyHead +
                          "element vertex 3\nproperty float x\nproperty float y\n"
                          "property float z\nelement face 1\nproperty list uchar int "
                          "vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n";
  EXPECT_EQ(read(bom + ply, Format::ply_ascii).triangles, (std::vector<Index>{0, 1, 2}));
  const auto stl = read(bom + "solid s\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\n"
                              "vertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\nendsolid s\n",
                        Format::stl);
  EXPECT_EQ(stl.x.size(), 3u);
  ByteWriter b;
  std::string header = bom + "binary";
  header.resize(80, ' ');
  b.text(header).put(std::uint32_t(1)).put(0.0f).put(0.0f).put(1.0f);
  for (const float v : {0.0f, 0.0f, 0.0f, 1.0f, 0.0f, 0.0f, 0.0f, 1.0f, 0.0f}) b.put(v);
  b.put(std::uint16_t(0));
  EXPECT_EQ(read(b.str(), Format::stl).triangles, (std::vector<Index>{0, 1, 2}));
  EXPECT_THAT(error(bom, Format::obj, "b.obj"), HasSubstr("b.obj: empty file"));
}

TEST(IoRead, FileErrorsNameThePath) {
  EXPECT_THAT(io_error_of([] { io::read_mesh("/nonexistent/psm/mesh.ply"); }),
              HasSubstr("/nonexistent/psm/mesh.ply: cannot open: No such file or directory"));
  EXPECT_THAT(io_error_of([] { io::read_mesh("/tmp/.ply"); }), HasSubstr("/tmp/.ply"));
  EXPECT_THAT(io_error_of([] { io::read_mesh_from_memory("", Format::obj, "e.obj"); }),
              HasSubstr("e.obj: empty file"));
}

// A mesh far from the origin for its size (UTM-style coordinates of a scan: 0.1 m edges at
// 4,000,000 m) is read on float32's grid there, 0.25 m: a warning says so and what to do; the
// same mesh near the origin, or as large as its offset, reads without one.
TEST(IoRead, CoarseFloatGridIsWarnedAbout) {
  auto grid = [](double x0, double y0, double h) {
    ByteWriter b;
    b.text("ply\nformat binary_little_endian 1.0\nelement vertex 16\nproperty double x\n"
           "property double y\nproperty double z\nelement face 18\n"
           "property list uchar int vertex_indices\nend_header\n");
    for (int j = 0; j < 4; ++j)
      for (int i = 0; i < 4; ++i) b.put(x0 + h * i).put(y0 + h * j).put(0.01 * ((i + j) % 2));
    for (int j = 0; j < 3; ++j)
      for (int i = 0; i < 3; ++i) {
        const int a = 4 * j + i;
        b.put(std::uint8_t(3)).put(a).put(a + 1).put(a + 4);
        b.put(std::uint8_t(3)).put(a + 1).put(a + 5).put(a + 4);
      }
    return read(b.str(), Format::ply_binary);
  };
  const auto utm = grid(500000.123, 4000000.456, 0.1);
  ASSERT_EQ(utm.warnings.size(), 1u);
  EXPECT_THAT(utm.warnings[0], HasSubstr("coordinates reach 4e+06, where float32 (psm's "
                                         "coordinate type) is spaced 0.25 apart"));
  EXPECT_THAT(utm.warnings[0], HasSubstr("translate the mesh near the origin first"));
  EXPECT_TRUE(grid(0.123, 0.456, 0.1).warnings.empty());
  EXPECT_TRUE(grid(500000.123, 4000000.456, 1000.0).warnings.empty());
  // The rule: float's spacing at the largest |coordinate| over 1% of the mean edge length
  // (0.114 here).
  EXPECT_TRUE(grid(10000, 0, 0.1).warnings.empty());   // spacing 9.8e-4: 0.9% of an edge
  EXPECT_EQ(grid(40000, 0, 0.1).warnings.size(), 1u);  // 3.9e-3: 3.4%
  EXPECT_EQ(read("v 4000000.1 0 0\nv 4000000.2 0 0\nv 4000000.1 0.1 0\nf 1 2 3\n", Format::obj)
                .warnings.size(),
            1u);
  // Edges of 1 cm at 4,000 km: rounded away altogether; a far vertex no face uses: no warning.
  const auto gone = read("v 4e6 4e6 0\nv 4000000.01 4e6 0\nv 4e6 4000000.01 0\nf 1 2 3\n",
                         Format::obj);
  ASSERT_EQ(gone.warnings.size(), 1u);
  EXPECT_THAT(gone.warnings[0], HasSubstr("the sampled edges have no length"));
  EXPECT_TRUE(read("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1e6 0 0\nf 1 2 3\n", Format::obj)
                  .warnings.empty());
}

// A vertex no face uses may have a non-finite coordinate (scanners write their grid's empty
// points as NaN): kept as read and listed, with one warning naming the first, and written back as
// read by every format; a face using one is an error naming where the vertex was read.
TEST(IoRead, NonFiniteVerticesNoFaceUsesAreKept) {
  const float inf = std::numeric_limits<float>::infinity();
  // Six vertices, 1 and 4 non-finite; faces (0 2 3) and (2 5 3), or (0 1 2) using vertex 1.
  const std::string v6 = "0 0 0\nnan nan nan\n1 0 0\n0 1 0\n0 inf 0\n1 1 0\n";
  const std::string ply_head = kPlyHead + "element vertex 6\nproperty float x\nproperty float y\n"
                                          "property float z\nelement face 2\n"
                                          "property list uchar int vertex_indices\nend_header\n";
  // layout 0: x y z floats (the parallel path); 1: and a uchar (fixed records); 2: and an empty
  // list (records walked one by one).
  auto binary = [&](int layout, bool used) {
    ByteWriter b;
    std::string head = "ply\nformat binary_little_endian 1.0\nelement vertex 6\nproperty float x\n"
                       "property float y\nproperty float z\n";
    if (layout == 1) head += "property uchar quality\n";
    if (layout == 2) head += "property list uchar int extra\n";
    const bool extra = layout != 0;
    head += "element face 2\nproperty list uchar int vertex_indices\nend_header\n";
    b.text(head);
    const float v[6][3] = {{0, 0, 0}, {std::nanf(""), 0, 0}, {1, 0, 0},
                           {0, 1, 0}, {0, inf, 0},          {1, 1, 0}};
    for (const auto& p : v) {
      b.put(p[0]).put(p[1]).put(p[2]);
      if (extra) b.put(std::uint8_t(layout == 1 ? 7 : 0));  // a quality, or an empty list
    }
    b.put(std::uint8_t(3)).put(0).put(used ? 1 : 2).put(used ? 2 : 3);
    b.put(std::uint8_t(3)).put(2).put(5).put(3);
    return std::pair{b.str(), std::to_string(head.size() + (extra ? 13 : 12))};  // vertex 1
  };
  struct Case {
    const char* name;
    std::string text, used;  // faces not using / using vertex 1
    Format format;
    std::string first;       // how the warning and the error name vertex 1
  };
  const Case cases[] = {
      {"ply ascii", ply_head + v6 + "3 0 2 3\n3 2 5 3\n", ply_head + v6 + "3 0 1 2\n3 2 5 3\n",
       Format::ply_binary, "vertex 1, line 11"},
      {"ply binary", binary(0, false).first, binary(0, true).first, Format::ply_binary,
       "vertex 1, byte " + binary(0, false).second},
      {"ply binary, fixed records", binary(1, false).first, binary(1, true).first,
       Format::ply_binary, "vertex 1, byte " + binary(1, false).second},
      {"ply binary, walked records", binary(2, false).first, binary(2, true).first,
       Format::ply_binary, "vertex 1, byte " + binary(2, false).second},
      {"obj", "v " + std::string("0 0 0\nv nan nan nan\nv 1 0 0\nv 0 1 0\nv 0 inf 0\nv 1 1 0\n") +
                  "f 1 3 4\nf 3 6 4\n",
       "v 0 0 0\nv nan nan nan\nv 1 0 0\nv 0 1 0\nv 0 inf 0\nv 1 1 0\nf 1 2 3\nf 3 6 4\n",
       Format::obj, "vertex 2, line 2"},
      {"off", "OFF\n6 2 0\n" + v6 + "3 0 2 3\n3 2 5 3\n",
       "OFF\n6 2 0\n" + v6 + "3 0 1 2\n3 2 5 3\n", Format::off, "vertex 1, line 4"}};
  for (const Case& c : cases) {
    SCOPED_TRACE(c.name);
    const io::MeshData m = read(c.text, c.format);
    EXPECT_TRUE(valid_mesh(m));
    EXPECT_EQ(m.nonfinite_vertices, (std::vector<Index>{1, 4}));
    EXPECT_TRUE(std::isnan(m.x[1]));
    EXPECT_EQ(m.y[4], inf);
    EXPECT_THAT(m.warnings, testing::Contains(HasSubstr(
                                "2 vertices that no face uses have a non-finite coordinate (the "
                                "first is " + c.first + "); kept as read")));
    // "line 11: vertex 1" as the error says it: the place first, then the vertex.
    const std::string place = c.first.substr(c.first.find(", ") + 2);
    const std::string vertex = c.first.substr(0, c.first.find(", "));
    EXPECT_THAT(error(c.used, c.format),
                AllOf(HasSubstr(place + ": " + vertex + " has a non-finite coordinate (nan, "),
                      HasSubstr("and a face uses it; expected finite numbers")));
    for (const Format out : {Format::ply_binary, Format::ply_ascii, Format::obj, Format::off}) {
      const io::MeshData r = read(text_of(io::write_mesh_to_memory(out, m)), out);
      EXPECT_EQ(r.nonfinite_vertices, m.nonfinite_vertices) << int(out);
      EXPECT_TRUE(std::isnan(r.x[1])) << int(out);
      EXPECT_EQ(r.y[4], inf) << int(out);
      EXPECT_EQ(r.x[2], 1.0f) << int(out);
    }
    // STL holds the faces only; the vertices no face uses are not in it.
    EXPECT_EQ(read(text_of(io::write_mesh_to_memory(Format::stl, m)), Format::stl).x.size(), 4u);
    // Finite stand-ins for build_mesh, and the values read back.
    io::MeshData s = m;
    const std::vector<Real> values = io::stand_in_nonfinite(s);
    EXPECT_EQ(values.size(), 6u);
    EXPECT_EQ(s.x[1], s.x[0]);
    EXPECT_EQ(s.y[4], s.y[0]);
    EXPECT_NO_THROW((void)build_mesh(s.x, s.y, s.z, s.triangles));
    io::restore_nonfinite(s.nonfinite_vertices, values, s.x, s.y, s.z);
    EXPECT_TRUE(std::isnan(s.x[1]));
    EXPECT_EQ(s.y[4], inf);
    EXPECT_THROW(io::restore_nonfinite(s.nonfinite_vertices, Span<const Real>(values).first(3),
                                       s.x, s.y, s.z),
                 IoError);
  }
  // The writer still refuses a non-finite vertex a face uses.
  io::MeshData m = read(cases[0].text, Format::ply_binary);
  m.x[2] = std::numeric_limits<float>::quiet_NaN();
  EXPECT_NE(io_error_of([&] { io::write_mesh_to_memory(Format::ply_binary, m); })
                .find("vertex 2 has a non-finite coordinate and a face uses it"),
            std::string::npos);
}

}  // namespace
}  // namespace psm::test
