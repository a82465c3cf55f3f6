// Links psm::engine and psm::io from an installed tree: builds a tetrahedron and checks its stats.
#include <psm/engine/mesh.hpp>
#include <psm/io/mesh_io.hpp>

#include <cstdio>

int main() {
  psm::Mesh m = psm::build_mesh({0, 1, 0, 0}, {0, 0, 1, 0}, {0, 0, 0, 1},
                                {0, 2, 1, 0, 1, 3, 0, 3, 2, 1, 2, 3});
  const psm::MeshStats s = psm::mesh_stats(psm::view(m));
  std::printf("consumer: %u vertices, %u faces, %u edges, %s\n", s.vertices, s.faces, s.edges,
              psm::io::format_from_path("x.ply") == psm::io::Format::ply_binary ? "ply" : "?");
  return (s.vertices == 4 && s.faces == 4 && s.edges == 6 && s.boundary_edges == 0) ? 0 : 1;
}
