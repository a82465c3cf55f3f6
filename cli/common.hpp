#pragma once
// What every psm subcommand shares: loading a mesh with its warnings, the stats as JSON,
// and the checks on output paths.

#include "engine/mesh.hpp"
#include "engine/metrics.hpp"
#include "engine/orientation.hpp"
#include "io/mesh_io.hpp"

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>
#include <tbb/global_control.h>

#include <optional>
#include <string>

namespace psm::cli {

/// A file read and built into the CSR mesh; `data` keeps the PLY attributes for writing back.
struct Loaded {
  io::MeshData data;
  Mesh mesh;
  /// The coordinates read of data.nonfinite_vertices (x y z each), which `mesh` holds finite
  /// stand-ins for (io::stand_in_nonfinite); restore_nonfinite() puts them back for writing.
  std::vector<Real> nonfinite_read;
};

/// Reads `path`, prints the reader's warnings to stderr, builds the mesh. The positions and
/// triangles are then in `mesh` only (data keeps the other vertex attributes and the warnings).
/// \throws IoError for unreadable files, InvalidInput (prefixed with the path) for bad meshes.
Loaded load(const std::string& path);

/// Seams of `l` (engine/seams.hpp): the copies' representatives and, when `weld` and there are
/// copies, the mesh with them welded (the copies unused there). Without `weld`, a warning
/// (unless `quiet`) that the copies are there.
struct Seams {
  std::vector<Index> rep;
  Index copies = 0;
  std::optional<Mesh> welded;
  const Mesh& mesh(const Loaded& l) const { return welded ? *welded : l.mesh; }
  /// Each copy's position from its partner's (when welded).
  void follow(Span<Real> x, Span<Real> y, Span<Real> z) const;
  /// Each copy's nx, ny, nz attributes from its partner's (when welded; after refresh_normals
  /// over the welded surface, which leaves the copies, unused there, as read).
  void follow_normals(std::vector<io::VertexAttribute>& attrs) const;
};
Seams find_seams(const Loaded& l, const std::string& path, bool weld, bool quiet,
                 bool fixed_boundary);

/// The faces of `mesh` as the methods that read their winding should see them: the consistent
/// winding of engine/orientation.hpp, in `wound` when it reverses faces (else `wound` stays
/// empty and `mesh` is it). warn_winding() says so. The file's own faces are what is written
/// back. (psm's smooth() does this itself.)
Orientation wind(const MeshView& mesh, const std::string& path, std::optional<Mesh>& wound,
                 bool quiet);
/// A warning on stderr (unless `quiet`) when `path`'s faces disagree across edges.
void warn_winding(const std::string& path, Index misoriented, Index flipped,
                  Index nonorientable, bool quiet);

/// Before writing the moved positions ox, oy, oz of `l`: its nx, ny, nz attributes become the
/// normals of the new surface (io::refresh_normal_attributes); a warning on stderr when they
/// are of a type that cannot hold them (written as read).
void refresh_normals(Loaded& l, const std::string& path, Span<const Real> ox,
                     Span<const Real> oy, Span<const Real> oz);
/// The same over `surface` (the welded mesh of a seam: l.mesh's vertices, other faces).
void refresh_normals(Loaded& l, const std::string& path, const MeshView& surface,
                     Span<const Real> ox, Span<const Real> oy, Span<const Real> oz);

/// Puts the coordinates read of the vertices no face uses that had non-finite ones back into
/// x, y, z (the positions to be written): written as read.
void restore_nonfinite(const Loaded& l, Span<Real> x, Span<Real> y, Span<Real> z);

/// Vertices of `m` that no face uses (kIsolated).
Index isolated_vertices(const Mesh& m);

/// Warnings on stderr before writing `l` to `output` (call after check_output_path): --ascii
/// (`ascii`) for an output that is not PLY (it changes only PLY output), and what the output's
/// format cannot hold: a PLY's other vertex properties outside PLY (but a colour in OBJ) and its
/// header comments, an OBJ's texture mapping outside OBJ; in STL, polygons and vertices no face
/// uses.
void warn_output_format(const Loaded& l, const std::string& output, bool ascii);

/// Runs f; an InvalidInput it throws (an engine's refusal of a parameter, which names the
/// function and the parameter) comes out prefixed with `file`, as every CLI error names the file.
template <class F>
void naming_the_file(const std::string& file, F&& f) {
  try {
    f();
  } catch (const InvalidInput& e) {
    throw InvalidInput(file + ": " + e.what());
  }
}

/// j as one line of JSON; bytes of a string that are not UTF-8 (a file name of another
/// encoding) become U+FFFD instead of failing the dump.
inline std::string json_text(const nlohmann::json& j) {
  return j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
}

/// Throws InvalidInput when `output` names the same file as `input` and `allow` is false:
/// the input is never replaced unless the user asks for it; then IoError when `output` could
/// not be written (io::check_writable), before any work.
void check_output_path(const std::string& input, const std::string& output, bool allow);

/// Option checks with readable messages (CLI11's PositiveNumber prints DBL_MAX in full): a
/// finite number > 0, a finite number >= 0, a whole number in [0, 2^64) written in decimal.
extern const CLI::Validator kPositive;
extern const CLI::Validator kNonNegative;
extern const CLI::Validator kUnsigned64;

/// --threads N as a TBB limit: at most the machine's concurrency (a larger N would only make
/// TBB reserve memory for threads it never starts); none for N == 0 (all cores). Returns the
/// number of threads that will run.
int limit_threads(int requested, std::optional<tbb::global_control>& limit);

nlohmann::json stats_json(const MeshStats& s);
/// The metric keys of `psm eval --json` (SPEC 5).
nlohmann::json report_json(const QualityReport& r);

/// Subcommands; each adds itself to the app and runs from its callback.
void add_info(CLI::App& app);
void add_convert(CLI::App& app);
void add_demo(CLI::App& app);
void add_smooth(CLI::App& app);
void add_noise(CLI::App& app);
void add_eval(CLI::App& app);
void add_render(CLI::App& app);

}  // namespace psm::cli
