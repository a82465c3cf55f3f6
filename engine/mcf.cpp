// Implicit mean-curvature flow.
//
// Based on: M. Desbrun, M. Meyer, P. Schroeder, A. H. Barr, "Implicit fairing of irregular
// meshes using diffusion and curvature flow", SIGGRAPH 1999: section 5 (curvature flow with the
// cotangent discretisation of eq. 9, the mean-curvature normal) integrated with the implicit
// (backward Euler) scheme of section 3, (I - dt K) X' = X, here in the symmetric form
// (A - dt W) X' = A X obtained by multiplying by the lumped area matrix A (K = A^-1 W), so that a
// symmetric solver applies. Cotangent weights as in U. Pinkall, K. Polthier, "Computing discrete
// minimal surfaces and their conjugates" (1993); barycentric lumped areas.
//
// Assembly without scatter: a face pass writes each face's three cotangents and its area; a
// vertex pass gathers, for vertex i, the weight of each ring slot from its incident faces (via
// vf_slots) in increasing face order. Slot (i, j) and slot (j, i) therefore add the same numbers
// in the same order: W is exactly symmetric. The matrix is written straight into Eigen's
// compressed column storage (its pattern is the CSR ring plus the diagonal, restricted to the
// moving vertices), in parallel; only the solve is serial. Large arrays are Buffer<T> (huge
// pages, no zero fill): first-touch page faults were most of the first iteration's time.
#include "engine/mcf.hpp"

#include "engine/buffer.hpp"

#include <Eigen/IterativeLinearSolvers>
#include <Eigen/SparseCholesky>
#include <Eigen/SparseCore>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

namespace psm {
namespace {

constexpr Index kGrain = 4096;
constexpr Index kNone = std::numeric_limits<Index>::max();
// A triangle with 2 area <= kDegenerate * (longest edge)^2 is dropped (see mcf.hpp): its
// cotangents would exceed ~1/kDegenerate and, for float input, be rounding noise.
constexpr double kDegenerate = 1e-6;

using SpMat = Eigen::SparseMatrix<double, Eigen::ColMajor, int>;

// The operator at one set of positions, its matrix in Eigen form, and the factorisation.
class McfSystem {
 public:
  McfSystem(const MeshView& m, const std::uint8_t* keep, McfSolver solver, double tol, int maxit)
      : m_(m), keep_(keep), solver_(solver) {
    cg_.setTolerance(tol);
    cg_.setMaxIterations(maxit);
  }

  // Rebuilds W and A at positions x, y, z and factors A - dt W. Returns the number of movable
  // vertices left out because their faces have no area.
  std::uint64_t build(const Real* x, const Real* y, const Real* z, double dt) {
    const Index nv = m_.num_vertices(), nf = m_.num_faces();
    cot_.resize(3 * std::size_t(nf));
    farea_.resize(nf);
    w_.resize(m_.vv.size());
    wsum_.resize(nv);
    area_.resize(nv);
    tbb::parallel_for(tbb::blocked_range<Index>(0, nf, kGrain),
                      [&](const auto& r) { face_range(x, y, z, r.begin(), r.end()); });
    tbb::parallel_for(tbb::blocked_range<Index>(0, nv, kGrain),
                      [&](const auto& r) { vertex_range(r.begin(), r.end()); });
    // The moving set: movable and with area. Its pattern changes only when a ring's area
    // appears or vanishes, so the symbolic analysis is usually done once.
    Buffer<Index>& col = col_next_;  // reused: no allocation in later iterations
    col.resize(nv);
    Index n = 0;
    std::uint64_t left_out = 0;
    for (Index i = 0; i < nv; ++i) {
      const bool moving = !keep_[i] && area_[i] > 0;
      left_out += !keep_[i] && !moving;
      col[i] = moving ? n++ : kNone;
    }
    if (col != col_ || !have_pattern_) {
      col_.swap(col);
      n_ = n;
      build_pattern();
      have_pattern_ = true;
      analyzed_ = false;
    }
    fill_values(dt);
    if (n_ > 0) factor();
    return left_out;
  }

