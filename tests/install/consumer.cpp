// Links psm::engine, psm::io and psm::render from an installed tree: builds a tetrahedron,
// checks its stats, encodes a tiny PNG, and writes scan.ply (a bumpy UV sphere) for the README's
// example to smooth.
#include <psm/engine/mesh.hpp>
#include <psm/io/mesh_io.hpp>
#include <psm/render/png.hpp>

#include <cmath>
#include <cstdio>
#include <vector>

int main() {
  psm::Mesh m = psm::build_mesh({0, 1, 0, 0}, {0, 0, 1, 0}, {0, 0, 0, 1},
                                {0, 2, 1, 0, 1, 3, 0, 3, 2, 1, 2, 3});
  const psm::MeshStats s = psm::mesh_stats(psm::view(m));
  std::printf("consumer: %u vertices, %u faces, %u edges, %s\n", s.vertices, s.faces, s.edges,
              psm::io::format_from_path("x.ply") == psm::io::Format::ply_binary ? "ply" : "?");
  const auto png = psm::render::encode_png(psm::render::Image(4, 3));
  if (png.size() < 8 || png[1] != 'P' || png[2] != 'N' || png[3] != 'G') return 1;
  if (!(s.vertices == 4 && s.faces == 4 && s.edges == 6 && s.boundary_edges == 0)) return 1;

  // Rings of a sphere between two poles, the radius bumped by a fixed pattern.
  const int rings = 24, seg = 48;
  std::vector<psm::Real> x{0}, y{0}, z{1};
  for (int r = 1; r < rings; ++r)
    for (int k = 0; k < seg; ++k) {
      const double t = M_PI * r / rings, p = 2 * M_PI * k / seg;
      const double rad = 1 + 0.01 * std::sin(37.0 * r + 11.0 * k);
      x.push_back(psm::Real(rad * std::sin(t) * std::cos(p)));
      y.push_back(psm::Real(rad * std::sin(t) * std::sin(p)));
      z.push_back(psm::Real(rad * std::cos(t)));
    }
  x.push_back(0), y.push_back(0), z.push_back(-1);
  const psm::Index south = psm::Index(x.size() - 1);
  auto at = [&](int r, int k) { return psm::Index(1 + (r - 1) * seg + (k % seg)); };
  std::vector<psm::Index> tri;
  for (int k = 0; k < seg; ++k) {
    tri.insert(tri.end(), {0, at(1, k), at(1, k + 1)});
    for (int r = 1; r + 1 < rings; ++r)
      tri.insert(tri.end(), {at(r, k), at(r + 1, k), at(r + 1, k + 1), at(r, k), at(r + 1, k + 1),
                             at(r, k + 1)});
    tri.insert(tri.end(), {at(rings - 1, k), south, at(rings - 1, k + 1)});
  }
  psm::build_mesh(x, y, z, tri);  // throws if the sphere were not a valid mesh
  psm::io::write_mesh("scan.ply", x, y, z, tri);
  return 0;
}
