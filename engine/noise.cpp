// Gaussian vertex noise for the evaluation protocol (SPEC section 3).
//
// Based on: splitmix64 (Steele, Lea and Flood, "Fast splittable pseudorandom number generators",
// OOPSLA 2014) used as a counter-based generator: the k-th 64-bit word of vertex i is the
// splitmix64 output at position 4 i + k of a stream whose start is itself a hash of the seed, so
// every vertex draws its numbers independently of every other (Salmon et al., "Parallel random
// numbers: as easy as 1, 2, 3", SC 2011, make the case for counter-based generators in parallel
// code). Gaussians from Box and Muller (1958); a uniform direction on the sphere from a uniform z
// in [-1, 1] and a uniform azimuth (Archimedes' hat-box theorem).
#include "engine/noise.hpp"

#include "engine/detail/random.hpp"
#include "engine/detail/vertex_normal.hpp"
#include "engine/smoother.hpp"  // detail::num

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <functional>
#include <limits>
#include <numbers>
#include <string>
#include <vector>

namespace psm {
namespace {

using detail::gaussian_pair;
using detail::half_open_unit;
using detail::vertex_normal;
using detail::VertexRandom;

constexpr std::size_t kGrain = 4096;

bool overlaps(Span<const Real> a, Span<Real> b) {
  if (a.empty() || b.empty()) return false;
  const std::less<const Real*> lt;
  return lt(a.data(), b.data() + b.size()) && lt(b.data(), a.data() + a.size());
}

// Returns the largest |coordinate| of the mesh.
double validate(const MeshView& m, const NoiseParams& p, Span<Real> ox, Span<Real> oy,
                Span<Real> oz) {
  const std::size_t n = m.x.size();
  if (m.y.size() != n || m.z.size() != n || m.vf_offsets.size() != n + 1 ||
      m.vertex_flags.size() != n)
    throw InvalidInput("add_noise: mesh view is inconsistent (x " + std::to_string(n) + ", y " +
                       std::to_string(m.y.size()) + ", z " + std::to_string(m.z.size()) +
                       ", vf_offsets " + std::to_string(m.vf_offsets.size()) + ", vertex_flags " +
                       std::to_string(m.vertex_flags.size()) + "); build it with build_mesh()");
  const Span<Real> outs[3] = {ox, oy, oz};
  const char* names[3] = {"out_x", "out_y", "out_z"};
  for (int d = 0; d < 3; ++d) {
    if (outs[d].size() != n)
      throw InvalidInput(std::string("add_noise: ") + names[d] + " has " +
                         std::to_string(outs[d].size()) + " elements, mesh has " +
                         std::to_string(n) + " vertices");
    if (overlaps(m.x, outs[d]) || overlaps(m.y, outs[d]) || overlaps(m.z, outs[d]))
      throw InvalidInput(std::string("add_noise: ") + names[d] +
                         " overlaps the mesh positions; write to separate arrays");
  }
  // The view may not come from build_mesh: a non-finite position (even of an isolated vertex,
  // which is copied unchanged) must not reach the output.
  double max_abs = 0;
  for (std::size_t i = 0; i < n; ++i) {
    if (!std::isfinite(m.x[i]) || !std::isfinite(m.y[i]) || !std::isfinite(m.z[i]))
      throw InvalidInput("add_noise: vertex " + std::to_string(i) + " has a non-finite coordinate");
    max_abs = std::max({max_abs, std::abs(double(m.x[i])), std::abs(double(m.y[i])),
                        std::abs(double(m.z[i]))});
  }
  if (!(p.level >= 0) || !std::isfinite(p.level))
    throw InvalidInput("add_noise: level is " + detail::num(p.level) +
                       "; expected a finite value >= 0 (mean edge lengths)");
  if (!(p.sigma >= 0) || !std::isfinite(p.sigma))
    throw InvalidInput("add_noise: sigma is " + detail::num(p.sigma) +
                       "; expected a finite value >= 0 (model units; 0 means level * e)");
  switch (p.direction) {
    case NoiseDirection::normal:
    case NoiseDirection::random:
    case NoiseDirection::isotropic:
      break;
    default:
      throw InvalidInput("add_noise: direction " + std::to_string(int(p.direction)) +
                         " is not a NoiseDirection");
  }
  return max_abs;
}

// The noise kernel over a vertex range; returns the number of vertices left unchanged.
Index noise_range(const MeshView& m, NoiseDirection dir, double sigma, const VertexRandom& rng,
                  std::uint8_t keep, Index begin, Index end, Real* ox, Real* oy, Real* oz) {
  Index unchanged = 0;
  for (Index i = begin; i < end; ++i) {
    const double px = m.x[i], py = m.y[i], pz = m.z[i];
    double dx = 0, dy = 0, dz = 0;
    if (m.vertex_flags[i] & keep) {
      ++unchanged;
    } else {
      double g0, g1, g2, g3;
      gaussian_pair(rng.word(i, 0), rng.word(i, 1), g0, g1);
      switch (dir) {
        case NoiseDirection::normal: {
          double n[3];
          vertex_normal(m, i, n);
          const double len = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
          if (len > 0) {
            const double s = sigma * g0 / len;
            dx = s * n[0], dy = s * n[1], dz = s * n[2];
          } else {
            ++unchanged;
          }
          break;
        }
        case NoiseDirection::random: {
          const double cz = 2.0 * half_open_unit(rng.word(i, 2)) - 1.0;
          const double az = 2.0 * std::numbers::pi * half_open_unit(rng.word(i, 3));
          const double rxy = std::sqrt(std::max(0.0, 1.0 - cz * cz));
          const double s = sigma * g0;
          dx = s * rxy * std::cos(az), dy = s * rxy * std::sin(az), dz = s * cz;
          break;
        }
        case NoiseDirection::isotropic:
          gaussian_pair(rng.word(i, 2), rng.word(i, 3), g2, g3);
          dx = sigma * g0, dy = sigma * g1, dz = sigma * g2;
          break;
      }
    }
    ox[i] = Real(px + dx);
    oy[i] = Real(py + dy);
    oz[i] = Real(pz + dz);
  }
  return unchanged;
}

}  // namespace

NoiseStats add_noise(const MeshView& mesh, const NoiseParams& params, Span<Real> out_x,
                     Span<Real> out_y, Span<Real> out_z) {
  const double max_abs = validate(mesh, params, out_x, out_y, out_z);
  NoiseStats stats;
  stats.mean_edge = mean_edge_length(mesh);
  stats.sigma = params.sigma > 0 ? params.sigma : params.level * stats.mean_edge;
  if (!std::isfinite(stats.sigma))
    throw InvalidInput("add_noise: sigma = level * e = " + detail::num(params.level) + " * " +
                       detail::num(stats.mean_edge) + " is not finite");
  // Every sample is at most sqrt(-2 ln 2^-53) < 8.6 in magnitude (Box-Muller on 53-bit
  // uniforms), so no displacement passes 8.6 sigma in any coordinate: within half the float
  // range, every noisy coordinate is a finite float.
  if (max_abs + 8.6 * stats.sigma > 0.5 * double(std::numeric_limits<Real>::max()))
    throw InvalidInput("add_noise: sigma " + detail::num(stats.sigma) +
                       " could take coordinates (largest magnitude " + detail::num(max_abs) +
                       ") out of the float range");
  const Index n = mesh.num_vertices();
  const VertexRandom rng(params.seed);
  const std::uint8_t keep =
      std::uint8_t(kIsolated | (params.keep_boundary ? kFixedByBoundaryRule : 0));
  // Per-chunk counts summed in order: the count is exact anyway, this just avoids atomics.
  const Index chunks = Index((n + kGrain - 1) / kGrain);
  std::vector<Index> unchanged(chunks, 0);
  tbb::parallel_for(Index(0), chunks, [&](Index c) {
    const Index b = Index(c * kGrain), e = Index(std::min<std::size_t>(n, (c + 1) * kGrain));
    unchanged[c] = noise_range(mesh, params.direction, stats.sigma, rng, keep, b, e,
                               out_x.data(), out_y.data(), out_z.data());
  });
  for (Index u : unchanged) stats.unchanged += u;
  return stats;
}

}  // namespace psm