  // One step: solves (A - dt W) X' = A X for the moving vertices at current positions x, y, z
  // (the operator from the last build()), writes every vertex of o. Returns the number of moving
  // vertices kept because the solve failed or was not finite.
  std::uint64_t solve(const Real* x, const Real* y, const Real* z, double dt, Real* ox, Real* oy,
                      Real* oz) {
    const Index nv = m_.num_vertices();
    const Real* in[3] = {x, y, z};
    Real* out[3] = {ox, oy, oz};
    std::uint64_t bad = 0;
    if (n_ > 0) {
      // Right-hand side A X plus the known (kept) neighbours moved over: + dt w_ij X_j.
      // Members, resized only when the moving set changes: large fresh allocations would be
      // page-faulted in again every iteration.
      Eigen::MatrixXd& rhs = rhs_;
      Eigen::MatrixXd& guess = guess_;
      Eigen::MatrixXd& sol = sol_;
      rhs.resize(n_, 3), guess.resize(n_, 3), sol.resize(n_, 3);
      tbb::parallel_for(tbb::blocked_range<Index>(0, nv, kGrain), [&](const auto& r) {
        for (Index i = r.begin(); i < r.end(); ++i) {
          const Index c = col_[i];
          if (c == kNone) continue;
          for (int d = 0; d < 3; ++d) {
            double b = area_[i] * double(in[d][i]);
            for (Index s = m_.vv_offsets[i]; s < m_.vv_offsets[i + 1]; ++s) {
              const Index j = m_.vv[s];
              if (col_[j] == kNone) b += dt * w_[s] * double(in[d][j]);
            }
            rhs(c, d) = b;
            guess(c, d) = in[d][i];
          }
        }
      });
      bool ok = false;
      if (solver_ == McfSolver::ldlt) {
        if (ldlt_.info() == Eigen::Success) {
          sol = ldlt_.solve(rhs);
          ok = ldlt_.info() == Eigen::Success;
        }
      } else {
        for (int d = 0; d < 3; ++d) sol.col(d) = cg_.solveWithGuess(rhs.col(d), guess.col(d));
        ok = true;  // a capped CG run still returns its (finite-checked) iterate
      }
      if (!ok) sol = guess;  // keep every moving vertex this step
      bad = tbb::parallel_reduce(
          tbb::blocked_range<Index>(0, nv, kGrain), std::uint64_t(0),
          [&](const tbb::blocked_range<Index>& r, std::uint64_t acc) {
            for (Index i = r.begin(); i < r.end(); ++i) {
              const Index c = col_[i];
              Real v[3] = {x[i], y[i], z[i]};
              if (c != kNone) {
                const Real s[3] = {Real(sol(c, 0)), Real(sol(c, 1)), Real(sol(c, 2))};
                if (ok && std::isfinite(s[0]) && std::isfinite(s[1]) && std::isfinite(s[2]))
                  v[0] = s[0], v[1] = s[1], v[2] = s[2];
                else
                  ++acc;
              }
              ox[i] = v[0], oy[i] = v[1], oz[i] = v[2];
            }
            return acc;
          },
          [](std::uint64_t a, std::uint64_t b) { return a + b; });
    } else {
      for (int d = 0; d < 3; ++d) std::copy(in[d], in[d] + nv, out[d]);
    }
    return bad;
  }

 private:
  void face_range(const Real* x, const Real* y, const Real* z, Index b, Index e) {
    const Index* tri = m_.triangles.data();
    for (Index f = b; f < e; ++f) {
      const Index* t = tri + 3 * std::size_t(f);
      double p[3][3];
      for (int k = 0; k < 3; ++k) p[k][0] = x[t[k]], p[k][1] = y[t[k]], p[k][2] = z[t[k]];
      // Edge vectors from each corner k to the next two: u_k = p[k+1] - p[k], v_k = p[k+2] - p[k].
      double l2max = 0;
      double dots[3];
      double n2 = 0;
      for (int k = 0; k < 3; ++k) {
        const double* a = p[k];
        const double* bn = p[(k + 1) % 3];
        const double* bp = p[(k + 2) % 3];
        const double u[3] = {bn[0] - a[0], bn[1] - a[1], bn[2] - a[2]};
        const double v[3] = {bp[0] - a[0], bp[1] - a[1], bp[2] - a[2]};
        dots[k] = u[0] * v[0] + u[1] * v[1] + u[2] * v[2];
        l2max = std::max(l2max, u[0] * u[0] + u[1] * u[1] + u[2] * u[2]);
        if (k == 0) {
          const double c[3] = {u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2],
                               u[0] * v[1] - u[1] * v[0]};
          n2 = c[0] * c[0] + c[1] * c[1] + c[2] * c[2];
        }
      }
      const double twice_area = std::sqrt(n2);  // |u x v| is the same from every corner
      double* c = &cot_[3 * std::size_t(f)];
      if (!(twice_area > kDegenerate * l2max) || !std::isfinite(twice_area)) {
        c[0] = c[1] = c[2] = 0;
        farea_[f] = 0;
        continue;
      }
      // cot of the angle at corner k = (u . v) / |u x v|.
      for (int k = 0; k < 3; ++k) c[k] = dots[k] / twice_area;
      farea_[f] = 0.5 * twice_area;
    }
  }

