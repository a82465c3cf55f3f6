// psm_quality: the quality experiment (the paper's Figure 6 on every mesh, docs/QUALITY.md).
// For each mesh, noise level and variant of the method table (methods.cpp), adds seeded Gaussian
// noise along the normals, runs the variant for iterations 1..n and writes Ev/e and the mean
// normal error after every iteration. Outputs, in --out:
//   <table>.csv          mesh,level,method,variant,iteration,ev_rel,normal_error_deg
//   <table>_methods.csv  method,variant,default_iterations,axis,description
//   <table>_timing.csv   mesh,level,method,variant,smooth_seconds,eval_seconds
//   <table>_meshes.csv   mesh,vertices,faces,mean_edge,boundary_edges
//   <table>_best.csv     with --save-best: mesh,level,role,method,variant,iteration,ev_rel,
//                        normal_error_deg,file_ev_rel,file_normal_error_deg,file; the meshes that
//                        render.py shows (best.hpp), written to meshes/ (file: relative to --out;
//                        the reference row names the clean mesh), file_*: re-measured from the file
// <table> is "main" (the comparison), "sweep" (PSM's calibration grid) or "robust" (the grid of
// Variant::robust's parameters).
#include "bench/quality/best.hpp"
#include "bench/quality/experiment.hpp"
#include "bench/quality/methods.hpp"

#include <CLI/CLI.hpp>
#include <tbb/global_control.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <string>
#include <vector>

namespace {

namespace q = psm::quality;

std::string csv_field(const std::string& s) {
  if (s.find_first_of(",\"") == std::string::npos) return s;
  std::string r = "\"";
  for (char c : s) r += c == '"' ? std::string("\"\"") : std::string(1, c);
  return r + "\"";
}

std::string num(double v, const char* f = "%.6g") {
  char b[64];
  std::snprintf(b, sizeof b, f, v);
  return b;
}

template <class T>
bool selected(const std::vector<T>& chosen, const T& v) {
  return chosen.empty() || std::find(chosen.begin(), chosen.end(), v) != chosen.end();
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"psm quality experiment: error curves of PSM and the baselines (paper Fig. 6)"};
  const char* env = std::getenv("PSM_DATA_DIR");
  std::string data = env ? env : PSM_TEST_DATA_DIR;
  std::vector<std::string> meshes{"fandisk", "block",     "octa_flower", "casting", "trim_star",
                                  "bunny",   "bunny_small", "igea",      "venus"};
  std::vector<double> levels{0.1, 0.3, 0.5};
  std::vector<std::string> methods, variants;
  std::string table = "main", out = "quality-results";
  int iterations = 40, threads = 2;
  std::uint64_t seed = 1;
  app.add_option("--data", data, "Folder of the meshes (<name>.ply)")->capture_default_str();
  app.add_option("--meshes", meshes, "Mesh names")->delimiter(',')->capture_default_str();
  app.add_option("--levels", levels, "Noise levels, in mean edge lengths")
      ->delimiter(',')->capture_default_str();
  app.add_option("--methods", methods, "Methods to run (default: all of the table)")
      ->delimiter(',');
  app.add_option("--variants", variants, "Variant names to run (default: all)")->delimiter(',');
  app.add_option("--table", table,
                 "main (the comparison), sweep (PSM calibration grid) or robust (robust grid)")
      ->check(CLI::IsMember({"main", "sweep", "robust"}))->capture_default_str();
  app.add_option("--iterations", iterations, "Iterations per curve")
      ->check(CLI::Range(1, 1000))->capture_default_str();
  app.add_option("--out", out, "Output folder")->capture_default_str();
  app.add_option("--threads", threads, "Worker threads")->check(CLI::Range(1, 256))
      ->capture_default_str();
  app.add_option("--seed", seed, "Noise seed")->capture_default_str();
  bool save_best = false;
  app.add_flag("--save-best", save_best,
               "Also write, per mesh and level, the noisy input, PSM default at its default n and "
               "the best other method by normal error as PLY in <out>/meshes (<table>_best.csv)");
  CLI11_PARSE(app, argc, argv);

