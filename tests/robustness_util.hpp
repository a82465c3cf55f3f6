#pragma once
// Helpers of the robustness tests (robustness_test.cpp, determinism_property_test.cpp): every
// smoothing method behind one signature, the bad-geometry matrix runner and the hull checks.

#include "engine/bilateral.hpp"
#include "engine/laplacian.hpp"
#include "engine/mcf.hpp"
#include "engine/mesh.hpp"
#include "engine/nim.hpp"
#include "engine/noise.hpp"
#include "engine/psm.hpp"
#include "shapes.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <functional>
#include <string>
#include <utility>
#include <vector>

namespace psm::robust {

struct Positions {
  std::vector<Real> x, y, z;
  Positions() = default;
  explicit Positions(std::size_t n) : x(n, -7.0f), y(n, -7.0f), z(n, -7.0f) {}
};

inline bool all_finite(const Positions& p) {
  for (std::size_t i = 0; i < p.x.size(); ++i)
    if (!std::isfinite(p.x[i]) || !std::isfinite(p.y[i]) || !std::isfinite(p.z[i])) return false;
  return true;
}

inline bool same_bits(const std::vector<Real>& a, const std::vector<Real>& b) {
  return a.size() == b.size() &&
         (a.empty() || std::memcmp(a.data(), b.data(), a.size() * sizeof(Real)) == 0);
}
inline bool same_bits(const Positions& a, const Positions& b) {
  return same_bits(a.x, b.x) && same_bits(a.y, b.y) && same_bits(a.z, b.z);
}

/// A smoothing method (or add_noise) with the library's output convention.
struct Method {
  using Fn = std::function<void(const MeshView&, Boundary, Span<Real>, Span<Real>, Span<Real>)>;
  Method(std::string n, Fn r, bool c = false, bool k = true, Fn one = {})
      : name(std::move(n)), run(std::move(r)), convex(c), keeps_boundary(k),
        one_step(std::move(one)) {}
  std::string name;
  Fn run;
  /// Each output of ONE iteration is a convex combination of the input ring (PSM; Laplacian
  /// with step <= 1): then `one_step` runs a single iteration for that check.
  bool convex = false;
  bool keeps_boundary = true;  ///< Boundary::fixed keeps boundary vertices (add_noise: no)
  Fn one_step;
};

/// PSM and every baseline with their defaults (few iterations), and add_noise.
inline std::vector<Method> methods() {
  std::vector<Method> m;
  m.push_back({"psm", [](const MeshView& v, Boundary b, Span<Real> x, Span<Real> y, Span<Real> z) {
                 SmoothParams p;
                 p.iterations = 3;
                 p.boundary = b;
                 smooth(v, p, x, y, z);
               }, true, true,
               [](const MeshView& v, Boundary b, Span<Real> x, Span<Real> y, Span<Real> z) {
                 SmoothParams p;
                 p.iterations = 1;
                 p.boundary = b;
                 smooth(v, p, x, y, z);
               }});
  // The paper's iteration: no stop, so it moves what it may (the robust default can stop at 0).
  auto paper = [](int n) {
    return [n](const MeshView& v, Boundary b, Span<Real> x, Span<Real> y, Span<Real> z) {
      SmoothParams p;
      p.variant = Variant::paper;
      p.iterations = n;
      p.boundary = b;
      smooth(v, p, x, y, z);
    };
  };
  m.push_back({"psm-paper", paper(3), true, true, paper(1)});
  m.push_back({"laplacian", [](const MeshView& v, Boundary b, Span<Real> x, Span<Real> y,
                               Span<Real> z) {
                 LaplacianParams p;
                 p.boundary = b;
                 laplacian_smooth(v, p, x, y, z);
               }, true, true,
               [](const MeshView& v, Boundary b, Span<Real> x, Span<Real> y, Span<Real> z) {
                 LaplacianParams p;
                 p.iterations = 1;
                 p.boundary = b;
                 laplacian_smooth(v, p, x, y, z);
               }});
  m.push_back({"taubin", [](const MeshView& v, Boundary b, Span<Real> x, Span<Real> y,
                            Span<Real> z) {
                 TaubinParams p;
                 p.iterations = 3;
                 p.boundary = b;
                 taubin_smooth(v, p, x, y, z);
               }});
  m.push_back({"hc", [](const MeshView& v, Boundary b, Span<Real> x, Span<Real> y, Span<Real> z) {
                 HcParams p;
                 p.iterations = 3;
                 p.boundary = b;
                 hc_smooth(v, p, x, y, z);
               }});
  m.push_back({"bilateral", [](const MeshView& v, Boundary b, Span<Real> x, Span<Real> y,
                               Span<Real> z) {
                 BilateralParams p;
                 p.iterations = 2;
                 p.boundary = b;
                 bilateral_smooth(v, p, x, y, z);
               }});
  m.push_back({"nim", [](const MeshView& v, Boundary b, Span<Real> x, Span<Real> y, Span<Real> z) {
                 NimParams p;
                 p.boundary = b;
                 nim_smooth(v, p, x, y, z);
               }});
  m.push_back({"mcf", [](const MeshView& v, Boundary b, Span<Real> x, Span<Real> y, Span<Real> z) {
                 McfParams p;
                 p.iterations = 2;
                 p.boundary = b;
                 mcf_smooth(v, p, x, y, z);
               }});
  m.push_back({"mcf-cg", [](const MeshView& v, Boundary b, Span<Real> x, Span<Real> y,
                            Span<Real> z) {
                 McfParams p;
                 p.iterations = 2;
                 p.boundary = b;
                 p.solver = McfSolver::cg;
                 mcf_smooth(v, p, x, y, z);
               }});
  m.push_back({"noise", [](const MeshView& v, Boundary, Span<Real> x, Span<Real> y, Span<Real> z) {
                 NoiseParams p;
                 p.level = 0.3;
                 add_noise(v, p, x, y, z);
               }, false, false});
  return m;
}

/// The baselines with their main length or step parameter set to r (relative units), for the
/// extreme-parameter sweep. Parameters with a bounded range get r mapped into it.
inline std::vector<Method> extreme_methods(double r) {
  std::vector<Method> m;
  const double step = std::min(1.0, r);  // Laplacian step in (0, 1]
  m.push_back({"laplacian", [step](const MeshView& v, Boundary b, Span<Real> x, Span<Real> y,
                                   Span<Real> z) {
                 LaplacianParams p;
                 p.iterations = 50;
                 p.lambda = step;
                 p.boundary = b;
                 laplacian_smooth(v, p, x, y, z);
               }, true, true,
               [step](const MeshView& v, Boundary b, Span<Real> x, Span<Real> y, Span<Real> z) {
                 LaplacianParams p;
                 p.iterations = 1;
                 p.lambda = step;
                 p.boundary = b;
                 laplacian_smooth(v, p, x, y, z);
               }});
  m.push_back({"bilateral", [r](const MeshView& v, Boundary b, Span<Real> x, Span<Real> y,
                                Span<Real> z) {
                 BilateralParams p;
                 p.sigma_c_rel = r;
                 p.sigma_s_rel = r;
                 p.boundary = b;
                 bilateral_smooth(v, p, x, y, z);
               }});
  m.push_back({"nim", [r](const MeshView& v, Boundary b, Span<Real> x, Span<Real> y,
                          Span<Real> z) {
                 NimParams p;
                 p.sigma_f_rel = std::min(r, 4.0);  // the kd-tree reach grows with sigma_f
                 p.sigma_g_rel = r;
                 p.boundary = b;
                 nim_smooth(v, p, x, y, z);
               }});
  for (const McfSolver s : {McfSolver::ldlt, McfSolver::cg})
    m.push_back({s == McfSolver::cg ? "mcf-cg" : "mcf",
                 [r, s](const MeshView& v, Boundary b, Span<Real> x, Span<Real> y, Span<Real> z) {
                   McfParams p;
                   p.iterations = 3;
                   p.time_step_rel = r;
                   p.solver = s;
                   p.boundary = b;
                   mcf_smooth(v, p, x, y, z);
                 }});
  m.push_back({"noise", [r](const MeshView& v, Boundary, Span<Real> x, Span<Real> y,
                            Span<Real> z) {
                 NoiseParams p;
                 p.level = std::min(r, 1.0);
                 add_noise(v, p, x, y, z);
               }, false, false});
  return m;
}

/// The range of coordinate c over the closed ring of i at positions (x, y, z).
inline void ring_range(const MeshView& m, const Span<const Real> p, Index i, double& lo,
                       double& hi, double& mag) {
  lo = hi = p[i];
  mag = std::abs(lo);
  for (Index s = m.vv_offsets[i]; s < m.vv_offsets[i + 1]; ++s) {
    const double w = p[m.vv[s]];
    lo = std::min(lo, w), hi = std::max(hi, w), mag = std::max(mag, std::abs(w));
  }
}

/// Every out[i] lies in the bounding box of the closed ring of i at `in` (a few float ulps).
inline bool in_ring_boxes(const MeshView& m, const Positions& in, const Positions& out,
                          std::string* why = nullptr) {
  const std::vector<Real>* a[3] = {&in.x, &in.y, &in.z};
  const std::vector<Real>* b[3] = {&out.x, &out.y, &out.z};
  for (Index i = 0; i < m.num_vertices(); ++i)
    for (int c = 0; c < 3; ++c) {
      double lo, hi, mag;
      ring_range(m, Span<const Real>(*a[c]), i, lo, hi, mag);
      const double v = (*b[c])[i], tol = 4e-7 * mag + 1e-37;
      if (!(v >= lo - tol && v <= hi + tol)) {
        if (why)
          *why = "vertex " + std::to_string(i) + " axis " + std::to_string(c) + ": " +
                 std::to_string(v) + " outside [" + std::to_string(lo) + ", " +
                 std::to_string(hi) + "]";
        return false;
      }
    }
  return true;
}

inline Positions positions_of(const MeshView& m) {
  Positions p;
  p.x.assign(m.x.begin(), m.x.end());
  p.y.assign(m.y.begin(), m.y.end());
  p.z.assign(m.z.begin(), m.z.end());
  return p;
}

inline void expect_in_ring_boxes(const MeshView& m, const Positions& out, const std::string& what) {
  std::string why;
  EXPECT_TRUE(in_ring_boxes(m, positions_of(m), out, &why)) << what << ": " << why;
}

/// For a mesh in the plane z = 0: out[i] lies in the convex hull of the closed ring of i (2D;
/// the hull is computed with Andrew's monotone chain in double), up to a small tolerance.
inline void expect_in_planar_ring_hulls(const MeshView& m, const Positions& out,
                                        const std::string& what) {
  using P = std::pair<double, double>;
  auto cross = [](const P& o, const P& a, const P& b) {
    return (a.first - o.first) * (b.second - o.second) - (a.second - o.second) * (b.first - o.first);
  };
  for (Index i = 0; i < m.num_vertices(); ++i) {
    ASSERT_EQ(out.z[i], 0.0f) << what << ": vertex " << i << " left the plane";
    std::vector<P> pts = {{m.x[i], m.y[i]}};
    for (Index s = m.vv_offsets[i]; s < m.vv_offsets[i + 1]; ++s)
      pts.emplace_back(m.x[m.vv[s]], m.y[m.vv[s]]);
    std::sort(pts.begin(), pts.end());
    pts.erase(std::unique(pts.begin(), pts.end()), pts.end());
    std::vector<P> h(2 * pts.size());
    std::size_t k = 0;
    for (std::size_t j = 0; j < pts.size(); ++j) {
      while (k >= 2 && cross(h[k - 2], h[k - 1], pts[j]) <= 0) --k;
      h[k++] = pts[j];
    }
    for (std::size_t j = pts.size() - 1, t = k + 1; j-- > 0;) {
      while (k >= t && cross(h[k - 2], h[k - 1], pts[j]) <= 0) --k;
      h[k++] = pts[j];
    }
    h.resize(k - 1);  // counter-clockwise, last == first removed
    const P q = {out.x[i], out.y[i]};
    for (std::size_t j = 0; j < h.size(); ++j) {
      const P& a = h[j];
      const P& b = h[(j + 1) % h.size()];
      const double len = std::hypot(b.first - a.first, b.second - a.second);
      // Signed distance of q to the edge line (positive inside for a counter-clockwise hull).
      const double d = cross(a, b, q) / len;
      ASSERT_GE(d, -1e-6 * (1.0 + len)) << what << ": vertex " << i << " outside its ring hull";
    }
  }
}

/// Output inside the input's bounding box grown by its diagonal on every side: a smoother
/// never throws vertices far away.
inline void expect_no_blow_up(const MeshView& m, const Positions& out, const std::string& what) {
  if (m.num_vertices() == 0) return;
  double lo[3], hi[3];
  const Span<const Real> p[3] = {m.x, m.y, m.z};
  for (int c = 0; c < 3; ++c) {
    lo[c] = *std::min_element(p[c].begin(), p[c].end());
    hi[c] = *std::max_element(p[c].begin(), p[c].end());
  }
  const double diag = std::sqrt((hi[0] - lo[0]) * (hi[0] - lo[0]) + (hi[1] - lo[1]) * (hi[1] - lo[1]) +
                                (hi[2] - lo[2]) * (hi[2] - lo[2]));
  const std::vector<Real>* o[3] = {&out.x, &out.y, &out.z};
  for (Index i = 0; i < m.num_vertices(); ++i)
    for (int c = 0; c < 3; ++c) {
      const double v = (*o[c])[i];
      if (!(v >= lo[c] - diag && v <= hi[c] + diag)) {
        ADD_FAILURE() << what << ": vertex " << i << " axis " << c << " moved to " << v
                      << ", outside the input box grown by its diagonal " << diag;
        return;
      }
    }
}

/// Runs every method with both boundary rules on `s`: each writes finite positions that stay
/// near the input, keep isolated vertices (and, under Boundary::fixed, boundary vertices) in
/// place, and for the convex methods stay inside each ring's box. No method refuses a mesh for
/// its geometry (degenerate faces, non-manifold parts, extreme scales are handled on purpose):
/// an InvalidInput is a failure.
inline void run_matrix(const std::string& label, const shapes::Soup& s) {
  Mesh mesh;
  ASSERT_NO_THROW(mesh = build_mesh(s.x, s.y, s.z, s.tri)) << label;
  const MeshView v = view(mesh);
  const Index nv = mesh.num_vertices();
  for (const Method& meth : methods())
    for (const Boundary b : {Boundary::fixed, Boundary::free}) {
      const std::string what =
          label + " / " + meth.name + (b == Boundary::fixed ? " / fixed" : " / free");
      Positions out(nv);
      try {
        meth.run(v, b, out.x, out.y, out.z);
      } catch (const InvalidInput& e) {
        ADD_FAILURE() << what << ": refused: " << e.what();
        continue;
      }
      ASSERT_TRUE(all_finite(out)) << what;
      expect_no_blow_up(v, out, what);
      for (Index i = 0; i < nv; ++i) {
        const bool kept = (mesh.vertex_flags[i] & kIsolated) ||
                          (meth.keeps_boundary && b == Boundary::fixed &&
                           (mesh.vertex_flags[i] & kFixedByBoundaryRule));
        if (kept && (out.x[i] != mesh.x[i] || out.y[i] != mesh.y[i] || out.z[i] != mesh.z[i])) {
          ADD_FAILURE() << what << ": kept vertex " << i << " (flags "
                        << int(mesh.vertex_flags[i]) << ") moved";
          break;
        }
      }
      if (meth.convex) {
        Positions one(nv);
        meth.one_step(v, b, one.x, one.y, one.z);
        expect_in_ring_boxes(v, one, what + " (one iteration)");
      }
    }
}

}  // namespace psm::robust
