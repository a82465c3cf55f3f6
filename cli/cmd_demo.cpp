// psm demo: the main job on a built-in input. Generates a shape with sharp features, adds noise,
// and reports it (the smoother is wired in by the engine issue).
#include "cli/common.hpp"
#include "engine/shapes.hpp"

#include <iostream>
#include <memory>

namespace psm::cli {

void add_demo(CLI::App& app) {
  struct Opts {
    std::string output;
  };
  auto o = std::make_shared<Opts>();
  CLI::App* sub = app.add_subcommand("demo", "Smooth a built-in noisy shape and report the errors");
  sub->add_option("-o,--output", o->output, "Also write the noisy mesh here");
  sub->callback([o] {
    shapes::Soup soup = shapes::cube(24);
    shapes::jitter(soup, 0.3 / 24, 42);
    const Mesh m = shapes::mesh(soup);
    const MeshStats s = mesh_stats(view(m));
    std::cout << "demo: noisy cube, " << s.vertices << " vertices, " << s.faces
              << " faces, mean edge " << s.mean_edge << "\n";
    if (!o->output.empty()) io::write_mesh(o->output, m.x, m.y, m.z, m.triangles);
  });
}

}  // namespace psm::cli
