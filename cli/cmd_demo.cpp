// psm demo: the main job on a built-in input. A generated box (sharp edges and corners) gets
// Gaussian noise of 0.3 mean edge lengths along its normals; PSM as the paper defines it (its
// defaults), PSM's variant robust (the default of `psm smooth`: automatic stop and normal
// filtering) and the uniform Laplacian smooth it; the errors against the clean box are printed.
#include "cli/common.hpp"
#include "engine/laplacian.hpp"
#include "engine/noise.hpp"
#include "engine/psm.hpp"
#include "engine/shapes.hpp"

#include <cstdio>
#include <iostream>
#include <memory>

namespace psm::cli {

void add_demo(CLI::App& app) {
  struct Opts {
    std::string output;
    int resolution = 32;
    bool json = false;
  };
  auto o = std::make_shared<Opts>();
  CLI::App* sub = app.add_subcommand("demo", "Smooth a built-in noisy box and report the errors");
  sub->add_option("-o,--output", o->output, "Write the PSM result here");
  sub->add_option("--resolution", o->resolution, "Grid cells per box side")
      ->check(CLI::Range(2, 2000))
      ->capture_default_str();
  sub->add_flag("--json", o->json, "Print one JSON object on stdout");
  sub->callback([o] {
    if (!o->output.empty()) io::check_writable(o->output);  // before the work
    const Mesh clean = shapes::mesh(shapes::cube(o->resolution));
    const Index n = clean.num_vertices();
    std::vector<Real> nx(n), ny(n), nz(n);
    NoiseParams np;
    np.level = 0.3;
    add_noise(view(clean), np, nx, ny, nz);
    Mesh noisy = clean;
    set_positions(noisy, nx, ny, nz);

    const Evaluator eval(view(clean));
    nlohmann::json j = {{"shape", "box"}, {"vertices", n}, {"faces", clean.num_faces()},
                        {"noise_level", np.level}};
    auto record = [&](const char* name, Span<const Real> x, Span<const Real> y,
                      Span<const Real> z, double seconds, int iterations) {
      Mesh m = clean;
      set_positions(m, x, y, z);
      nlohmann::json r = report_json(eval.evaluate(view(m)));
      r["seconds"] = seconds;
      r["iterations"] = iterations;
      j[name] = r;
    };
    record("noisy", nx, ny, nz, 0.0, 0);

    std::vector<Real> px(n), py(n), pz(n);
    const SmoothStats ps = smooth(view(noisy), SmoothParams{}, px, py, pz);
    record("psm", px, py, pz, ps.seconds, ps.iterations_run);
    SmoothParams rp;
    rp.variant = Variant::robust;
    rp.iterations = kDefaultRobustMaxIterations;
    std::vector<Real> rx(n), ry(n), rz(n);
    const SmoothStats rs = smooth(view(noisy), rp, rx, ry, rz);
    record("robust", rx, ry, rz, rs.seconds, rs.iterations_run);
    j["robust"]["normal_iterations"] = rs.normal_iterations;
    std::vector<Real> lx(n), ly(n), lz(n);
    const BaselineStats ls = laplacian_smooth(view(noisy), LaplacianParams{}, lx, ly, lz);
    record("laplacian", lx, ly, lz, ls.seconds, ls.iterations_run);

    if (!o->output.empty()) io::write_mesh(o->output, px, py, pz, clean.triangles);
    if (o->json) {
      std::cout << json_text(j) << "\n";
      return;
    }
    std::printf("demo: box of %u vertices, %u faces; Gaussian noise of %.1f mean edges along "
                "the normals\n",
                n, clean.num_faces(), np.level);
    std::printf("  %-10s %6s %18s %12s %10s\n", "mesh", "iters", "normal error (deg)", "Ev / edge",
                "seconds");
    for (const char* name : {"noisy", "psm", "robust", "laplacian"}) {
      const auto& r = j[name];
      std::printf("  %-10s %6d %18.2f %12.4f %10.4f\n", name, r["iterations"].get<int>(),
                  r["normal_error_deg"].get<double>(), r["ev_rel"].get<double>(),
                  r["seconds"].get<double>());
    }
    std::printf("  (psm: the paper's method; robust: the default of psm smooth, %d iterations "
                "then %d normal iterations)\n",
                rs.iterations_run, rs.normal_iterations);
    if (!o->output.empty()) std::printf("  wrote the PSM result to %s\n", o->output.c_str());
  });
}

}  // namespace psm::cli
