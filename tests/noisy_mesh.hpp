#pragma once
// A clean mesh and a noisy copy of its positions (SPEC 3 noise along the normals), shared by the
// tests that compare a smoother's result with the clean mesh.

#include "data_dir.hpp"
#include "engine/mesh.hpp"
#include "engine/noise.hpp"
#include "io/mesh_io.hpp"
#include "shapes.hpp"

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

namespace psm::test {

struct Noisy {
  psm::Mesh clean;
  std::vector<psm::Real> x, y, z;
  double sigma = 0;  // absolute
  psm::MeshView view() const {
    psm::MeshView v = psm::view(clean);
    v.x = x, v.y = y, v.z = z;
    return v;
  }
};

/// Gaussian noise of `level` mean edge lengths along the normals of `clean`, seeded.
inline Noisy noisy(psm::Mesh clean, double level, std::uint64_t seed = 1) {
  Noisy n;
  n.clean = std::move(clean);
  const std::size_t nv = n.clean.num_vertices();
  n.x.resize(nv), n.y.resize(nv), n.z.resize(nv);
  psm::NoiseParams p;
  p.level = level, p.seed = seed;
  n.sigma = psm::add_noise(psm::view(n.clean), p, n.x, n.y, n.z).sigma;
  return n;
}
inline Noisy noisy(psm::shapes::Soup s, double level, std::uint64_t seed = 1) {
  return noisy(psm::shapes::mesh(std::move(s)), level, seed);
}

/// The same for a mesh of the data folder (`name`.ply; the caller checks PSM_REQUIRE_DATA first).
inline Noisy noisy_data_mesh(const std::string& name, double level, std::uint64_t seed = 1) {
  const psm::io::MeshData d = psm::io::read_mesh((data_dir() / (name + ".ply")).string());
  return noisy(psm::build_mesh(d.x, d.y, d.z, d.triangles), level, seed);
}

}  // namespace psm::test
