// Shared pieces of the psm subcommands.
#include "cli/common.hpp"

#include <filesystem>
#include <iostream>

namespace psm::cli {

Loaded load(const std::string& path) {
  Loaded l;
  l.data = io::read_mesh(path);
  for (const auto& w : l.data.warnings) std::cerr << "psm: warning: " << path << ": " << w << "\n";
  try {
    l.mesh = build_mesh(Span<const Real>(l.data.x), Span<const Real>(l.data.y),
                        Span<const Real>(l.data.z), Span<const Index>(l.data.triangles));
  } catch (const InvalidInput& e) {
    throw InvalidInput(path + ": " + e.what());
  }
  return l;
}

void check_output_path(const std::string& input, const std::string& output, bool allow) {
  std::error_code ec;
  if (!allow && std::filesystem::equivalent(input, output, ec))
    throw InvalidInput(output + ": output is the input file; pass --overwrite-input to replace it");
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
