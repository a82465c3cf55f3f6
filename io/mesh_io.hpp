#pragma once
// Mesh files in and out: PLY (ASCII, binary little/big endian), OBJ, OFF, STL (ASCII/binary).
// Readers produce an indexed triangle set (polygons fan-triangulated, STL corners welded by exact
// position) plus what is needed to write the file back unchanged: the polygons themselves, the
// per-vertex properties a PLY carries, an OBJ's texture mapping.
// Writers go to a temporary file in the target folder and rename it into place.

#include "engine/mesh.hpp"
#include "engine/types.hpp"

#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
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

inline constexpr Index kNoUv = Index(-1);        ///< ObjTexture::corner_uv: a corner without vt
inline constexpr Index kNoMaterial = Index(-1);  ///< ObjTexture::face_material: no material

/// What an OBJ needs to keep its texture mapping and its parts through psm, whose smoothers move
/// the positions only: its texture coordinates, each triangle corner's coordinate, its material
/// libraries, each triangle's material, and the objects, groups and smoothing groups (`o`, `g`,
/// `s`) each triangle is in. Read from OBJ (empty for the other formats and for an OBJ without
/// them) and written back to OBJ (the other writers drop it). Vertex normals (vn) are not kept:
/// they describe the surface before a smooth, and viewers compute them.
struct ObjTexture {
  std::vector<float> uv;               ///< u, v of each `vt` (a third value w is dropped)
  std::vector<Index> corner_uv;        ///< #F*3 indices into uv / 2, or kNoUv; empty: none used
  std::vector<std::string> mtllib;     ///< what follows each `mtllib`, in file order
  std::vector<std::string> materials;  ///< the `usemtl` names, in order of first use
  std::vector<Index> face_material;    ///< #F indices into materials, or kNoMaterial; empty: none
  /// The `o`, `g` and `s` lines in force at a face, whole ("o car", "g wheel left", "s 1"; empty:
  /// none yet), in order of first use.
  std::vector<std::array<std::string, 3>> groups;
  std::vector<Index> face_group;  ///< #F indices into groups; empty: the file has none
  bool empty() const {
    return uv.empty() && mtllib.empty() && materials.empty() && groups.empty();
  }
};

/// The faces of more than three corners as the file has them (quads, polygons), so that writing
/// the mesh back writes them rather than their triangles: a smoother moves the vertices and
/// keeps the faces. Polygon k has the corners corners[offsets[k] .. offsets[k + 1]) (vertex
/// indices, the file's order) and stands for the triangles [first[k], end[k]) of
/// MeshData::triangles (its fan, or its ear clipping: untangle_polygons), which are contiguous;
/// the polygons are in file order. The other triangles are faces of their own. Empty for a file
/// of triangles (and for STL). A polygon whose triangles were all dropped (finish_mesh: they
/// repeat an index) is dropped with them.
struct Polygons {
  std::vector<Index> offsets;     ///< #P + 1 offsets into corners; empty: no polygon
  std::vector<Index> corners;     ///< the polygons' vertex indices
  std::vector<Index> first, end;  ///< #P each: the triangles each polygon stands for
  /// OBJ: each corner's texture coordinate (ObjTexture::uv / 2, or kNoUv), as corners; empty
  /// when no polygon corner has one. Written with the polygon when every corner has one.
  std::vector<Index> corner_uv;
  bool empty() const { return first.empty(); }
  std::size_t size() const { return first.size(); }
  /// The faces of a file with these polygons among `triangles` triangles: the polygons and the
  /// triangles that none of them stands for.
  std::size_t faces(std::size_t triangles) const {
    for (std::size_t k = 0; k < size(); ++k) triangles -= end[k] - first[k] - 1;
    return triangles;
  }
};

/// Whether OBJ output writes a red, green or blue attribute of type t as a vertex colour (0..1):
/// float and double as they are, uchar and ushort scaled by 255 and 65535; other integer types
/// have no agreed range.
inline bool obj_colour_type(ScalarType t) {
  return t == ScalarType::f32 || t == ScalarType::f64 || t == ScalarType::u8 ||
         t == ScalarType::u16;
}

/// The attributes red, green, blue that OBJ output writes as its vertex colour: all three, each
/// of a type obj_colour_type() takes; otherwise three nulls (no colour is written).
std::array<const VertexAttribute*, 3> obj_colour(const std::vector<VertexAttribute>& attributes);

