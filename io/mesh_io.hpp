#pragma once
// Mesh files in and out: PLY (ASCII, binary little/big endian), OBJ, OFF, STL (ASCII/binary).
// Readers produce an indexed triangle set (polygons fan-triangulated, STL corners welded by exact
// position) plus the per-vertex properties a PLY carries, so they can be written back unchanged.
// Writers go to a temporary file in the target folder and rename it into place.

#include "engine/types.hpp"

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace psm::io {

/// Scalar types of PLY properties (also the in-memory type of a carried attribute).
enum class ScalarType : std::uint8_t { i8, u8, i16, u16, i32, u32, f32, f64 };

std::size_t scalar_size(ScalarType t);

/// A per-vertex property other than x, y, z (colour, normal, confidence, quality...), kept with
/// its original name and type. data: #V * scalar_size(type) bytes, host byte order.
struct VertexAttribute {
  std::string name;
  ScalarType type = ScalarType::f32;
  std::vector<std::byte> data;
};

/// What a reader returns and a writer takes.
struct MeshData {
  std::vector<Real> x, y, z;                       ///< #V each
  std::vector<Index> triangles;                    ///< #F*3
  std::vector<VertexAttribute> vertex_attributes;  ///< PLY only; carried to PLY output
  std::vector<std::string> warnings;               ///< non-fatal findings (e.g. duplicate face)
};

enum class Format {
  ply_binary,  ///< binary little-endian PLY (default for .ply)
  ply_ascii,
  obj,
  off,
  stl,         ///< binary STL
};

/// Format chosen from the file extension (.ply .obj .off .stl, case-insensitive).
/// \throws IoError for an unknown extension.
Format format_from_path(const std::string& path);

/// Reads a mesh; the format is taken from the extension.
/// \throws IoError naming the file, the line (text) or byte offset (binary) and what was expected.
MeshData read_mesh(const std::string& path);

struct WriteOptions {
  bool ply_ascii = false;  ///< with a .ply path: write ASCII instead of binary little-endian
};

/// Writes atomically (temporary file in the same folder, then rename). x, y, z: #V each;
/// triangles: #F*3; attributes: written to PLY only (other formats drop them).
/// \throws IoError when the folder is not writable, the disk is full, or sizes are inconsistent.
void write_mesh(const std::string& path, Span<const Real> x, Span<const Real> y,
                Span<const Real> z, Span<const Index> triangles,
                const std::vector<VertexAttribute>& attributes = {}, const WriteOptions& opt = {});

inline void write_mesh(const std::string& path, const MeshData& m, const WriteOptions& opt = {}) {
  write_mesh(path, m.x, m.y, m.z, m.triangles, m.vertex_attributes, opt);
}

}  // namespace psm::io
