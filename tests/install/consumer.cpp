// Links psm::engine, psm::io and psm::render from an installed tree: builds a tetrahedron,
// checks its stats, and encodes a tiny PNG.
#include <psm/engine/mesh.hpp>
#include <psm/io/mesh_io.hpp>
#include <psm/render/png.hpp>

#include <cstdio>

int main() {
  psm::Mesh m = psm::build_mesh({0, 1, 0, 0}, {0, 0, 1, 0}, {0, 0, 0, 1},
                                {0, 2, 1, 0, 1, 3, 0, 3, 2, 1, 2, 3});
  const psm::MeshStats s = psm::mesh_stats(psm::view(m));
  std::printf("consumer: %u vertices, %u faces, %u edges, %s\n", s.vertices, s.faces, s.edges,
              psm::io::format_from_path("x.ply") == psm::io::Format::ply_binary ? "ply" : "?");
  const auto png = psm::render::encode_png(psm::render::Image(4, 3));
  if (png.size() < 8 || png[1] != 'P' || png[2] != 'N' || png[3] != 'G') return 1;
  return (s.vertices == 4 && s.faces == 4 && s.edges == 6 && s.boundary_edges == 0) ? 0 : 1;
}