  void vertex_range(Index b, Index e) {
    const Index* vf = m_.vf.data();
    const Index* slots = m_.vf_slots.data();
    for (Index i = b; i < e; ++i) {
      const Index s0 = m_.vv_offsets[i], s1 = m_.vv_offsets[i + 1];
      for (Index s = s0; s < s1; ++s) w_[s] = 0;
      double a = 0;
      for (Index p = m_.vf_offsets[i]; p < m_.vf_offsets[i + 1]; ++p) {
        const Index c = vf[p], f = c / 3, k = c % 3;
        const double* ct = &cot_[3 * std::size_t(f)];
        // Edge i-next is opposite the previous corner, edge i-prev opposite the next corner.
        w_[slots[2 * p]] += 0.5 * ct[(k + 2) % 3];
        w_[slots[2 * p + 1]] += 0.5 * ct[(k + 1) % 3];
        a += farea_[f];
      }
      double ws = 0;
      for (Index s = s0; s < s1; ++s) ws += w_[s];
      wsum_[i] = ws;
      area_[i] = a / 3;
    }
  }

  // Compressed column storage of the symmetric matrix over the moving vertices: column c holds
  // its moving neighbours and the diagonal, in increasing row order (the renumbering is
  // monotone, so the sorted ring stays sorted). entry_slot_ maps each stored entry to its vv
  // slot, or kNone for the diagonal.
  void build_pattern() {
    const Index nv = m_.num_vertices();
    std::vector<int> start(std::size_t(n_) + 1, 0);
    for (Index i = 0; i < nv; ++i) {
      const Index c = col_[i];
      if (c == kNone) continue;
      int cnt = 1;
      for (Index s = m_.vv_offsets[i]; s < m_.vv_offsets[i + 1]; ++s)
        cnt += col_[m_.vv[s]] != kNone;
      start[c + 1] = cnt;
    }
    for (std::size_t c = 1; c < start.size(); ++c) start[c] += start[c - 1];
    const int nnz = start.back();
    mat_ = SpMat(int(n_), int(n_));
    mat_.resizeNonZeros(nnz);
    std::copy(start.begin(), start.end(), mat_.outerIndexPtr());
    entry_slot_.resize(std::size_t(nnz));
    int* inner = mat_.innerIndexPtr();
    tbb::parallel_for(tbb::blocked_range<Index>(0, nv, kGrain), [&](const auto& r) {
      for (Index i = r.begin(); i < r.end(); ++i) {
        const Index c = col_[i];
        if (c == kNone) continue;
        int at = start[c];
        bool diag_done = false;
        for (Index s = m_.vv_offsets[i]; s < m_.vv_offsets[i + 1]; ++s) {
          const Index cj = col_[m_.vv[s]];
          if (cj == kNone) continue;
          if (!diag_done && cj > c) {
            inner[at] = int(c), entry_slot_[std::size_t(at)] = kNone, ++at;
            diag_done = true;
          }
          inner[at] = int(cj), entry_slot_[std::size_t(at)] = s, ++at;
        }
        if (!diag_done) inner[at] = int(c), entry_slot_[std::size_t(at)] = kNone;
      }
    });
    // The row a column's entries come from: needed to fill the diagonal values.
    entry_col_vertex_.assign(n_, 0);
    for (Index i = 0; i < nv; ++i)
      if (col_[i] != kNone) entry_col_vertex_[col_[i]] = i;
  }

