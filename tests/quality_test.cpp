// The quality experiment (bench/quality, docs/QUALITY.md) in small: its per-iteration runners
// reproduce the engine's direct calls bitwise, and on the fandisk at 0.3 e of normal noise PSM with
// its defaults beats the uniform Laplacian on both metrics, each at its best iteration; the meshes
// psm_quality --save-best writes for the renders are the curve points it picked. The full
// experiment and the calibration sweep are bench/quality/run.sh, not part of ctest.
#include "bench/quality/best.hpp"
#include "bench/quality/experiment.hpp"
#include "bench/quality/methods.hpp"

#include "shapes.hpp"
#include "test_support.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstring>
#include <filesystem>
#include <map>
#include <vector>

namespace {

namespace q = psm::quality;
namespace shapes = psm::shapes;
using psm::Real;

bool same(psm::Span<const Real> a, const std::vector<Real>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), b.size() * sizeof(Real)) == 0;
}

// Every entry of the method table, walked iteration by iteration, gives at each iteration k
// exactly what one call of the method for k iterations gives (closed and open meshes).
TEST(QualityRunners, MatchDirectCalls) {
  shapes::Soup open = shapes::plane(12, 0.3);
  shapes::jitter(open, 0.02, 3);
  const psm::Mesh meshes[] = {shapes::mesh(shapes::cube(6)), shapes::mesh(std::move(open))};
  std::vector<q::Variant> table = q::main_table();
  table.push_back(q::sweep_table().back());  // kernel paper
  const int n = 4;
  for (const psm::Mesh& clean : meshes) {
    const q::Noisy noisy = q::make_noisy(psm::view(clean), 0.3, 7);
    const psm::MeshView nv = noisy.view(psm::view(clean));
    for (const q::Variant& v : table) {
      std::vector<int> seen;
      v.run(nv, n, [&](int k, const q::Positions& p) {
        seen.push_back(k);
        std::vector<Real> x(nv.num_vertices()), y(x.size()), z(x.size());
        v.direct(nv, k, x, y, z);
        EXPECT_TRUE(same(p.x, x) && same(p.y, y) && same(p.z, z))
            << v.method << "/" << v.name << " iteration " << k;
      });
      std::sort(seen.begin(), seen.end());
      EXPECT_EQ(seen, (std::vector<int>{1, 2, 3, 4})) << v.method << "/" << v.name;
    }
  }
}

// Fandisk, 0.3 e normal noise, 12 iterations: PSM (defaults) reaches a lower best Ev and a lower
// best normal error than the uniform Laplacian at its own best iterations.
TEST(QualityFandisk, PsmBeatsLaplacian) {
  PSM_REQUIRE_DATA();
  const psm::Mesh clean = q::load_mesh((psm::test::data_dir() / "fandisk.ply").string());
  const psm::MeshView cv = psm::view(clean);
  const psm::Evaluator evaluator(cv);
  const q::Noisy noisy = q::make_noisy(cv, 0.3, 1);
  std::map<std::string, q::Curve> curves;
  for (const q::Variant& v : q::main_table())
    if (v.method == "psm" || v.method == "laplacian")
      curves[v.method] = q::run_curve(v, evaluator, noisy.view(cv), 12);
  ASSERT_EQ(curves.size(), 2u);
  const auto best = [](const std::vector<double>& e) {
    return *std::min_element(e.begin(), e.end());
  };
  const q::Curve &p = curves["psm"], &l = curves["laplacian"];
  std::printf("[ fandisk 0.3 ] input Ev %.4f e, %.2f deg; best PSM %.4f e, %.2f deg; "
              "best Laplacian %.4f e, %.2f deg\n",
              p.ev_rel[0], p.normal_error_deg[0], best(p.ev_rel), best(p.normal_error_deg),
              best(l.ev_rel), best(l.normal_error_deg));
  EXPECT_GT(p.normal_error_deg[0], 25);  // the noise is there
  EXPECT_LT(best(p.ev_rel), best(l.ev_rel));
  EXPECT_LT(best(p.normal_error_deg), best(l.normal_error_deg));
}

// psm_quality --save-best: the picks are the noisy input, PSM default at its default n and the
// non-PSM curve point with the lowest normal error; each saved PLY reads back with the errors
// the curve recorded (to float rounding: the files store float positions).
TEST(QualityBest, PicksAndSavedMeshesMatchTheCurves) {
  shapes::Soup soup = shapes::plane(10, 0.3);
  const psm::Mesh clean = shapes::mesh(std::move(soup));
  const psm::MeshView cv = psm::view(clean);
  const psm::Evaluator evaluator(cv);
  const q::Noisy noisy = q::make_noisy(cv, 0.3, 1);
  const psm::MeshView nv = noisy.view(cv);
  const int n = 10;
  std::vector<q::Variant> table = q::main_table();
  std::vector<q::Curve> curves;
  for (const q::Variant& v : table) curves.push_back(q::run_curve(v, evaluator, nv, n));
  const std::vector<q::Pick> picks = q::pick_best(table, curves);
  ASSERT_EQ(picks.size(), 3u);
  EXPECT_EQ(picks[0].role, "noisy");
  EXPECT_EQ(picks[0].variant, nullptr);
  EXPECT_EQ(picks[0].normal_error_deg, curves[0].normal_error_deg[0]);
  ASSERT_EQ(picks[1].role, "psm");
  EXPECT_EQ(picks[1].variant->method, "psm");
  EXPECT_EQ(picks[1].variant->name, "default");
  EXPECT_EQ(picks[1].iteration, std::min(n, picks[1].variant->default_iterations));
  ASSERT_EQ(picks[2].role, "other");
  EXPECT_NE(picks[2].variant->method, "psm");
  for (std::size_t i = 0; i < table.size(); ++i) {
    if (table[i].method == "psm") continue;
    for (int k = 1; k <= n; ++k)
      EXPECT_LE(picks[2].normal_error_deg, curves[i].normal_error_deg[k])
          << table[i].method << "/" << table[i].name << " iteration " << k;
  }
  const std::string dir = psm::test::scratch_dir("quality_best").string();
  for (const q::Pick& p : picks) {
    const q::Saved s = q::save_pick(p, evaluator, nv, dir, "plane_0.3");
    EXPECT_TRUE(std::filesystem::exists(s.file)) << s.file;
    EXPECT_EQ(q::load_mesh(s.file).num_faces(), clean.num_faces());
    EXPECT_NEAR(s.file_ev_rel, p.ev_rel, 1e-4 * p.ev_rel + 1e-9) << p.role;
    EXPECT_NEAR(s.file_normal_deg, p.normal_error_deg, 1e-3 * p.normal_error_deg + 1e-6)
        << p.role;
  }
  EXPECT_TRUE(std::filesystem::exists(std::filesystem::path(dir) / "plane_0.3_noisy.ply"));
  EXPECT_TRUE(std::filesystem::exists(
      std::filesystem::path(dir) /
      ("plane_0.3_psm-default_" + std::to_string(picks[1].iteration) + ".ply")));
}

}  // namespace