  try {
    tbb::global_control tc(tbb::global_control::max_allowed_parallelism, std::size_t(threads));
    std::vector<q::Variant> all = table == "main"    ? q::main_table()
                                  : table == "sweep" ? q::sweep_table()
                                                     : q::robust_sweep_table();
    std::vector<q::Variant> chosen;
    for (auto& v : all)
      if (selected(methods, v.method) && selected(variants, v.name)) chosen.push_back(v);
    if (chosen.empty()) throw std::runtime_error("no variant matches --methods / --variants");

    std::filesystem::create_directories(out);
    const auto open = [&](const std::string& suffix, const std::string& header) {
      auto f = std::make_unique<std::ofstream>(std::filesystem::path(out) / (table + suffix));
      if (!*f) throw std::runtime_error("cannot write in " + out);
      *f << header << "\n";
      return f;
    };
    auto curves = open(".csv", "mesh,level,method,variant,iteration,ev_rel,normal_error_deg");
    auto timing = open("_timing.csv", "mesh,level,method,variant,smooth_seconds,eval_seconds");
    auto mesh_info = open("_meshes.csv", "mesh,vertices,faces,mean_edge,boundary_edges");
    {
      auto info = open("_methods.csv", "method,variant,default_iterations,axis,description");
      for (const auto& v : chosen)
        *info << v.method << "," << csv_field(v.name) << "," << v.default_iterations << ","
              << csv_field(v.axis) << "," << csv_field(v.description) << "\n";
    }

    std::unique_ptr<std::ofstream> best_csv;
    if (save_best)
      best_csv = open("_best.csv", "mesh,level,role,method,variant,iteration,ev_rel,"
                                   "normal_error_deg,file_ev_rel,file_normal_error_deg,file");

    const auto t_start = std::chrono::steady_clock::now();
    for (const std::string& name : meshes) {
      const psm::Mesh clean =
          q::load_mesh((std::filesystem::path(data) / (name + ".ply")).string());
      const psm::MeshView cv = psm::view(clean);
      const psm::MeshStats st = psm::mesh_stats(cv);
      *mesh_info << name << "," << st.vertices << "," << st.faces << "," << num(st.mean_edge)
                 << "," << st.boundary_edges << "\n";
      const psm::Evaluator evaluator(cv);  // one kd-tree per clean mesh
      for (const double level : levels) {
        const q::Noisy noisy = q::make_noisy(cv, level, seed);
        std::vector<q::Curve> level_curves;
        for (const q::Variant& v : chosen) {
          const q::Curve& c =
              level_curves.emplace_back(q::run_curve(v, evaluator, noisy.view(cv), iterations));
          const std::string key =
              name + "," + num(level) + "," + v.method + "," + csv_field(v.name) + ",";
          for (int k = 0; k <= iterations; ++k)
            *curves << key << k << "," << num(c.ev_rel[k]) << "," << num(c.normal_error_deg[k])
                    << "\n";
          *timing << key << num(c.smooth_seconds, "%.4f") << "," << num(c.eval_seconds, "%.4f")
                  << "\n";
          curves->flush(), timing->flush();
          const auto best = [](const std::vector<double>& e) {
            return int(std::min_element(e.begin(), e.end()) - e.begin());
          };
          const int be = best(c.ev_rel), bn = best(c.normal_error_deg);
          std::fprintf(stderr,
                       "%-11s %.2f %-9s %-28s Ev/e %.4f (it %2d)  normal %6.2f deg (it %2d)  "
                       "%.2f s + eval %.2f s\n",
                       name.c_str(), level, v.method.c_str(), v.name.c_str(), c.ev_rel[be], be,
                       c.normal_error_deg[bn], bn, c.smooth_seconds, c.eval_seconds);
        }
        if (best_csv) {
          const std::string stem = name + "_" + num(level);
          for (const q::Pick& p : q::pick_best(chosen, level_curves)) {
            const q::Saved s = q::save_pick(p, evaluator, noisy.view(cv),
                                            (std::filesystem::path(out) / "meshes").string(), stem);
            *best_csv << name << "," << num(level) << "," << p.role << ","
                      << (p.variant ? p.variant->method : "") << ","
                      << (p.variant ? csv_field(p.variant->name) : "") << "," << p.iteration
                      << "," << num(p.ev_rel) << "," << num(p.normal_error_deg) << ","
                      << num(s.file_ev_rel) << "," << num(s.file_normal_deg) << ","
                      << csv_field(std::filesystem::relative(s.file, out).string()) << "\n";
          }
          *best_csv << name << "," << num(level) << ",reference,,,0,0,0,0,0,"
                    << csv_field(std::filesystem::absolute(std::filesystem::path(data) /
                                                           (name + ".ply")).lexically_normal()
                                     .string())
                    << "\n";
          best_csv->flush();
        }
      }
    }
    const double secs =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
    std::fprintf(stderr, "psm_quality: %s table, %zu meshes, %.0f s; results in %s\n",
                 table.c_str(), meshes.size(), secs, out.c_str());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "psm_quality: error: %s\n", e.what());
    return 1;
  }
  return 0;
}
