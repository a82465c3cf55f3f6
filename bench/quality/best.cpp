#include "bench/quality/best.hpp"

#include "io/mesh_io.hpp"

#include <cctype>
#include <filesystem>
#include <optional>
#include <stdexcept>

namespace psm::quality {

std::vector<Pick> pick_best(const std::vector<Variant>& variants,
                            const std::vector<Curve>& curves) {
  if (variants.size() != curves.size())
    throw std::invalid_argument("pick_best: " + std::to_string(curves.size()) + " curves for " +
                                std::to_string(variants.size()) + " variants");
  std::vector<Pick> picks;
  if (curves.empty()) return picks;
  const auto at = [&](std::size_t i, const std::string& role, int k) {
    return Pick{role, k ? &variants[i] : nullptr, k, curves[i].ev_rel[k],
                curves[i].normal_error_deg[k]};
  };
  picks.push_back(at(0, "noisy", 0));
  for (std::size_t i = 0; i < variants.size(); ++i)
    if (variants[i].method == "psm" && variants[i].name == "default") {
      const int n = int(curves[i].normal_error_deg.size()) - 1;
      const int d = variants[i].default_iterations;
      if (n >= 1) picks.push_back(at(i, "psm", d < 1 || d > n ? n : d));
      break;
    }
  std::optional<Pick> other;
  for (std::size_t i = 0; i < variants.size(); ++i) {
    if (variants[i].method == "psm") continue;
    const std::vector<double>& e = curves[i].normal_error_deg;
    for (int k = 1; k < int(e.size()); ++k)  // strict: the earliest on ties, the first variant
      if (!other || e[k] < other->normal_error_deg) other = at(i, "other", k);
  }
  if (other) picks.push_back(*other);
  return picks;
}

std::string file_token(const std::string& s) {
  std::string t;
  for (const unsigned char c : s)
    t += std::isalnum(c) || c == '.' || c == '=' || c == '-' ? char(c) : '_';
  return t;
}

Saved save_pick(const Pick& pick, const Evaluator& clean, const MeshView& noisy,
                const std::string& dir, const std::string& stem) {
  Saved s{pick, {}, 0, 0};
  std::string name = stem + (pick.variant ? "" : "_" + pick.role);
  const std::size_t nv = noisy.num_vertices();
  std::vector<Real> x(noisy.x.begin(), noisy.x.end()), y(noisy.y.begin(), noisy.y.end()),
      z(noisy.z.begin(), noisy.z.end());
  if (pick.variant) {
    name += "_" + pick.variant->method + "-" + file_token(pick.variant->name) + "_" +
            std::to_string(pick.iteration);
    x.assign(nv, 0), y.assign(nv, 0), z.assign(nv, 0);
    pick.variant->direct(noisy, pick.iteration, x, y, z);
  }
  std::filesystem::create_directories(dir);
  s.file = (std::filesystem::path(dir) / (name + ".ply")).string();
  io::write_mesh(s.file, x, y, z, noisy.triangles);
  const Mesh back = load_mesh(s.file);
  const QualityReport r = clean.evaluate(
      view(back), EvalOptions{.two_sided_hausdorff = false,
                              .hausdorff_sampling = HausdorffSampling::vertices});
  s.file_ev_rel = r.ev_rel, s.file_normal_deg = r.normal_error_deg;
  return s;
}

}  // namespace psm::quality
