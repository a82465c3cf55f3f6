// psm info INPUT [--json]: counts and topology of a mesh file.
#include "cli/common.hpp"
#include "engine/noise_level.hpp"
#include "engine/seams.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <iostream>
#include <memory>
#include <vector>

namespace psm::cli {

namespace {

// The edges of the file's own faces (a polygon's sides, without the diagonals of the triangles
// it stands for): their count and mean length, in double.
std::pair<std::size_t, double> file_edges(const MeshView& m, const io::Polygons& poly) {
  std::vector<std::uint64_t> keys;
  keys.reserve(m.triangles.size());
  auto side = [&](Index a, Index b) {
    if (a == b) return;  // a corner repeated in a polygon: no edge
    if (a > b) std::swap(a, b);
    keys.push_back(std::uint64_t(a) << 32 | b);
  };
  const std::size_t nt = m.num_faces();
  for (std::size_t t = 0, k = 0; t < nt;) {
    if (k < poly.size() && poly.first[k] == t) {
      const Index* c = poly.corners.data() + poly.offsets[k];
      const std::size_t n = poly.offsets[k + 1] - poly.offsets[k];
      for (std::size_t q = 0; q < n; ++q) side(c[q], c[(q + 1) % n]);
      t = poly.end[k++];
    } else {
      const Index* c = m.triangles.data() + 3 * t++;
      side(c[0], c[1]), side(c[1], c[2]), side(c[2], c[0]);
    }
  }
  std::sort(keys.begin(), keys.end());
  keys.erase(std::unique(keys.begin(), keys.end()), keys.end());
  double sum = 0;
  for (const std::uint64_t e : keys) {
    const Index a = Index(e >> 32), b = Index(e);
    const double dx = double(m.x[a]) - m.x[b], dy = double(m.y[a]) - m.y[b],
                 dz = double(m.z[a]) - m.z[b];
    sum += std::sqrt(dx * dx + dy * dy + dz * dz);
  }
  return {keys.size(), keys.empty() ? 0.0 : sum / double(keys.size())};
}

}  // namespace

void add_info(CLI::App& app) {
  struct Opts {
    std::string input;
    bool json = false;
  };
  auto o = std::make_shared<Opts>();
  CLI::App* sub = app.add_subcommand("info", "Print vertex/face counts, edge lengths and topology");
  sub->add_option("INPUT", o->input, "Mesh file (.ply .obj .off .stl)")->required();
  sub->add_flag("--json", o->json, "Print one JSON object on stdout");
  sub->callback([o] {
    const Loaded l = load(o->input);
    const MeshStats s = mesh_stats(view(l.mesh));
    nlohmann::json j = stats_json(s);
    j["file"] = o->input;
    // What `psm smooth --stop risk` assumes unless --noise-sigma is given (noise_level.hpp).
    const double sigma = estimate_noise_sigma(view(l.mesh));
    j["noise_sigma_estimate"] = sigma;
    j["noise_sigma_estimate_rel"] = s.mean_edge > 0 ? sigma / s.mean_edge : 0.0;
    nlohmann::json attrs = nlohmann::json::array();
    for (const auto& a : l.data.vertex_attributes) attrs.push_back(a.name);
    j["vertex_attributes"] = attrs;
    // The counts above are of the triangles psm works on; the file's own faces where it has
    // quads or polygons (written back as such).
    j["polygons"] = l.data.polygons.size();
    j["file_faces"] = l.data.polygons.faces(l.mesh.num_faces());
    // Interior edges whose two faces are wound the same way (smooth and noise rewind them).
    j["misoriented_edges"] = misoriented_edges(view(l.mesh));
    // Boundary vertices at exactly another's position (seams; psm smooth --weld joins them).
    Index copies = 0;
    seam_representatives(view(l.mesh), &copies);
    j["seam_copies"] = copies;
    // Vertices no face uses with a non-finite coordinate (a scanner's empty grid points): among
    // isolated_vertices, kept as read.
    j["nonfinite_vertices"] = l.data.nonfinite_vertices.size();
    // edges and mean_edge (the relative parameters' unit) count the diagonals of those
    // triangles too; the file's own edges do not.
    if (l.data.polygons.empty()) {
      j["file_edges"] = s.edges, j["file_mean_edge"] = s.mean_edge;
    } else {
      const auto [count, mean] = file_edges(view(l.mesh), l.data.polygons);
      j["file_edges"] = count, j["file_mean_edge"] = mean;
    }
    if (o->json) {
      std::cout << json_text(j) << "\n";
      return;
    }
    std::cout << o->input << "\n";
    for (auto it = j.begin(); it != j.end(); ++it)
      if (it.key() != "file")
        std::cout << "  " << it.key() << ": " << json_text(it.value()) << "\n";
  });
}

}  // namespace psm::cli
