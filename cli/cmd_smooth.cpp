// psm smooth INPUT -o OUTPUT: PSM (default) or one of the baselines, with the flags of SPEC 5.
#include "cli/common.hpp"
#include "engine/bilateral.hpp"
#include "engine/laplacian.hpp"
#include "engine/mcf.hpp"
#include "engine/nim.hpp"
#include "engine/normal_filter.hpp"
#include "engine/psm.hpp"
#include "engine/seams.hpp"

#include <tbb/global_control.h>
#include <tbb/info.h>
#include <unistd.h>

#include <cstdio>
#include <iostream>
#include <map>
#include <memory>
#include <optional>

namespace psm::cli {
namespace {

std::string fmt_num(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%g", v);
  return b;
}

struct Opts {
  std::string input, output, method = "psm";
  std::optional<int> iterations;
  std::optional<double> tau_rel, tau, lambda_rel, lambda;
  // psm smooth defaults to the robust variant: it beats the paper's method at its default n on
  // scans and most CAD parts (docs/QUALITY.md); --variant paper is the SGP 2008 method.
  std::string variant = "robust", kernel = "heat", conductance = "printed", boundary = "fixed";
  // psm variant robust
  std::optional<double> lambda_factor, back_step, stop_ratio, noise_sigma;
  std::string stop = "risk";
  std::optional<int> mollify, normal_filter_max;
  std::optional<double> normal_sigma_s;
  // baselines
  std::optional<double> step, mu, hc_alpha, hc_beta, sigma_c_rel, sigma_s_rel, sigma_f_rel,
      sigma_g_rel, dt_rel;
  int threads = 0;
  bool json = false, ascii = false, overwrite = false, quiet = false, weld = false;
};

// Progress on stderr: a self-overwriting line on a terminal, else a line every 5 seconds.
std::function<void(int, double)> progress_printer(int total, bool quiet) {
  if (quiet) return {};
  const bool tty = ::isatty(STDERR_FILENO) != 0;
  auto last = std::make_shared<double>(0.0);
  return [=](int k, double elapsed) {
    const double remaining = k > 0 ? elapsed / k * (total - k) : 0.0;
    if (tty) {
      std::fprintf(stderr, "\rpsm: iteration %d/%d, %.1f s elapsed, ~%.1f s remaining   %s", k,
                   total, elapsed, remaining, k == total ? "\n" : "");
    } else if (elapsed - *last >= 5.0 || (k == total && *last > 0)) {
      std::fprintf(stderr, "psm: iteration %d/%d, %.1f s elapsed, ~%.1f s remaining\n", k, total,
                   elapsed, remaining);
      *last = elapsed;
    }
  };
}

template <class Params>
void set_control(Params& p, const Opts& o, int iterations) {
  p.iterations = iterations;
  p.boundary = o.boundary == "free" ? Boundary::free : Boundary::fixed;
  p.progress = progress_printer(iterations, o.quiet);
}

void run(const Opts& o) {
  check_output_path(o.input, o.output, o.overwrite);
  std::optional<tbb::global_control> limit;
  const int threads = limit_threads(o.threads, limit);

  Loaded l = load(o.input);
  warn_output_format(l, o.output, o.ascii);
  // Seams (engine/seams.hpp): welded for the run with --weld, else said.
  const Seams seams = find_seams(l, o.input, o.weld, o.quiet, o.boundary != "free");
  const Mesh& base = seams.mesh(l);
  // The winding's counts are of the welded mesh when welded (a seam can join parts wound apart).
  const std::string wound_label = o.input + (seams.welded ? " (seams welded)" : "");
  // The faces as the baselines see them (common.hpp: wind); psm's smooth() winds them itself.
  std::optional<Mesh> wound;
  const Orientation winding =
      o.method == "psm" ? Orientation{} : wind(view(base), wound_label, wound, o.quiet);
  const MeshView v = view(wound ? *wound : base);
  const Index n = l.mesh.num_vertices();
  std::vector<Real> ox(n), oy(n), oz(n);
  nlohmann::json j = {{"input", o.input},
                      {"output", o.output},
                      {"method", o.method},
                      {"vertices", n},
                      {"faces", l.mesh.num_faces()},
                      {"threads", threads},
                      {"misoriented_edges", winding.misoriented_edges},
                      {"reoriented_faces", winding.flipped},  // psm: from its stats, below
                      {"seam_copies", seams.copies},
                      {"welded", bool(seams.welded)}};
  // The engine's refusals of a parameter name the file they were for (SPEC 5).
  naming_the_file(o.input, [&] {
    if (o.method == "psm") {
      // The paper's n, or robust's maximum (its automatic stop usually ends earlier).
      SmoothParams p = o.variant == "robust" ? robust_params() : SmoothParams{};
      if (o.iterations) p.iterations = *o.iterations;
      if (o.lambda_factor) p.lambda_factor = *o.lambda_factor;
      if (o.back_step) p.back_step = *o.back_step;
      if (o.mollify) p.mollify = *o.mollify;
      p.stop = o.stop == "none"    ? StopRule::none
               : o.stop == "ratio" ? StopRule::back_ratio
                                   : StopRule::risk;
      if (o.stop_ratio) p.stop_ratio = *o.stop_ratio;
      p.noise_sigma = o.noise_sigma;
      if (o.normal_filter_max) p.normal_filter_max = *o.normal_filter_max;
      if (o.normal_sigma_s) p.normal_sigma_s = *o.normal_sigma_s;
      if (o.tau_rel) p.tau_rel = *o.tau_rel;
      if (o.lambda_rel) p.lambda_rel = *o.lambda_rel;
      p.tau = o.tau;
      p.lambda = o.lambda;
      p.kernel = o.kernel == "paper" ? Kernel::paper : Kernel::heat;
      p.conductance =
          o.conductance == "continuous" ? Conductance::continuous : Conductance::printed;
      p.boundary = o.boundary == "free" ? Boundary::free : Boundary::fixed;
      p.progress = progress_printer(p.iterations, o.quiet);
      const SmoothStats s = smooth(v, p, ox, oy, oz);
      warn_winding(wound_label, s.misoriented_edges, s.reoriented_faces, s.nonorientable_parts,
                   o.quiet);
      j.update({{"misoriented_edges", s.misoriented_edges},
                {"reoriented_faces", s.reoriented_faces}});
      if (!o.quiet && s.stopped && ::isatty(STDERR_FILENO)) std::fprintf(stderr, "\n");
      j.update({{"iterations", s.iterations_run}, {"seconds", s.seconds}, {"variant", o.variant},
                {"kernel", o.kernel}, {"tau", s.tau}, {"lambda", s.lambda},
                {"mean_edge", s.mean_edge}, {"max_displacement", s.max_displacement},
                {"fixed_vertices", s.fixed_vertices}, {"unusable", s.unusable}});
      if (p.variant == Variant::robust)
        j.update({{"stopped", s.stopped}, {"last_lambda", s.last_lambda}, {"stop", o.stop},
                  {"noise_sigma", s.noise_sigma}, {"normal_iterations", s.normal_iterations}});
      // The risk stop with a noise level of 0 smooths nothing: say why, and how to anyway.
      if (p.variant == Variant::robust && p.stop == StopRule::risk && s.noise_sigma == 0 &&
          s.iterations_run == 0 && p.iterations > 0 && !o.quiet)
        std::cerr << "psm: warning: " << o.input << ": "
                  << (o.noise_sigma ? "--noise-sigma is 0"
                                    : "the estimated noise level is 0 (a clean mesh, or a clean "
                                      "tessellation of planes such as a CAD export)")
                  << ", so the risk-based stop smoothed nothing; give --noise-sigma S (mesh "
                     "units) or --stop none -n N to smooth anyway\n";
    } else {
      BaselineStats s;
      if (o.method == "laplacian") {
        LaplacianParams p;
        set_control(p, o, o.iterations.value_or(LaplacianParams{}.iterations));
        if (o.step) p.lambda = *o.step;
        s = laplacian_smooth(v, p, ox, oy, oz);
      } else if (o.method == "taubin") {
        TaubinParams p;
        set_control(p, o, o.iterations.value_or(TaubinParams{}.iterations));
        if (o.step) p.lambda = *o.step;
        if (o.mu) p.mu = *o.mu;
        s = taubin_smooth(v, p, ox, oy, oz);
      } else if (o.method == "hc") {
        HcParams p;
        set_control(p, o, o.iterations.value_or(HcParams{}.iterations));
        if (o.hc_alpha) p.alpha = *o.hc_alpha;
        if (o.hc_beta) p.beta = *o.hc_beta;
        s = hc_smooth(v, p, ox, oy, oz);
      } else if (o.method == "bilateral") {
        BilateralParams p;
        set_control(p, o, o.iterations.value_or(BilateralParams{}.iterations));
        p.sigma_c_rel = o.sigma_c_rel;
        p.sigma_s_rel = o.sigma_s_rel;
        s = bilateral_smooth(v, p, ox, oy, oz);
      } else if (o.method == "nim") {
        NimParams p;
        set_control(p, o, o.iterations.value_or(NimParams{}.iterations));
        if (o.sigma_f_rel) p.sigma_f_rel = *o.sigma_f_rel;
        if (o.sigma_g_rel) p.sigma_g_rel = *o.sigma_g_rel;
        s = nim_smooth(v, p, ox, oy, oz);
      } else if (o.method == "normal-filter") {
        NormalFilterParams p;
        p.boundary = o.boundary == "free" ? Boundary::free : Boundary::fixed;
        p.normal_iterations = o.iterations.value_or(kDefaultNormalIterations);
        p.progress = progress_printer(p.normal_iterations, o.quiet);
        if (o.normal_sigma_s) p.sigma_s = *o.normal_sigma_s;
        s = normal_filter_smooth(v, p, ox, oy, oz);
      } else if (o.method == "mcf") {
        McfParams p;
        set_control(p, o, o.iterations.value_or(McfParams{}.iterations));
        if (o.dt_rel) p.time_step_rel = *o.dt_rel;
        s = mcf_smooth(v, p, ox, oy, oz);
      }
      j.update({{"iterations", s.iterations_run}, {"seconds", s.seconds},
                {"max_displacement", s.max_displacement}, {"fixed_vertices", s.fixed_vertices},
                {"unusable", s.unusable}});
    }
  });
  if (seams.welded) {
    // The welded mesh counted every copy as isolated (kept); a copy moved unless its partner
    // was kept by rule (fixed boundary: on a boundary or non-manifold in the welded mesh).
    Index moved = 0;
    const bool fixed = o.boundary != "free";
    for (Index i = 0; i < n; ++i)
      moved += seams.rep[i] != i &&
               !(fixed && (seams.welded->vertex_flags[seams.rep[i]] & kFixedByBoundaryRule));
    j["fixed_vertices"] = j["fixed_vertices"].get<Index>() - moved;
  }
  seams.follow(ox, oy, oz);  // each copy where its partner went
  io::WriteOptions w;
  w.obj_texture = &l.data.obj_texture;  // a textured OBJ keeps its mapping
  w.ply_comments = &l.data.ply_comments;  // and a PLY its header comments
  w.polygons = &l.data.polygons;  // and quads and polygons stay what they were
  w.ply_ascii = o.ascii;
  refresh_normals(l, o.input, view(base), ox, oy, oz);  // over the welded surface, if welded
  seams.follow_normals(l.data.vertex_attributes);
  restore_nonfinite(l, ox, oy, oz);
  io::write_mesh(o.output, ox, oy, oz, l.mesh.triangles, l.data.vertex_attributes, w);
  // Vertices the method could not move (degenerate rings, or parameters past what the mesh
  // allows, as a huge MCF time step): the result is written, but not silently.
  const std::uint64_t unusable = j["unusable"].get<std::uint64_t>();
  if (unusable > 0 && !o.quiet)
    std::cerr << "psm: warning: " << unusable << " vertex-iteration(s) kept a vertex in place "
              << "because its update was unusable (not finite, or no ring area); see \"unusable\" "
              << "in --json\n";
  if (o.json) {
    std::cout << json_text(j) << "\n";
  } else {
    std::cerr << "psm: method " << o.method << ", " << j["iterations"] << " iterations";
    if (j.contains("normal_iterations") && j["normal_iterations"].get<int>() > 0)
      std::cerr << " and " << j["normal_iterations"] << " normal-filter iterations";
    std::cerr << " on " << n << " vertices in " << j["seconds"].get<double>() << " s (" << threads
              << " threads); wrote " << o.output << "\n";
  }
}

// Options the chosen method (or PSM variant, or stop rule) does not read: a warning each, since
// the run would otherwise silently differ from what the command line seems to ask for.
void warn_unused(const CLI::App& sub, const Opts& o) {
  const bool psm = o.method == "psm", robust = psm && o.variant == "robust";
  // Robust's data-driven lambda replaces the fixed one unless its factor is 0.
  const bool fixed_lambda = psm && !(robust && o.lambda_factor.value_or(kDefaultLambdaFactor) > 0);
  struct Use {
    const char* option;
    bool used;
    const char* by;
  };
  const Use uses[] = {
      {"--tau-rel", psm, "--method psm"},
      {"--tau", psm, "--method psm"},
      {"--lambda-rel", fixed_lambda, "--variant paper, or robust with --lambda-factor 0,"},
      {"--lambda", fixed_lambda, "--variant paper, or robust with --lambda-factor 0,"},
      {"--variant", psm, "--method psm"},
      {"--kernel", psm, "--method psm"},
      {"--conductance", psm, "--method psm"},
      {"--lambda-factor", robust, "--method psm --variant robust"},
      {"--back-step", robust, "--method psm --variant robust"},
      {"--mollify", robust, "--method psm --variant robust"},
      {"--stop", robust, "--method psm --variant robust"},
      {"--stop-ratio", robust && o.stop == "ratio" && o.back_step.value_or(kDefaultBackStep) > 0,
       "--variant robust --stop ratio with a back step (--back-step > 0)"},
      {"--noise-sigma", robust && o.stop == "risk", "--variant robust --stop risk"},
      {"--normal-filter", robust && o.stop == "risk", "--variant robust --stop risk"},
      {"--normal-sigma-s",
       (robust && o.stop == "risk" && o.normal_filter_max.value_or(kDefaultNormalFilterMax) > 0) ||
           o.method == "normal-filter",
       "--variant robust --stop risk with the stage on (--normal-filter > 0), or --method "
       "normal-filter"},
      {"--step", o.method == "laplacian" || o.method == "taubin", "--method laplacian or taubin"},
      {"--mu", o.method == "taubin", "--method taubin"},
      {"--hc-alpha", o.method == "hc", "--method hc"},
      {"--hc-beta", o.method == "hc", "--method hc"},
      {"--sigma-c-rel", o.method == "bilateral", "--method bilateral"},
      {"--sigma-s-rel", o.method == "bilateral", "--method bilateral"},
      {"--sigma-f-rel", o.method == "nim", "--method nim"},
      {"--sigma-g-rel", o.method == "nim", "--method nim"},
      {"--dt-rel", o.method == "mcf", "--method mcf"},
  };
  for (const Use& u : uses)
    if (!u.used && sub.count(u.option) > 0)
      std::cerr << "psm: warning: " << u.option << " is ignored: only " << u.by << " reads it\n";
}

}  // namespace

void add_smooth(CLI::App& app) {
  auto o = std::make_shared<Opts>();
  CLI::App* sub = app.add_subcommand("smooth", "Smooth a mesh (PSM by default, or a baseline)");
  sub->add_option("INPUT", o->input, "Mesh file to read")->required();
  sub->add_option("-o,--output", o->output, "Mesh file to write (format from its extension)")
      ->required();
  sub->add_option("--method", o->method, "Smoother")
      ->check(CLI::IsMember(
          {"psm", "laplacian", "taubin", "hc", "bilateral", "nim", "mcf", "normal-filter"}))
      ->capture_default_str();
  const std::string defaults =
      "Iterations (default: psm paper " + std::to_string(kDefaultIterations) +
      ", psm robust at most " + std::to_string(kDefaultRobustMaxIterations) + ", laplacian " +
      std::to_string(LaplacianParams{}.iterations) + ", taubin " +
      std::to_string(TaubinParams{}.iterations) + ", hc " + std::to_string(HcParams{}.iterations) +
      ", bilateral " + std::to_string(BilateralParams{}.iterations) + ", nim " +
      std::to_string(NimParams{}.iterations) + ", mcf " + std::to_string(McfParams{}.iterations) +
      ", normal-filter " + std::to_string(kDefaultNormalIterations) + " normal iterations)";
  sub->add_option("-n,--iterations", o->iterations, defaults);
  // Lengths and scales must be > 0 and finite: refused while parsing, before the input is read
  // (and before a warning could call an option ignored that the engine would then refuse).
  auto* tr = sub->add_option("--tau-rel", o->tau_rel, "psm: tau in mean edge lengths^2 (0.5)")
                 ->check(kPositive);
  auto* ta =
      sub->add_option("--tau", o->tau, "psm: absolute tau (mesh units^2)")->check(kPositive);
  tr->excludes(ta);
  auto* lr = sub->add_option("--lambda-rel", o->lambda_rel,
                             "psm: curvature threshold lambda times the mean edge length (0.2)")
                 ->check(kPositive);
  auto* la = sub->add_option("--lambda", o->lambda, "psm: absolute lambda (1/mesh units)")
                 ->check(kPositive);
  lr->excludes(la);
  sub->add_option("--variant", o->variant,
                  "psm: paper (the SGP 2008 method as SPEC 1) or robust (data-driven lambda, "
                  "back step, automatic stop)")
      ->check(CLI::IsMember({"paper", "robust"}))
      ->capture_default_str();
  sub->add_option("--lambda-factor", o->lambda_factor,
                  "psm robust: lambda = this x median max|k| of the current mesh, every "
                  "iteration; 0: the fixed --lambda-rel (" + fmt_num(kDefaultLambdaFactor) + ")")
      ->check(kNonNegative);
  sub->add_option("--back-step", o->back_step,
                  "psm robust: Taubin-style back step factor in [0, 1), 0: off (" +
                      fmt_num(kDefaultBackStep) + ")");
  sub->add_option("--mollify", o->mollify,
                  "psm robust: umbrella steps of the copy the curvature is read on, 0..10 (" +
                      std::to_string(kDefaultMollify) + ")");
  sub->add_option("--stop", o->stop,
                  "psm robust: how smoothing ends (-n is then a maximum): risk (at the minimum "
                  "of an unbiased estimate of the error, for the noise level --noise-sigma or "
                  "its estimate), ratio (once the back step undoes --stop-ratio of the forward "
                  "step) or none (all -n iterations)")
      ->check(CLI::IsMember({"risk", "ratio", "none"}))
      ->capture_default_str();
  sub->add_option("--stop-ratio", o->stop_ratio,
                  "psm robust, --stop ratio: the threshold in [0, 1]; 0: off, the rule never "
                  "stops (" + fmt_num(kDefaultStopRatio) + ")")
      ->check(CLI::Range(0.0, 1.0));
  sub->add_option("--noise-sigma", o->noise_sigma,
                  "psm robust, --stop risk: the noise level, standard deviation along the "
                  "normals in mesh units (default: estimated from the input; `psm info` "
                  "prints the estimate)")
      ->check(kNonNegative);
  sub->add_option("--normal-filter", o->normal_filter_max,
                  "psm robust, --stop risk: most normal iterations of the normal-filtering "
                  "stage after the stop (the risk estimate chooses how many), 0..200, 0: off (" +
                      std::to_string(kDefaultNormalFilterMax) + ")")
      ->check(CLI::Range(0, 200));
  sub->add_option("--normal-sigma-s", o->normal_sigma_s,
                  "psm robust's normal-filtering stage and --method normal-filter: range scale "
                  "on face-normal differences, > 0 (" + fmt_num(kDefaultNormalSigmaS) + ")")
      ->check(kPositive);
  sub->add_option("--kernel", o->kernel, "psm: heat exp(-Q/4tau) or paper exp(-Q^2/4tau)")
      ->check(CLI::IsMember({"heat", "paper"}))
      ->capture_default_str();
  sub->add_option("--conductance", o->conductance, "psm: eq. 15 as printed, or continuous")
      ->check(CLI::IsMember({"printed", "continuous"}))
      ->capture_default_str();
  sub->add_option("--boundary", o->boundary,
                  "Boundary and non-manifold vertices fixed (default) or free")
      ->check(CLI::IsMember({"fixed", "free"}))
      ->capture_default_str();
  sub->add_option("--step", o->step, "laplacian/taubin: step lambda (0.5)");
  sub->add_option("--mu", o->mu, "taubin: mu (-0.53)");
  sub->add_option("--hc-alpha", o->hc_alpha, "hc: alpha (0.1)");
  sub->add_option("--hc-beta", o->hc_beta, "hc: beta (0.5)");
  sub->add_option("--sigma-c-rel", o->sigma_c_rel,
                  "bilateral: spatial sigma in mean edges, in (0, 8]")
      ->check(kPositive);
  sub->add_option("--sigma-s-rel", o->sigma_s_rel, "bilateral: range sigma in mean edges")
      ->check(kPositive);
  sub->add_option("--sigma-f-rel", o->sigma_f_rel,
                  "nim: spatial sigma in mean edges, in (0, 8] (1.0)")
      ->check(kPositive);
  sub->add_option("--sigma-g-rel", o->sigma_g_rel, "nim: influence sigma in mean edges (1.0)")
      ->check(kPositive);
  sub->add_option("--dt-rel", o->dt_rel, "mcf: time step in mean edge lengths^2 (0.01)")
      ->check(kPositive);
  sub->add_option("--threads", o->threads, "Worker threads, 1 or more; more than the cores run "
                                           "as many as the cores (default: all cores)")
      ->check(CLI::Range(1, 1 << 20));
  sub->add_flag("--json", o->json, "Print one JSON object on stdout");
  sub->add_flag("--ascii", o->ascii, "Write ASCII PLY instead of binary little-endian");
  sub->add_flag("--overwrite-input", o->overwrite, "Allow OUTPUT to be the INPUT file");
  sub->add_flag("-q,--quiet", o->quiet, "No progress lines");
  sub->add_flag("--weld", o->weld,
                "Smooth boundary vertices at exactly the position of another (a seam, where a "
                "mesh was saved in parts) as one vertex; every copy gets its result");
  sub->callback([o, sub] {
    warn_unused(*sub, *o);
    run(*o);
  });
}

}  // namespace psm::cli
