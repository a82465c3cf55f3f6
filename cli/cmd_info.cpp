// psm info INPUT [--json]: counts and topology of a mesh file.
#include "cli/common.hpp"
#include "engine/noise_level.hpp"

#include <iostream>
#include <memory>

namespace psm::cli {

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