/// What a reader returns and a writer takes.
struct MeshData {
  std::vector<Real> x, y, z;                       ///< #V each
  std::vector<Index> triangles;                    ///< #F*3
  /// A PLY's other vertex properties (carried to PLY output), or an OBJ's vertex colours as
  /// float red, green, blue (carried to OBJ and PLY output).
  std::vector<VertexAttribute> vertex_attributes;
  ObjTexture obj_texture;                          ///< OBJ only; carried to OBJ output
  Polygons polygons;  ///< the faces of more than 3 corners; carried to PLY, OBJ and OFF output
  /// A PLY header's `comment` and `obj_info` lines, whole ("comment TextureFile t.png"), in
  /// file order; carried to PLY output, before the writer's own comment.
  std::vector<std::string> ply_comments;
  /// Vertices with a non-finite coordinate (NaN or infinite: scanners write their grid's empty
  /// points so), ascending. No face uses them (a face using one fails the read); they are kept
  /// as read, with a warning, and written back as read. build_mesh refuses non-finite
  /// positions: give them finite stand-ins first (stand_in_nonfinite) and put the values read
  /// back before writing (restore_nonfinite).
  std::vector<Index> nonfinite_vertices;
  /// Non-fatal findings (a duplicate face, dropped degenerate faces, ignored properties), one
  /// sentence each without the file name: callers prefix it, as errors already carry it.
  std::vector<std::string> warnings;
};

/// Moves each of d.nonfinite_vertices to the first triangle's first corner (finite; no face uses
/// them, so nothing of the mesh reads them: build_mesh accepts it, every smoother copies them)
/// and returns their coordinates as read, x y z per vertex, for restore_nonfinite(). Returns an
/// empty vector when there are none. \throws IoError if an index is out of range or d has no
/// triangle to take the stand-in from.
std::vector<Real> stand_in_nonfinite(MeshData& d);
/// Puts `values` (from stand_in_nonfinite) back into x, y, z (#V each) at `vertices` (its
/// MeshData::nonfinite_vertices). \throws IoError if the sizes do not match.
void restore_nonfinite(Span<const Index> vertices, Span<const Real> values, Span<Real> x,
                       Span<Real> y, Span<Real> z);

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

/// Reads a mesh held in memory (tests, fuzzing, data from elsewhere). For reading, ply_binary and
/// ply_ascii both mean "PLY" (the header says which), stl means ASCII or binary STL (the file
/// size decides). `name` stands for the file in messages and warnings.
/// \throws IoError as read_mesh.
MeshData read_mesh_from_memory(Span<const std::byte> bytes, Format format,
                               const std::string& name);
inline MeshData read_mesh_from_memory(std::string_view text, Format format,
                                      const std::string& name) {
  return read_mesh_from_memory(std::as_bytes(Span<const char>(text.data(), text.size())), format,
                               name);
}

struct WriteOptions {
  bool ply_ascii = false;         ///< with a .ply path: write ASCII instead of binary little-endian
  std::optional<Format> format;   ///< when set, overrides the extension (and ply_ascii)
  /// Written to OBJ output with the geometry (validated against it first); not copied: must
  /// outlive the call. Other formats ignore it.
  const ObjTexture* obj_texture = nullptr;
  /// Header lines for PLY output (MeshData::ply_comments; each "comment ..." or "obj_info ...",
  /// without line breaks, else IoError); not copied: must outlive the call.
  const std::vector<std::string>* ply_comments = nullptr;
  /// Faces written by PLY, OBJ and OFF in place of the triangles they stand for (MeshData::
  /// polygons; their ranges and indices validated first); STL writes the triangles. Not copied.
  const Polygons* polygons = nullptr;
};

/// Writes atomically (temporary file in the same folder, synced, then renamed; a symbolic link
/// is written through, its target replaced). x, y, z: #V each;
/// triangles: #F*3; attributes: #V values each, written to PLY (OBJ writes red, green, blue
/// as its vertex colour when obj_colour_type() takes their types; OFF and STL drop them);
/// names must be single tokens other than x, y, z, and unique. Positions must be finite (the
/// readers reject anything else). On failure the temporary file is removed and an existing file
/// at `path` is left as it was.
/// \throws IoError naming the path (and strerror) when the folder is not writable, the disk is
///         full, or sizes, indices or attributes are inconsistent.
void write_mesh(const std::string& path, Span<const Real> x, Span<const Real> y,
                Span<const Real> z, Span<const Index> triangles,
                const std::vector<VertexAttribute>& attributes = {}, const WriteOptions& opt = {});

