// The method table of the quality experiment (methods.hpp). Each entry is a smoother call through
// the engine's public API plus how to walk its iterations cheaply:
//   psm_entry  psm_step with one StepWorkspace (exactly what smooth() does per iteration);
//   chained    stateless smoothers (the next iteration depends only on the current positions):
//              one-iteration calls, each starting where the previous one stopped;
//   captured   smoothers with state across iterations (HC keeps the input positions): one call
//              for n and one for n - 1 iterations, reading the output buffer from the progress
//              callback whenever it was just written (the Jacobi driver alternates buffers);
//   swept      non-iterative filters: iteration i is one call with the i-th parameter value.
// tests/quality_test.cpp checks every entry against a direct n-iteration call.
#include "bench/quality/methods.hpp"

#include "engine/bilateral.hpp"
#include "engine/laplacian.hpp"
#include "engine/mcf.hpp"
#include "engine/nim.hpp"
#include "engine/normal_filter.hpp"
#include "engine/noise_level.hpp"
#include "engine/psm.hpp"
#include "engine/risk.hpp"

#include <cstring>
#include <limits>
#include <optional>
#include <sstream>
#include <utility>

namespace psm::quality {
namespace {

using Progress = std::function<void(int iteration, double seconds)>;

/// Output positions, #V each.
struct Out {
  Span<Real> x, y, z;
};

/// A public smoother call: n iterations of the method on `start`, with its length parameters
/// relative to `input` (the noisy mesh; start == input for a direct call).
using Smoother = std::function<void(const MeshView& input, const MeshView& start, int n,
                                    const Progress& progress, Out out)>;

/// Three position arrays.
struct Xyz {
  std::vector<Real> x, y, z;
  explicit Xyz(std::size_t n, Real v = 0) : x(n, v), y(n, v), z(n, v) {}
  explicit Xyz(const MeshView& m)
      : x(m.x.begin(), m.x.end()), y(m.y.begin(), m.y.end()), z(m.z.begin(), m.z.end()) {}
  Out out() { return {x, y, z}; }
  Positions pos() const { return {x, y, z}; }
  bool operator==(const Xyz& o) const {
    const auto same = [](const std::vector<Real>& a, const std::vector<Real>& b) {
      return std::memcmp(a.data(), b.data(), a.size() * sizeof(Real)) == 0;
    };
    return same(x, o.x) && same(y, o.y) && same(z, o.z);
  }
};

Variant psm_entry(std::string name, std::string description, const SmoothParams& params) {
  Variant v;
  v.method = "psm";
  v.name = std::move(name);
  v.description = std::move(description);
  v.default_iterations = params.iterations;
  v.run = [params](const MeshView& m, int n, const Emit& emit) {
    // As smooth(): tau and lambda from the mean edge of the input, fixed for all iterations.
    const double e = mean_edge_length(m);
    const StepParams sp = resolve_step_params(params, e);
    Xyz a(m), b(m.num_vertices());
    StepWorkspace ws;
    // StopRule::risk as smooth() applies it: the first iterate whose estimated error rose is
    // not taken; smooth() with any maximum from k on returns iterate k - 1.
    std::optional<RiskTracker> risk;
    double last = 0;
    if (params.variant == psm::Variant::robust && params.stop == StopRule::risk) {
      risk.emplace(m, params.noise_sigma ? *params.noise_sigma : estimate_noise_sigma(m));
      last = risk->initial_risk();
    }
    // With the normal-filtering stage, smooth() with a maximum of k returns iterate k through
    // the stage: `staged` holds that.
    const bool stage = risk && params.normal_filter_max > 0;
    Xyz staged(m.num_vertices());
    for (int k = 1; k <= n; ++k) {
      const StepStats s = psm_step(m, sp, params.pinned, a.x, a.y, a.z, b.x, b.y, b.z, ws);
      if (risk) {
        const double r = risk->advance(ws, sp.back_step, b.x, b.y, b.z);
        if (!(r <= last)) {
          for (int q = k; q <= n; ++q) emit(q, stage ? staged.pos() : a.pos());
          break;
        }
        last = r;
      }
      std::swap(a, b);
      if (stage) {
        staged = a;
        normal_filter_stage(m, params, *risk, last, staged.x, staged.y, staged.z);
        emit(k, staged.pos());
        continue;
      }
      emit(k, a.pos());
      // Automatic stop (Variant::robust): smooth() with a maximum of k' > k iterations returns
      // these positions, so the rest of the curve is flat.
      if (auto_stop(params, s, e)) {
        for (int r = k + 1; r <= n; ++r) emit(r, a.pos());
        break;
      }
    }
  };
  v.direct = [params](const MeshView& m, int n, Span<Real> x, Span<Real> y, Span<Real> z) {
    SmoothParams p = params;
    p.iterations = n;
    smooth(m, p, x, y, z);
  };
  return v;
}

Variant chained(std::string method, std::string description, int default_iterations,
                Smoother s) {
  Variant v{std::move(method), "default", std::move(description), default_iterations, {}, {}, {}};
  v.run = [s](const MeshView& m, int n, const Emit& emit) {
    Xyz a(m), b(m.num_vertices());
    for (int k = 1; k <= n; ++k) {
      s(m, with_positions(m, a.x, a.y, a.z), 1, {}, b.out());
      std::swap(a, b);
      emit(k, a.pos());
    }
  };
  v.direct = [s](const MeshView& m, int n, Span<Real> x, Span<Real> y, Span<Real> z) {
    s(m, m, n, {}, {x, y, z});
  };
  return v;
}

Variant captured(std::string method, std::string description, int default_iterations,
                 Smoother s) {
  Variant v{std::move(method), "default", std::move(description), default_iterations, {}, {}, {}};
  v.run = [s](const MeshView& m, int n, const Emit& emit) {
    const std::size_t nv = m.num_vertices();
    std::vector<char> done(std::size_t(n) + 1, 0);
    for (const int calls : {n, n - 1}) {
      if (calls < 1) continue;
      Xyz out(nv, std::numeric_limits<Real>::quiet_NaN()), seen = out;
      s(m, m, calls, [&](int k, double) {
        if (!(out == seen)) {  // written by iteration k: it holds iteration k
          if (!done[k]) emit(k, out.pos());
          done[k] = 1;
          seen = out;
        }
      }, out.out());
    }
    for (int k = 1; k <= n; ++k) {  // not expected; keeps the curve complete if the driver changes
      if (done[k]) continue;
      Xyz out(nv);
      s(m, m, k, {}, out.out());
      emit(k, out.pos());
    }
  };
  v.direct = [s](const MeshView& m, int n, Span<Real> x, Span<Real> y, Span<Real> z) {
    s(m, m, n, {}, {x, y, z});
  };
  return v;
}

/// filter(input, i, out): the filter with its i-th parameter value.
Variant swept(std::string method, std::string name, std::string description, std::string axis,
              int default_index,
              std::function<void(const MeshView& input, int i, Out out)> filter) {
  Variant v{std::move(method), std::move(name), std::move(description), default_index,
            std::move(axis), {}, {}};
  v.run = [filter](const MeshView& m, int n, const Emit& emit) {
    Xyz out(m.num_vertices());
    for (int i = 1; i <= n; ++i) {
      filter(m, i, out.out());
      emit(i, out.pos());
    }
  };
  v.direct = [filter](const MeshView& m, int n, Span<Real> x, Span<Real> y, Span<Real> z) {
    filter(m, n, {x, y, z});
  };
  return v;
}

std::string fmt(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

}  // namespace

std::vector<Variant> robust_entries() {
  std::vector<Variant> t;
  SmoothParams r;
  r.variant = psm::Variant::robust;
  r.iterations = kDefaultRobustMaxIterations;
  const auto describe = [](const SmoothParams& p) {
    const std::string stop =
        p.stop == StopRule::risk         ? "stop at the risk minimum"
        : p.stop == StopRule::back_ratio ? "stop by back-step ratio " + fmt(p.stop_ratio)
                                         : "no stop";
    return "variant robust: tau_rel " + fmt(p.tau_rel) + ", lambda " +
           (p.lambda_factor > 0 ? fmt(p.lambda_factor) + " x median |k|"
                                : "fixed, lambda_rel " + fmt(p.lambda_rel)) +
           ", back step " + fmt(p.back_step) + ", mollify " + std::to_string(p.mollify) + ", " +
           stop + " (max n " + std::to_string(p.iterations) + ")" +
           (p.stop == StopRule::risk && p.normal_filter_max > 0
                ? ", normal filter sigma_s " + fmt(p.normal_sigma_s) + " (risk-chosen count, max " +
                      std::to_string(p.normal_filter_max) + ")"
                : ", no normal filter");
  };
  const auto add = [&](const std::string& name, SmoothParams p) {
    t.push_back(psm_entry(name, describe(p), p));
  };
  add("robust", r);
  SmoothParams a = r;
  a.lambda_factor = 0;
  add("robust-no-data-lambda", a);
  a = r;
  a.back_step = 0;
  add("robust-no-back-step", a);
  a = r;
  a.mollify = r.mollify > 0 ? 0 : 1;
  add(r.mollify > 0 ? "robust-no-mollify" : "robust+mollify1", a);
  a = r;
  a.normal_filter_max = 0;
  add("robust-no-normal-filter", a);
  a = r;
  a.stop = StopRule::none;
  add("robust-no-stop", a);
  // The stop rule before the risk estimate (the back-step ratio at its default threshold).
  a = r;
  a.stop = StopRule::back_ratio;
  add("robust,stop=ratio", a);
  // Two settings next to the defaults in the robust grid (robust_sweep_table): a weaker back
  // step and a longer diffusion time.
  a = r;
  a.back_step = 0.5;
  add("robust,back=0.5", a);
  a = r;
  a.tau_rel = 1.0;
  add("robust,tau=1", a);
  return t;
}

std::vector<Variant> robust_sweep_table() {
  std::vector<Variant> t;
  for (const double tau : {0.5, 1.0})
    for (const double back : {0.8, 0.9})
      for (const double lf : {0.5, 0.7, 1.0, 1.4}) {
        SmoothParams p;
        p.variant = psm::Variant::robust;
        p.tau_rel = tau, p.back_step = back, p.lambda_factor = lf, p.stop = StopRule::none;
        p.iterations = kDefaultRobustMaxIterations;
        const std::string name =
            "robust:lf=" + fmt(lf) + ",back=" + fmt(back) + ",tau=" + fmt(tau);
        t.push_back(psm_entry(name, name, p));
      }
  return t;
}

MeshView with_positions(const MeshView& mesh, Span<const Real> x, Span<const Real> y,
                        Span<const Real> z) {
  MeshView v = mesh;
  v.x = x, v.y = y, v.z = z;
  return v;
}

std::vector<Variant> main_table() {
  std::vector<Variant> t;
  // The paper's method (Variant::paper) at its defaults: the reference row of docs/QUALITY.md.
  SmoothParams psm_defaults;
  psm_defaults.variant = psm::Variant::paper;
  psm_defaults.iterations = kDefaultIterations;
  t.push_back(psm_entry("default",
                        "variant paper: tau_rel " + fmt(psm_defaults.tau_rel) + ", lambda_rel " +
                            fmt(psm_defaults.lambda_rel) + ", kernel heat, conductance printed " +
                            "(the paper's defaults, psm.hpp)",
                        psm_defaults));
  // The setting the calibration sweep recommends (docs/QUALITY.md) while engine/psm.hpp still has
  // the old defaults: drop this entry once they are the engine's.
  SmoothParams calibrated;
  calibrated.variant = psm::Variant::paper;
  calibrated.tau_rel = 2.0, calibrated.lambda_rel = 0.1, calibrated.iterations = 5;
  t.push_back(psm_entry("calibrated",
                        "tau_rel 2, lambda_rel 0.1, kernel heat, conductance printed (the"
                        " calibration's recommendation)",
                        calibrated));

  // Variant::robust (issue 8) and its ablations: each part off in turn, at the robust defaults.
  for (const Variant& r : robust_entries()) t.push_back(r);

  t.push_back(chained("laplacian", "l = 0.5", kDefaultLaplacianIterations,
                      [](const MeshView&, const MeshView& start, int n, const Progress& pr, Out o) {
                        LaplacianParams p;
                        p.iterations = n, p.progress = pr;
                        laplacian_smooth(start, p, o.x, o.y, o.z);
                      }));
  t.push_back(chained("taubin", "l 0.5, mu -0.53 (one pair per iteration)",
                      kDefaultTaubinIterations,
                      [](const MeshView&, const MeshView& start, int n, const Progress& pr, Out o) {
                        TaubinParams p;
                        p.iterations = n, p.progress = pr;
                        taubin_smooth(start, p, o.x, o.y, o.z);
                      }));
  // HC pulls towards the input positions: not stateless, so its iterations are captured.
  t.push_back(captured("hc", "alpha 0.1, beta 0.5", kDefaultHcIterations,
                       [](const MeshView&, const MeshView& start, int n, const Progress& pr,
                          Out o) {
                         HcParams p;
                         p.iterations = n, p.progress = pr;
                         hc_smooth(start, p, o.x, o.y, o.z);
                       }));
  // Default sigmas are per vertex from the current ring (stateless).
  t.push_back(chained("bilateral", "sigma_c = shortest ring edge, sigma_s = std dev of offsets",
                      kDefaultBilateralIterations,
                      [](const MeshView&, const MeshView& start, int n, const Progress& pr, Out o) {
                        BilateralParams p;
                        p.iterations = n, p.progress = pr;
                        bilateral_smooth(start, p, o.x, o.y, o.z);
                      }));
  // Normal filtering alone (the stage of variant robust run on the noisy input, no PSM): the
  // axis is the count of normal iterations, each point fitted from the input.
  {
    Variant v{"normal-filter", "default",
              "bilateral filter of face normals, sigma_s " + fmt(kDefaultNormalSigmaS) + ", then " +
                  std::to_string(kDefaultVertexIterations) + " vertex fit iterations",
              kDefaultNormalIterations, "normal iterations", {}, {}};
    v.run = [](const MeshView& m, int n, const Emit& emit) {
      NormalFilter nf(m, m.x, m.y, m.z, kDefaultNormalSigmaS);
      Xyz out(m.num_vertices());
      Index fixed = 0;  // what normal_filter_smooth keeps at its defaults (direct, below)
      const std::vector<std::uint8_t> keep = detail::keep_mask(m, SmootherControl{}, fixed);
      for (int k = 1; k <= n; ++k) {
        nf.filter(1);
        nf.fit(kDefaultVertexIterations, keep, m.x, m.y, m.z, out.x, out.y, out.z);
        emit(k, out.pos());
      }
    };
    v.direct = [](const MeshView& m, int n, Span<Real> x, Span<Real> y, Span<Real> z) {
      NormalFilterParams p;
      p.normal_iterations = n;
      normal_filter_smooth(m, p, x, y, z);
    };
    t.push_back(std::move(v));
  }
  // Non-iterative: the axis is sigma_f = sigma_g = 0.1 i e (i = 10: the SPEC 4 default 1.0 e).
  t.push_back(swept("nim", "default", "one pass, sigma_g = sigma_f, mollified normals",
                    "sigma_f = sigma_g = 0.1 i e", 10,
                    [](const MeshView& input, int i, Out o) {
                      NimParams p;
                      p.sigma_f_rel = p.sigma_g_rel = 0.1 * i;
                      nim_smooth(input, p, o.x, o.y, o.z);
                    }));
  // dt relative to the input's mean edge, as mcf_smooth() resolves it, so chaining keeps it.
  // SPEC 4's dt = 0.01 e^2 is still improving at 40 steps; 5x that reaches its minimum in range.
  for (const double dt : {kDefaultMcfTimeStepRel, 0.05}) {
    Variant v = chained("mcf",
                        "dt = " + fmt(dt) + " e^2, operator rebuilt every step, Cholesky",
                        dt == kDefaultMcfTimeStepRel ? kDefaultMcfIterations : 0,
                        [dt](const MeshView& input, const MeshView& start, int n,
                             const Progress& pr, Out o) {
                          const double e = mean_edge_length(input);
                          McfParams p;
                          p.iterations = n, p.progress = pr;
                          p.time_step = dt * e * e;
                          mcf_smooth(start, p, o.x, o.y, o.z);
                        });
    if (dt != kDefaultMcfTimeStepRel) v.name = "dt=" + fmt(dt);
    t.push_back(std::move(v));
  }
  return t;
}

std::vector<Variant> sweep_table() {
  std::vector<Variant> t;
  // Conductance continuous is tried with the heat kernel only, to keep the sweep's cost down: it
  // differs little from printed there (docs/QUALITY.md, calibration), so the paper kernel gets
  // only the printed one.
  for (const auto& [kernel, cond] : {std::pair{Kernel::heat, Conductance::printed},
                                     std::pair{Kernel::heat, Conductance::continuous},
                                     std::pair{Kernel::paper, Conductance::printed}})
    for (const double tau : {0.25, 0.5, 1.0, 2.0, 4.0})
      for (const double lambda : {0.07, 0.1, 0.14, 0.2, 0.28, 0.4, 0.8}) {
        SmoothParams p;
        p.variant = psm::Variant::paper;
        p.tau_rel = tau, p.lambda_rel = lambda, p.kernel = kernel, p.conductance = cond;
        const std::string name = "tau=" + fmt(tau) + ",lambda=" + fmt(lambda) + ",kernel=" +
                                 (kernel == Kernel::heat ? "heat" : "paper") + ",cond=" +
                                 (cond == Conductance::printed ? "printed" : "continuous");
        t.push_back(psm_entry(name, name, p));
      }
  return t;
}

}  // namespace psm::quality