  void fill_values(double dt) {
    double* val = mat_.valuePtr();
    const int* outer = mat_.outerIndexPtr();
    tbb::parallel_for(tbb::blocked_range<Index>(0, n_, kGrain), [&](const auto& r) {
      for (Index c = r.begin(); c < r.end(); ++c) {
        const Index i = entry_col_vertex_[c];
        for (int k = outer[c]; k < outer[c + 1]; ++k) {
          const Index s = entry_slot_[std::size_t(k)];
          val[k] = s == kNone ? area_[i] + dt * wsum_[i] : -dt * w_[s];
        }
      }
    });
  }

  void factor() {
    if (solver_ == McfSolver::ldlt) {
      if (!analyzed_) {
        ldlt_.analyzePattern(mat_);
        analyzed_ = true;
      }
      ldlt_.factorize(mat_);
    } else {
      cg_.compute(mat_);
    }
  }

  const MeshView& m_;
  const std::uint8_t* keep_;
  McfSolver solver_;
  Buffer<double> cot_, farea_;    // 3 #F, #F
  Buffer<double> w_;              // #E2 half cotangent sums per ring slot
  Buffer<double> wsum_, area_;    // #V
  Buffer<Index> col_;             // #V: column of a moving vertex, or kNone
  Buffer<Index> col_next_;        // #V: the same, being rebuilt
  Eigen::MatrixXd rhs_, guess_, sol_;  // #moving x 3
  Index n_ = 0;                        // moving vertices
  bool have_pattern_ = false, analyzed_ = false;
  SpMat mat_;
  Buffer<Index> entry_slot_;        // per stored entry
  Buffer<Index> entry_col_vertex_;  // per column: its vertex
  Eigen::SimplicialLDLT<SpMat, Eigen::Lower> ldlt_;
  Eigen::ConjugateGradient<SpMat, Eigen::Lower | Eigen::Upper> cg_;
};

}  // namespace

BaselineStats mcf_smooth(const MeshView& mesh, const McfParams& params, Span<Real> out_x,
                         Span<Real> out_y, Span<Real> out_z) {
  using clock = std::chrono::steady_clock;
  const auto t0 = clock::now();
  const char* who = "mcf_smooth";
  if (params.time_step)
    detail::check_positive(who, "time_step", *params.time_step);
  else
    detail::check_positive(who, "time_step_rel", params.time_step_rel);
  if (params.solver != McfSolver::ldlt && params.solver != McfSolver::cg)
    throw InvalidInput(std::string(who) + ": unknown solver " + std::to_string(int(params.solver)));
  detail::check_range(who, "cg_tolerance", params.cg_tolerance, 0, 1, true, true);
  if (params.cg_max_iterations < 1)
    throw InvalidInput(std::string(who) + ": cg_max_iterations must be >= 1, got " +
                       std::to_string(params.cg_max_iterations));
  detail::check_common(who, mesh, params.iterations, params);
  detail::check_outputs(who, mesh, out_x, out_y, out_z);

  BaselineStats st;
  const std::vector<std::uint8_t> keep_v = detail::keep_mask(mesh, params, st.fixed_vertices);
  st.mean_edge = mean_edge_length(mesh);
  const double dt =
      params.time_step ? *params.time_step : params.time_step_rel * st.mean_edge * st.mean_edge;
  // A relative step of a mesh without length is 0: the flow is the identity.
  const bool frozen = !(dt > 0 && std::isfinite(dt));
  McfSystem sys(mesh, keep_v.data(), params.solver, params.cg_tolerance, params.cg_max_iterations);
  std::uint64_t left_out = 0;  // movable vertices without area in the fixed operator
  detail::run_jacobi(
      mesh, params.iterations, params, out_x, out_y, out_z,
      [&](int k, const Real* x, const Real* y, const Real* z, Real* ox, Real* oy, Real* oz) {
        const Index nv = mesh.num_vertices();
        if (frozen) {
          std::copy(x, x + nv, ox), std::copy(y, y + nv, oy), std::copy(z, z + nv, oz);
          return std::uint64_t(nv - st.fixed_vertices);
        }
        if (params.update_operator || k == 0) left_out = sys.build(x, y, z, dt);
        return left_out + sys.solve(x, y, z, dt, ox, oy, oz);
      },
      t0, st);
  return st;
}

}  // namespace psm
