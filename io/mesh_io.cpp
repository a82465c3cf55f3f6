// Placeholder until the readers and writers land.
#include "io/mesh_io.hpp"

namespace psm::io {

std::size_t scalar_size(ScalarType t) {
  switch (t) {
    case ScalarType::i8: case ScalarType::u8: return 1;
    case ScalarType::i16: case ScalarType::u16: return 2;
    case ScalarType::i32: case ScalarType::u32: case ScalarType::f32: return 4;
    case ScalarType::f64: return 8;
  }
  return 0;
}

Format format_from_path(const std::string& path) {
  auto dot = path.find_last_of('.');
  std::string ext = dot == std::string::npos ? "" : path.substr(dot);
  for (auto& c : ext) c = char(std::tolower(static_cast<unsigned char>(c)));
  if (ext == ".ply") return Format::ply_binary;
  if (ext == ".obj") return Format::obj;
  if (ext == ".off") return Format::off;
  if (ext == ".stl") return Format::stl;
  throw IoError(path + ": unknown mesh format '" + ext + "' (expected .ply, .obj, .off or .stl)");
}

MeshData read_mesh(const std::string& path) { throw IoError(path + ": reader not implemented"); }

void write_mesh(const std::string& path, Span<const Real>, Span<const Real>, Span<const Real>,
                Span<const Index>, const std::vector<VertexAttribute>&, const WriteOptions&) {
  throw IoError(path + ": writer not implemented");
}

}  // namespace psm::io
