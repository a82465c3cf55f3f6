// Shared pieces of the psm subcommands.
#include "cli/common.hpp"

#include "engine/seams.hpp"

#include <tbb/info.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <iostream>
#include <vector>

namespace psm::cli {

Loaded load(const std::string& path) {
  Loaded l;
  l.data = io::read_mesh(path);
  for (const auto& w : l.data.warnings) std::cerr << "psm: warning: " << path << ": " << w << "\n";
  l.nonfinite_read = io::stand_in_nonfinite(l.data);  // no face uses them: nothing reads them
  try {
    l.mesh = build_mesh(Span<const Real>(l.data.x), Span<const Real>(l.data.y),
                        Span<const Real>(l.data.z), Span<const Index>(l.data.triangles));
  } catch (const InvalidInput& e) {
    throw InvalidInput(path + ": " + e.what());
  }
  // The mesh holds its own copies of the positions and triangles: 36 bytes a vertex less at the
  // peak of a smooth. The file's other vertex attributes stay for the writer.
  std::vector<Real>().swap(l.data.x);  // swap, not = {}: that keeps the capacity
  std::vector<Real>().swap(l.data.y);
  std::vector<Real>().swap(l.data.z);
  std::vector<Index>().swap(l.data.triangles);
  return l;
}

void refresh_normals(Loaded& l, const std::string& path, Span<const Real> ox,
                     Span<const Real> oy, Span<const Real> oz) {
  refresh_normals(l, path, view(l.mesh), ox, oy, oz);
}

void refresh_normals(Loaded& l, const std::string& path, const MeshView& surface,
                     Span<const Real> ox, Span<const Real> oy, Span<const Real> oz) {
  const io::NormalAttributes r =
      io::refresh_normal_attributes(l.data.vertex_attributes, surface, ox, oy, oz);
  if (r == io::NormalAttributes::kept)
    std::cerr << "psm: warning: " << path
              << ": the vertex normals nx, ny, nz are not float or double; written as read, "
                 "not recomputed for the new positions\n";
}

Seams find_seams(const Loaded& l, const std::string& path, bool weld, bool quiet,
                 bool fixed_boundary) {
  Seams s;
  s.rep = seam_representatives(view(l.mesh), &s.copies);
  if (weld && s.copies)
    s.welded = build_mesh(l.mesh.x, l.mesh.y, l.mesh.z, welded_triangles(view(l.mesh), s.rep));
  else if (s.copies && !quiet)
    std::cerr << "psm: warning: " << path << ": " << s.copies
              << " boundary vertices lie exactly on another (a seam, where a mesh was saved with "
              << "its parts apart): " << (fixed_boundary ? "kept as boundary" : "torn apart")
              << "; --weld smooths across them\n";
  return s;
}

void Seams::follow(Span<Real> x, Span<Real> y, Span<Real> z) const {
  if (!welded) return;
  for (std::size_t i = 0; i < rep.size(); ++i)
    if (rep[i] != i) x[i] = x[rep[i]], y[i] = y[rep[i]], z[i] = z[rep[i]];
}

void Seams::follow_normals(std::vector<io::VertexAttribute>& attrs) const {
  if (!welded) return;
  for (io::VertexAttribute& a : attrs) {
    if (a.name != "nx" && a.name != "ny" && a.name != "nz") continue;
    const std::size_t w = io::scalar_size(a.type);
    for (std::size_t i = 0; i < rep.size(); ++i)
      if (rep[i] != i)
        std::copy_n(a.data.begin() + std::ptrdiff_t(rep[i] * w), w,
                    a.data.begin() + std::ptrdiff_t(i * w));
  }
}

void check_output_path(const std::string& input, const std::string& output, bool allow) {
  std::error_code ec;
  if (!allow && std::filesystem::equivalent(input, output, ec))
    throw InvalidInput(output + ": output is the input file; pass --overwrite-input to replace it");
  io::check_writable(output);  // now, not after minutes of smoothing
}

Orientation wind(const MeshView& v, const std::string& path, std::optional<Mesh>& wound,
                 bool quiet) {
  Orientation o = consistent_orientation(v);
  if (o.flipped) wound = build_mesh(v.x, v.y, v.z, oriented_triangles(v, o));
  warn_winding(path, o.misoriented_edges, o.flipped, o.nonorientable, quiet);
  return o;
}

void warn_winding(const std::string& path, Index misoriented, Index flipped,
                  Index nonorientable, bool quiet) {
  if (!misoriented || quiet) return;
  std::cerr << "psm: warning: " << path << ": " << misoriented
            << " edge(s) join faces wound opposite ways; psm works on them with " << flipped
            << " face(s) reversed";
  if (nonorientable) std::cerr << " (" << nonorientable << " part(s) cannot be wound one way)";
  std::cerr << "; the faces are written as read\n";
}

void restore_nonfinite(const Loaded& l, Span<Real> x, Span<Real> y, Span<Real> z) {
  io::restore_nonfinite(l.data.nonfinite_vertices, l.nonfinite_read, x, y, z);
}

Index isolated_vertices(const Mesh& m) {
  return Index(std::count_if(m.vertex_flags.begin(), m.vertex_flags.end(),
                             [](std::uint8_t f) { return (f & kIsolated) != 0; }));
}

void warn_output_format(const Loaded& l, const std::string& output, bool ascii) {
  const io::Format f = io::format_from_path(output);
  if (ascii && f != io::Format::ply_binary)
    std::cerr << "psm: warning: --ascii changes only PLY output; " << output
              << " is written as its format is (OBJ and OFF are text, STL is binary)\n";
  // PLY holds every property, OBJ the colour it writes (io::obj_colour).
  const auto rgb = io::obj_colour(l.data.vertex_attributes);
  std::string names;
  for (const auto& a : l.data.vertex_attributes)
    if (f != io::Format::ply_binary &&
        !(f == io::Format::obj && std::find(rgb.begin(), rgb.end(), &a) != rgb.end()))
      names += (names.empty() ? "" : " ") + a.name;
  if (!names.empty())
    std::cerr << "psm: warning: " << output << ": only PLY holds the input's other vertex "
              << "properties (" << names << "); not written\n";
  if (f != io::Format::ply_binary && !l.data.ply_comments.empty())
    std::cerr << "psm: warning: " << output << ": only PLY holds the input's header comments ("
              << l.data.ply_comments.size() << " line(s)); not written\n";
  if (f != io::Format::obj && !l.data.obj_texture.empty())
    std::cerr << "psm: warning: " << output << ": only OBJ holds the input's texture mapping "
              << "and parts (vt, usemtl, mtllib, o, g, s); not written\n";
  if (const Index isolated = isolated_vertices(l.mesh); f == io::Format::stl && isolated > 0)
    std::cerr << "psm: warning: " << output << ": STL holds faces only; the input's vertices "
              << "that no face uses (" << isolated << ") are not written\n";
  if (f == io::Format::stl && !l.data.polygons.empty())
    std::cerr << "psm: warning: " << output << ": STL holds triangles only; the input's "
              << l.data.polygons.size() << " face(s) of more than 3 corners are written as their "
              << "triangles\n";
}

namespace {

CLI::Validator number_check(bool zero_allowed) {
  const char* what = zero_allowed ? "a finite number >= 0" : "a finite number > 0";
  return CLI::Validator(
      [zero_allowed, what](std::string& text) -> std::string {
        double v = 0;
        if (!CLI::detail::lexical_cast(text, v) || !std::isfinite(v) || v < 0 ||
            (v == 0 && !zero_allowed))
          return std::string("expected ") + what + ", got " + text;
        return {};
      },
      zero_allowed ? "NUMBER >= 0" : "NUMBER > 0");
}

}  // namespace

const CLI::Validator kPositive = number_check(false);
const CLI::Validator kNonNegative = number_check(true);
const CLI::Validator kUnsigned64(
    [](std::string& text) -> std::string {
      std::uint64_t v = 0;
      const char* end = text.data() + text.size();
      const auto [ptr, ec] = std::from_chars(text.data(), end, v);
      if (text.empty() || ec != std::errc() || ptr != end)
        return "expected a whole number from 0 to 18446744073709551615, got " + text;
      return {};
    },
    "UINT64");

int limit_threads(int requested, std::optional<tbb::global_control>& limit) {
  const int cores = tbb::info::default_concurrency();
  if (requested <= 0) return cores;
  limit.emplace(tbb::global_control::max_allowed_parallelism,
                std::size_t(std::min(requested, cores)));
  // The limit in force, as TBB reports it (what `--json` prints as "threads").
  return int(tbb::global_control::active_value(tbb::global_control::max_allowed_parallelism));
}

nlohmann::json stats_json(const MeshStats& s) {
  return {{"vertices", s.vertices},
          {"faces", s.faces},
          {"edges", s.edges},
          {"mean_edge", s.mean_edge},
          {"bbox_min", {s.bbox.min[0], s.bbox.min[1], s.bbox.min[2]}},
          {"bbox_max", {s.bbox.max[0], s.bbox.max[1], s.bbox.max[2]}},
          {"bbox_diagonal", s.bbox.diagonal()},
          {"boundary_edges", s.boundary_edges},
          {"boundary_loops", s.boundary_loops},
          {"nonmanifold_edges", s.nonmanifold_edges},
          {"nonmanifold_vertices", s.nonmanifold_vertices},
          {"isolated_vertices", s.isolated_vertices},
          {"degenerate_faces", s.degenerate_faces},
          {"components", s.components}};
}

}  // namespace psm::cli
