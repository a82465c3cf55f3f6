// Corruption sweep: every truncation and every single-byte change (xor 0xFF and a few chosen
// bytes) of a small valid file per reader path either reads as a valid mesh or throws IoError,
// never anything else. Run under ASan+UBSan it also shows that no read leaves its buffer: the
// mutated copy is allocated to its exact size.
#include "io_test_helpers.hpp"

#include <memory>

namespace psm::test {
namespace {

using io::Format;

struct Outcome {
  std::size_t ok = 0, io_errors = 0;
};

// Reads one mutated copy. The bytes live in a buffer of exactly their size, so a read past the
// end is a heap overflow the sanitizer reports.
void read_one(const std::string& bytes, Format f, Outcome& out, const std::string& what) {
  std::unique_ptr<char[]> exact(new char[bytes.size() + (bytes.empty() ? 1 : 0)]);
  std::memcpy(exact.get(), bytes.data(), bytes.size());
  const std::span<const std::byte> view(reinterpret_cast<const std::byte*>(exact.get()),
                                        bytes.size());
  try {
    const io::MeshData m = io::read_mesh_from_memory(view, f, "sweep");
    const auto valid = valid_mesh(m);
    EXPECT_TRUE(valid) << what;
    ++out.ok;
  } catch (const IoError& e) {
    const std::string msg = e.what();
    EXPECT_EQ(msg.rfind("sweep: ", 0), 0u) << what << ": " << msg;  // names the file
    ++out.io_errors;
  } catch (const std::exception& e) {
    ADD_FAILURE() << what << ": unexpected " << typeid(e).name() << ": " << e.what();
  }
}

Outcome sweep(const std::string& file, Format f) {
  Outcome out;
  for (std::size_t n = 0; n < file.size(); ++n)
    read_one(file.substr(0, n), f, out, "truncated to " + std::to_string(n));
  const unsigned char values[] = {0xFF, '9', '-', ' ', '\n', 0, '3', '.', 'e', 0x7F, 0x80};
  std::string copy = file;
  for (std::size_t i = 0; i < file.size(); ++i) {
    for (const unsigned char v : values) {
      copy[i] = char(v == 0xFF ? static_cast<unsigned char>(file[i]) ^ 0xFF : v);
      if (copy[i] != file[i])
        read_one(copy, f, out, "byte " + std::to_string(i) + " set to " + std::to_string(int(v)));
    }
    copy[i] = file[i];
  }
  // A few hundred random multi-byte changes (deterministic), for combinations single flips miss.
  for (std::uint64_t r = 0; r < 300; ++r) {
    copy = file;
    const int changes = 2 + int(r % 4);
    for (int c = 0; c < changes; ++c) {
      const auto i = std::size_t((shapes::hash_unit(r, 2 * c) + 1) / 2 * double(file.size()));
      const auto v = static_cast<unsigned char>((shapes::hash_unit(r, 2 * c + 1) + 1) * 128);
      copy[std::min(i, file.size() - 1)] = char(v);
    }
    read_one(copy, f, out, "random change " + std::to_string(r));
  }
  return out;
}

// A small closed mesh (a cube of 8 vertices, 12 triangles) with uneven coordinates.
shapes::Soup small_cube() {
  auto s = shapes::cube(1, 2.0);
  shapes::jitter(s, 0.01, 3);
  return s;
}

std::string written(Format f, const std::vector<io::VertexAttribute>& attrs = {}) {
  const auto s = small_cube();
  return text_of(io::write_mesh_to_memory(f, s.x, s.y, s.z, s.tri, attrs));
}

std::vector<io::VertexAttribute> colours(std::size_t nv) {
  io::VertexAttribute red{"red", io::ScalarType::u8, std::vector<std::byte>(nv, std::byte(200))};
  io::VertexAttribute q{"quality", io::ScalarType::f32, std::vector<std::byte>(4 * nv)};
  return {red, q};
}

void expect_sweep_passes(const std::string& file, Format f) {
  // The original must read, or the sweep proves nothing.
  Outcome base;
  read_one(file, f, base, "original");
  ASSERT_EQ(base.ok, 1u);
  const Outcome out = sweep(file, f);
  // Both outcomes occur: a sweep where everything fails (or passes) tests little.
  EXPECT_GT(out.ok, 0u);
  EXPECT_GT(out.io_errors, file.size() / 2);
}

TEST(IoCorruption, PlyAscii) {
  expect_sweep_passes(written(Format::ply_ascii, colours(8)), Format::ply_ascii);
}
TEST(IoCorruption, PlyBinaryLittleEndian) {
  expect_sweep_passes(written(Format::ply_binary), Format::ply_binary);
}
TEST(IoCorruption, PlyBinaryWithAttributes) {
  expect_sweep_passes(written(Format::ply_binary, colours(8)), Format::ply_binary);
}

TEST(IoCorruption, PlyBigEndianGeneralLayout) {
  // Big-endian, double coordinates, a list in the vertex element, extra face properties and an
  // extra element: every slow path of the binary reader.
  ByteWriter b(true);
  b.text("ply\nformat binary_big_endian 1.0\nelement vertex 4\nproperty double x\n"
         "property float y\nproperty list uchar short extra\nproperty short z\n"
         "element face 2\nproperty uchar red\nproperty list ushort int vertex_indices\n"
         "element edge 1\nproperty list uchar int ends\nend_header\n");
  for (int i = 0; i < 4; ++i)
    b.put(double(i) * 0.5).put(float(i % 2)).put(std::uint8_t(1)).put(std::int16_t(i))
        .put(std::int16_t(i / 2));
  b.put(std::uint8_t(9)).put(std::uint16_t(3)).put(0).put(1).put(2);
  b.put(std::uint8_t(9)).put(std::uint16_t(4)).put(0).put(2).put(3).put(1);
  b.put(std::uint8_t(2)).put(0).put(3);
  expect_sweep_passes(b.str(), Format::ply_binary);
}

TEST(IoCorruption, Obj) {
  std::string obj = "# cube\nmtllib c.mtl\no cube\n";
  const std::string base = written(Format::obj);
  obj += base.substr(base.find("\nv ") + 1, base.find("\nf ") - base.find("\nv "));
  obj += "vt 0 0\nvn 0 0 1\nusemtl m\ns off\nf 1/1 2/1 3/1\nf 1//1 3//1 4//1\nf -1 -2 -3 -4\n"
         "f 5/1/1 6/1/1 7/1/1 8/1/1\nf 1 5 6 2\n";
  expect_sweep_passes(obj, Format::obj);
}

TEST(IoCorruption, Off) {
  std::string off = written(Format::off);
  off.replace(0, 4, "COFF\n# comment\n");
  expect_sweep_passes(off, Format::off);
}

TEST(IoCorruption, StlBinary) { expect_sweep_passes(written(Format::stl), Format::stl); }

TEST(IoCorruption, StlAscii) {
  const auto s = small_cube();
  std::string stl = "solid cube\n";
  for (std::size_t f = 0; f < 4; ++f) {
    stl += " facet normal 0 0 1\n  outer loop\n";
    for (int k = 0; k < 3; ++k) {
      const Index v = s.tri[3 * f + std::size_t(k)];
      stl += "   vertex " + std::to_string(s.x[v]) + " " + std::to_string(s.y[v]) + " " +
             std::to_string(s.z[v]) + "\n";
    }
    stl += "  endloop\n endfacet\n";
  }
  stl += "endsolid cube\n";
  expect_sweep_passes(stl, Format::stl);
}

}  // namespace
}  // namespace psm::test
