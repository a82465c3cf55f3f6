#include "bench/quality/experiment.hpp"

#include "engine/noise.hpp"
#include "io/mesh_io.hpp"

#include <chrono>
#include <stdexcept>

namespace psm::quality {

Mesh load_mesh(const std::string& path) {
  const io::MeshData d = io::read_mesh(path);
  return build_mesh(Span<const Real>(d.x), Span<const Real>(d.y), Span<const Real>(d.z),
                    Span<const Index>(d.triangles));
}

Noisy make_noisy(const MeshView& clean, double level, std::uint64_t seed) {
  Noisy n;
  n.x.resize(clean.num_vertices()), n.y.resize(n.x.size()), n.z.resize(n.x.size());
  NoiseParams p;
  p.level = level, p.direction = NoiseDirection::normal, p.seed = seed;
  add_noise(clean, p, n.x, n.y, n.z);
  return n;
}

Curve run_curve(const Variant& v, const Evaluator& clean, const MeshView& noisy, int n) {
  using clock = std::chrono::steady_clock;
  // Ev and the normal error only: no Hausdorff, so no surface samples either.
  const EvalOptions opts{.two_sided_hausdorff = false,
                         .hausdorff_sampling = HausdorffSampling::vertices};
  Curve c;
  c.ev_rel.assign(std::size_t(n) + 1, -1);
  c.normal_error_deg.assign(c.ev_rel.size(), -1);
  double eval = 0;
  const auto record = [&](int k, const MeshView& m) {
    if (k < 0 || k > n || c.ev_rel[k] >= 0)
      throw std::runtime_error(v.method + "/" + v.name + ": iteration " + std::to_string(k) +
                               " out of range or repeated");
    const auto t = clock::now();
    const QualityReport r = clean.evaluate(m, opts);
    eval += std::chrono::duration<double>(clock::now() - t).count();
    c.ev_rel[k] = r.ev_rel, c.normal_error_deg[k] = r.normal_error_deg;
  };
  record(0, noisy);
  c.eval_seconds = eval;
  eval = 0;
  const auto t0 = clock::now();
  v.run(noisy, n,
        [&](int k, const Positions& p) { record(k, with_positions(noisy, p.x, p.y, p.z)); });
  const double total = std::chrono::duration<double>(clock::now() - t0).count();
  for (int k = 0; k <= n; ++k)
    if (c.ev_rel[k] < 0)
      throw std::runtime_error(v.method + "/" + v.name + ": iteration " + std::to_string(k) +
                               " missing");
  c.eval_seconds += eval;
  c.smooth_seconds = total - eval;  // run() time minus the evaluations it called back
  return c;
}

}  // namespace psm::quality