inline void write_mesh(const std::string& path, const MeshData& m, WriteOptions opt = {}) {
  if (!opt.obj_texture) opt.obj_texture = &m.obj_texture;
  if (!opt.ply_comments) opt.ply_comments = &m.ply_comments;
  write_mesh(path, m.x, m.y, m.z, m.triangles, m.vertex_attributes, opt);
}

/// What refresh_normal_attributes() found.
enum class NormalAttributes : std::uint8_t {
  absent,      ///< no nx, ny, nz (or not all three): nothing to do
  recomputed,  ///< nx, ny, nz now hold the normals of the new positions
  kept,        ///< nx, ny, nz are not all float or double (e.g. quantised): left as they were
};

/// After the positions of a mesh changed (a smooth, added noise): the vertex attributes nx, ny,
/// nz, when all three are present as float or double, are recomputed as the unit vertex normals
/// of the new positions x, y, z (psm::vertex_normals) at every vertex whose star moved (the
/// vertex or a neighbour), so that a file's normals describe its new surface instead of the old
/// one's; where nothing moved they stay as read (a scanner's normals, say), and so does every
/// other attribute. The file's orientation is kept, part by part: when the old normals of a
/// connected part point against the new ones on the whole (a negative sum of the dot products;
/// normals that disagree with the winding), all its new ones are flipped, so a shell written
/// inside out beside one written right keeps both as they were. A vertex without a normal in the
/// new positions (isolated, a fan of zero area) keeps its old one, and a non-finite old normal
/// takes no part in choosing the orientation. `before`: the mesh at the
/// positions the attributes were read with. Normals are computed in double and stored in the
/// attributes' type. Deterministic for any thread count.
/// \throws IoError, when the normals are float or double, if they or x, y, z do not hold
///         before.num_vertices() values.
NormalAttributes refresh_normal_attributes(std::vector<VertexAttribute>& attributes,
                                           const MeshView& before, Span<const Real> x,
                                           Span<const Real> y, Span<const Real> z);

/// The bytes write_mesh would write in `format` (validated the same way; "<memory>" in messages).
/// \throws IoError when sizes are inconsistent, an index is out of range or a position is not
///         finite.
std::vector<std::byte> write_mesh_to_memory(Format format, Span<const Real> x, Span<const Real> y,
                                            Span<const Real> z, Span<const Index> triangles,
                                            const std::vector<VertexAttribute>& attributes = {},
                                            const ObjTexture* obj_texture = nullptr,
                                            const std::vector<std::string>* ply_comments = nullptr,
                                            const Polygons* polygons = nullptr);
inline std::vector<std::byte> write_mesh_to_memory(Format format, const MeshData& m) {
  return write_mesh_to_memory(format, m.x, m.y, m.z, m.triangles, m.vertex_attributes,
                              &m.obj_texture, &m.ply_comments, &m.polygons);
}

/// Writes `bytes` to `path` as write_mesh writes a mesh: a temporary file beside it, renamed into
/// place when complete; removed on failure (and on a signal, see below); an existing read-only
/// file is not replaced. For the other outputs of a program (images, reports).
/// \throws IoError naming the path and the system's reason.
void write_file(const std::string& path, Span<const std::byte> bytes);

/// Checks, before any work, that write_file (and write_mesh, which also needs a known extension
/// when `mesh` is true) could write `path`: the folder exists and takes a new file, the name
/// fits, and an existing file there is a regular file that may be replaced. Creates and removes
/// the temporary file that writing would use; `path` itself is not touched. A program that
/// computes its output for minutes calls this first.
/// \throws IoError as write_file would (or for an unknown extension).
void check_writable(const std::string& path, bool mesh = true);

/// Removes the temporary files of the writes in progress (write_mesh's `.<name>.tmp.*`), so
/// that a program stopped by a signal leaves no partial file behind. Async-signal-safe: meant
/// for a signal handler; the writes it interrupts then fail.
void remove_partial_outputs() noexcept;

/// Installs handlers for SIGINT, SIGTERM and SIGHUP that call remove_partial_outputs() and then
/// end the process by the signal as before (the default action). Opt-in, for programs that have
/// no handlers of their own (the psm command calls it).
void remove_partial_outputs_on_signals();

}  // namespace psm::io
