// The PSM smoother (engine/psm.hpp; paper eqs. 10, 13, 14, 15 as SPEC section 1): algebraic
// properties of the weights and the update, invariances, boundary and mask rules, feature
// preservation on a cube, determinism, degenerate input, and the fandisk quality figures.
#include "engine/psm.hpp"

#include "engine/curvature.hpp"
#include "engine/detail/psm_kernels.hpp"
#include "engine/detail/psm_robust_kernels.hpp"
#include "shapes.hpp"
#include "test_support.hpp"

#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <map>
#include <numbers>
#include <string>
#include <vector>

namespace {

using psm::Index;
using psm::Real;
using psm::SmoothParams;
namespace shapes = psm::shapes;

// ---- helpers -----------------------------------------------------------------------------------

struct Pos {
  std::vector<Real> x, y, z;
  explicit Pos(std::size_t n = 0) : x(n), y(n), z(n) {}
  std::size_t size() const { return x.size(); }
  bool operator==(const Pos& o) const {
    auto eq = [](const std::vector<Real>& a, const std::vector<Real>& b) {
      return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(Real)) == 0;
    };
    return eq(x, o.x) && eq(y, o.y) && eq(z, o.z);
  }
};

Pos positions(const psm::Mesh& m) {
  Pos p;
  p.x.assign(m.x.begin(), m.x.end());
  p.y.assign(m.y.begin(), m.y.end());
  p.z.assign(m.z.begin(), m.z.end());
  return p;
}

Pos run(const psm::Mesh& m, const SmoothParams& prm, psm::SmoothStats* st = nullptr) {
  Pos o(m.num_vertices());
  const psm::SmoothStats s = psm::smooth(psm::view(m), prm, o.x, o.y, o.z);
  if (st) *st = s;
  return o;
}

Pos run_reference(const psm::Mesh& m, const SmoothParams& prm) {
  Pos o(m.num_vertices());
  psm::detail::smooth_reference(psm::view(m), prm, o.x, o.y, o.z);
  return o;
}

psm::Mesh with_positions(const psm::Mesh& m, const Pos& p) {
  return psm::build_mesh(p.x, p.y, p.z, std::vector<Index>(m.triangles.begin(), m.triangles.end()));
}

bool all_finite(const Pos& p) {
  for (std::size_t i = 0; i < p.size(); ++i)
    if (!std::isfinite(p.x[i]) || !std::isfinite(p.y[i]) || !std::isfinite(p.z[i])) return false;
  return true;
}

using D3 = std::array<double, 3>;
D3 sub(D3 a, D3 b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }
D3 add(D3 a, D3 b) { return {a[0] + b[0], a[1] + b[1], a[2] + b[2]}; }
D3 mul(double s, D3 a) { return {s * a[0], s * a[1], s * a[2]}; }
double dot(D3 a, D3 b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
D3 cross(D3 a, D3 b) {
  return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}
double norm(D3 a) { return std::sqrt(dot(a, a)); }
D3 at(const Pos& p, Index i) { return {p.x[i], p.y[i], p.z[i]}; }

// Area vector (b - a) x (c - a) of each face: |.| = 2 area.
std::vector<D3> face_area_vectors(const std::vector<Index>& tri, const Pos& p) {
  std::vector<D3> n(tri.size() / 3);
  for (std::size_t f = 0; f < n.size(); ++f) {
    const D3 a = at(p, tri[3 * f]), b = at(p, tri[3 * f + 1]), c = at(p, tri[3 * f + 2]);
    n[f] = cross(sub(b, a), sub(c, a));
  }
  return n;
}

std::vector<Index> tris(const psm::Mesh& m) { return {m.triangles.begin(), m.triangles.end()}; }

double angle_deg(D3 a, D3 b) {
  const double c = dot(a, b) / (norm(a) * norm(b));
  return std::acos(std::clamp(c, -1.0, 1.0)) * 180.0 / std::numbers::pi;
}

// SPEC 3: mean over faces (matched by index) of the angle between the face normals.
double normal_error_deg(const std::vector<Index>& tri, const Pos& ref, const Pos& cand) {
  const auto a = face_area_vectors(tri, ref), b = face_area_vectors(tri, cand);
  double s = 0;
  for (std::size_t f = 0; f < a.size(); ++f) s += angle_deg(a[f], b[f]);
  return s / double(a.size());
}

// Area-weighted vertex normals (the noise direction of the project's noise protocol).
std::vector<D3> area_normals(const std::vector<Index>& tri, const Pos& p) {
  std::vector<D3> n(p.size(), D3{0, 0, 0});
  const auto fa = face_area_vectors(tri, p);
  for (std::size_t f = 0; f < fa.size(); ++f)
    for (int k = 0; k < 3; ++k) n[tri[3 * f + k]] = add(n[tri[3 * f + k]], fa[f]);
  for (auto& v : n) {
    const double l = norm(v);
    if (l > 0) v = mul(1 / l, v);
  }
  return n;
}

// Gaussian N(0, 1) as a pure function of (seed, i): Box-Muller on two hash values.
double gauss(std::uint64_t seed, std::uint64_t i) {
  const double u1 = 0.5 * (1.0 - shapes::hash_unit(seed, 2 * i));  // (0, 1]
  const double u2 = 0.5 * (1.0 + shapes::hash_unit(seed, 2 * i + 1));
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(2 * std::numbers::pi * u2);
}

Pos normal_noise(const std::vector<Index>& tri, const Pos& p, double sigma, std::uint64_t seed) {
  const auto n = area_normals(tri, p);
  Pos o = p;
  for (Index i = 0; i < p.size(); ++i) {
    const double g = sigma * gauss(seed, i);
    o.x[i] = Real(p.x[i] + g * n[i][0]);
    o.y[i] = Real(p.y[i] + g * n[i][1]);
    o.z[i] = Real(p.z[i] + g * n[i][2]);
  }
  return o;
}

// Closest distance from point q to triangle (a, b, c) (Voronoi regions of the vertices, edges
// and face, in double).
double point_triangle_distance(D3 q, D3 a, D3 b, D3 c) {
  const D3 ab = sub(b, a), ac = sub(c, a), ap = sub(q, a);
  const double d1 = dot(ab, ap), d2 = dot(ac, ap);
  if (d1 <= 0 && d2 <= 0) return norm(ap);
  const D3 bp = sub(q, b);
  const double d3 = dot(ab, bp), d4 = dot(ac, bp);
  if (d3 >= 0 && d4 <= d3) return norm(bp);
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) return norm(sub(q, add(a, mul(d1 / (d1 - d3), ab))));
  const D3 cp = sub(q, c);
  const double d5 = dot(ab, cp), d6 = dot(ac, cp);
  if (d6 >= 0 && d5 <= d6) return norm(cp);
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) return norm(sub(q, add(a, mul(d2 / (d2 - d6), ac))));
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0)
    return norm(sub(q, add(b, mul((d4 - d3) / ((d4 - d3) + (d5 - d6)), sub(c, b)))));
  const double den = 1.0 / (va + vb + vc);
  return norm(sub(q, add(a, add(mul(vb * den, ab), mul(vc * den, ac)))));
}

// Exact distance to a triangle set through a uniform grid of triangle bounding boxes, searched
// in growing shells of cells until no closer triangle can exist.
class Surface {
public:
  Surface(const std::vector<Index>& tri, const Pos& p, double cell) : tri_(tri), p_(p), h_(cell) {
    lo_ = {1e300, 1e300, 1e300};
    for (Index i = 0; i < p.size(); ++i)
      for (int d = 0; d < 3; ++d) lo_[d] = std::min(lo_[d], double(at(p, i)[d]));
    for (std::size_t f = 0; f < tri.size() / 3; ++f) {
      std::array<long, 3> a{}, b{};
      for (int d = 0; d < 3; ++d) {
        double mn = 1e300, mx = -1e300;
        for (int k = 0; k < 3; ++k) {
          const double v = at(p, tri[3 * f + k])[d];
          mn = std::min(mn, v), mx = std::max(mx, v);
        }
        a[d] = cell_of(mn, d), b[d] = cell_of(mx, d);
      }
      for (long i = a[0]; i <= b[0]; ++i)
        for (long j = a[1]; j <= b[1]; ++j)
          for (long k = a[2]; k <= b[2]; ++k) grid_[{i, j, k}].push_back(Index(f));
    }
  }
  double distance(D3 q) const {
    const std::array<long, 3> c{cell_of(q[0], 0), cell_of(q[1], 1), cell_of(q[2], 2)};
    double best = 1e300;
    for (long r = 0; r < 1000; ++r) {
      for (long i = -r; i <= r; ++i)
        for (long j = -r; j <= r; ++j)
          for (long k = -r; k <= r; ++k) {
            if (std::max({std::labs(i), std::labs(j), std::labs(k)}) != r) continue;
            auto it = grid_.find({c[0] + i, c[1] + j, c[2] + k});
            if (it == grid_.end()) continue;
            for (const Index f : it->second)
              best = std::min(best, point_triangle_distance(q, at(p_, tri_[3 * f]),
                                                            at(p_, tri_[3 * f + 1]),
                                                            at(p_, tri_[3 * f + 2])));
          }
      if (best <= double(r) * h_) break;  // every unvisited cell is farther than r cells
    }
    return best;
  }

private:
  long cell_of(double v, int d) const { return long(std::floor((v - lo_[d]) / h_)); }
  const std::vector<Index>& tri_;
  const Pos& p_;
  double h_;
  D3 lo_;
  std::map<std::array<long, 3>, std::vector<Index>> grid_;
};

// SPEC 3: Ev = sqrt(sum A(v) d(v)^2 / sum A(v)), A(v) the area of the candidate's faces at v.
double ev(const std::vector<Index>& tri, const Surface& clean, const Pos& cand) {
  std::vector<double> area(cand.size(), 0.0);
  const auto fa = face_area_vectors(tri, cand);
  for (std::size_t f = 0; f < fa.size(); ++f)
    for (int k = 0; k < 3; ++k) area[tri[3 * f + k]] += norm(fa[f]) / 6;
  double num = 0, den = 0;
  for (Index i = 0; i < cand.size(); ++i) {
    if (area[i] == 0) continue;
    const double d = clean.distance(at(cand, i));
    num += area[i] * d * d;
    den += area[i];
  }
  return std::sqrt(num / den);
}

// Binary little-endian PLY of ../shared/data (format fixed by data/README.md): float x y z,
// then `uchar int` index lists of length 3.
bool read_data_ply(const std::string& path, Pos& p, std::vector<Index>& tri) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return false;
  std::string line;
  std::size_t nv = 0, nf = 0;
  while (std::getline(in, line) && line != "end_header") {
    if (line.rfind("element vertex ", 0) == 0) nv = std::stoul(line.substr(15));
    if (line.rfind("element face ", 0) == 0) nf = std::stoul(line.substr(13));
  }
  p = Pos(nv);
  for (std::size_t i = 0; i < nv; ++i) {
    float v[3];
    in.read(reinterpret_cast<char*>(v), sizeof v);
    p.x[i] = v[0], p.y[i] = v[1], p.z[i] = v[2];
  }
  tri.resize(3 * nf);
  for (std::size_t f = 0; f < nf; ++f) {
    unsigned char n = 0;
    std::int32_t idx[3];
    in.read(reinterpret_cast<char*>(&n), 1);
    in.read(reinterpret_cast<char*>(idx), sizeof idx);
    if (n != 3) return false;
    for (int k = 0; k < 3; ++k) tri[3 * f + k] = Index(idx[k]);
  }
  return bool(in);
}

// Uniform Laplacian (SPEC 4 baseline): v += l (mean(ring) - v), Jacobi.
Pos laplacian(const psm::Mesh& m, int iterations, double l = 0.5) {
  Pos cur = positions(m), nxt = cur;
  for (int it = 0; it < iterations; ++it) {
    for (Index i = 0; i < m.num_vertices(); ++i) {
      D3 s{0, 0, 0};
      const Index b = m.vv_offsets[i], e = m.vv_offsets[i + 1];
      for (Index k = b; k < e; ++k) s = add(s, at(cur, m.vv[k]));
      const D3 v = at(cur, i), mean = mul(1.0 / (e - b), s);
      const D3 o = add(v, mul(l, sub(mean, v)));
      nxt.x[i] = Real(o[0]), nxt.y[i] = Real(o[1]), nxt.z[i] = Real(o[2]);
    }
    std::swap(cur, nxt);
  }
  return cur;
}

shapes::Soup noisy_torus(int nu, int nv, double amp, std::uint64_t seed = 5) {
  shapes::Soup s = shapes::torus(1.0, 0.4, nu, nv);
  shapes::jitter(s, amp, seed);
  return s;
}

double mean_edge(const psm::Mesh& m) { return psm::mean_edge_length(psm::view(m)); }

// ---- weights and the update ------------------------------------------------------------------

// The update's packed positions (detail::pack_range, four at a time plus a scalar tail): each
// vertex of the range becomes (x, y, z, 1), in place, and nothing outside the range is written.
// Ranges of every start and length mod 4 over a 23-vertex array.
TEST(PsmKernels, PackRangeIsTheInputPaddedWithOne) {
  const std::size_t n = 23;
  Pos p(n);
  for (std::size_t i = 0; i < n; ++i)
    p.x[i] = Real(i) + 0.25f, p.y[i] = -Real(i) * 3, p.z[i] = Real(100 + i);
  const psm::detail::Coords c{p.x.data(), p.y.data(), p.z.data()};
  for (const bool stream : {false, true})  // ordinary and non-temporal stores
    for (Index b = 0; b < 4; ++b)
      for (Index e = b; e <= Index(n); e += 3) {
        std::vector<psm::detail::Point4> out(n, psm::detail::Point4{-7, -7, -7, -7});
        psm::detail::pack_range(c, b, e, out.data(), stream);
        for (Index i = 0; i < Index(n); ++i) {
          const psm::detail::Point4& q = out[i];
          if (i >= b && i < e) {
            EXPECT_TRUE(q.x == p.x[i] && q.y == p.y[i] && q.z == p.z[i] && q.w == 1.0f)
                << "range [" << b << ", " << e << ") vertex " << i;
          } else {
            EXPECT_TRUE(q.x == -7 && q.y == -7 && q.z == -7 && q.w == -7)
                << "range [" << b << ", " << e << ") wrote vertex " << i;
          }
        }
      }
}

// The update kernel keeps a vertex whose result is not finite (an offset that overflows to inf
// makes its weight 0 and w d = 0 * inf = NaN): update_range copies both ends of such an edge
// and moves the rest to finite positions; the robust variant's kernel also counts them and gives
// them self weight 1 and zero slot weights. Explicit inputs: an identity metric, unit alphas.
TEST(PsmKernels, UpdateKeepsAVertexWhoseResultIsNotFinite) {
  const psm::Mesh m = shapes::mesh(shapes::icosphere(1));
  const psm::MeshView v = psm::view(m);
  const Index nv = m.num_vertices();
  const Index far = m.vv[m.vv_offsets[0]];  // a neighbour of vertex 0
  Pos p(nv);
  for (Index i = 0; i < nv; ++i) p.x[i] = m.x[i], p.y[i] = m.y[i], p.z[i] = m.z[i];
  p.x[0] = 3e38f, p.x[far] = -3e38f;  // their difference overflows
  std::vector<psm::detail::Point4> packed(nv);
  psm::detail::pack_range({p.x.data(), p.y.data(), p.z.data()}, 0, nv, packed.data(), false);
  psm::detail::VertexMetric vm{};
  vm.m[0] = vm.m[3] = vm.m[5] = 1, vm.alpha = 1, vm.keep = 0;
  const std::vector<psm::detail::VertexMetric> metric(nv, vm);
  psm::detail::StepConsts c;
  for (const bool robust : {false, true}) {
    std::vector<Real> alpha(m.vv.size(), 1.0f), w_self(nv, -1.0f);
    Pos o(nv);
    std::vector<psm::detail::Point4> po(nv);
    Index bad = 0;
    if (robust)
      bad = psm::detail::robust_update_range(v, c, metric.data(), alpha.data(), w_self.data(),
                                             packed.data(), 0, nv, o.x.data(), o.y.data(),
                                             o.z.data(), po.data());
    else
      psm::detail::update_range(v, c, metric.data(), alpha.data(), packed.data(), 0, nv,
                                o.x.data(), o.y.data(), o.z.data());
    for (Index i = 0; i < nv; ++i) {
      ASSERT_TRUE(std::isfinite(o.x[i]) && std::isfinite(o.y[i]) && std::isfinite(o.z[i]))
          << "robust " << robust << " vertex " << i;
      if (robust) {  // the packed copy of the result, for the back step
        EXPECT_TRUE(po[i].x == o.x[i] && po[i].y == o.y[i] && po[i].z == o.z[i] && po[i].w == 1)
            << i;
      }
      if (i == 0 || i == far) {
        EXPECT_TRUE(o.x[i] == p.x[i] && o.y[i] == p.y[i] && o.z[i] == p.z[i]) << i;
        if (robust) {
          EXPECT_EQ(w_self[i], 1.0f) << i;
          for (Index k = m.vv_offsets[i]; k < m.vv_offsets[i + 1]; ++k) {
            EXPECT_EQ(alpha[k], 0) << i;
          }
        }
      }
    }
    if (robust) {
      EXPECT_EQ(bad, 2u);
    }
  }
}

// A jittered icosphere (642 vertices) for the kernel tests, and a copy of its positions.
psm::Mesh jittered_sphere(std::uint64_t seed) {
  shapes::Soup s = shapes::icosphere(3);
  shapes::jitter(s, 0.01, seed);
  return shapes::mesh(std::move(s));
}
Pos positions_of(const psm::Mesh& m) {
  Pos p(m.num_vertices());
  for (Index i = 0; i < m.num_vertices(); ++i) p.x[i] = m.x[i], p.y[i] = m.y[i], p.z[i] = m.z[i];
  return p;
}

// A jittered icosphere with two fans after it, their centres at vertices 642 and 663: rings of
// 20 and 600 slots, longer than the update's lanes take (the first runs by itself, the second in
// two pieces), inside a lane block (642 = 40 * 16 + 2); and an isolated vertex last.
psm::Mesh sphere_with_fans(std::uint64_t seed) {
  shapes::Soup s = shapes::icosphere(3);
  shapes::jitter(s, 0.01, seed);
  for (const int n : {20, 600}) {
    const double x0 = n < 100 ? 3.0 : 6.0;
    const Index centre = s.add(x0, 0, 0);
    const Index r0 = s.num_vertices();
    for (int k = 0; k < n; ++k) {
      const double a = 2 * std::numbers::pi * k / n;
      s.add(x0 + std::cos(a), std::sin(a), 0.1 * shapes::hash_unit(seed, std::uint64_t(k)));
    }
    for (int k = 0; k < n; ++k) s.face(centre, r0 + Index(k), r0 + Index((k + 1) % n));
  }
  s.add(9, 0, 0);  // isolated, last: a lane whose ring has no slot
  return shapes::mesh(std::move(s));
}

// What update_range and robust_update_range compute, written per vertex: the closed-ring sums
// start at (alpha_i; 0, 0, 0) and add w_k (1, d_k) in slot order, w_k = alpha_k exp_neg(q),
// q = d_s^T M d_s (squared for kernel paper), d_s = s d; o = v + sum / sum_w where finite (and,
// robust, 1 / sum_w finite), else v. Robust also gives the normalised weights w_k / sum_w and
// alpha_i / sum_w, or 0 and 1 for a vertex that does not move, and counts the vertices kept for
// a non-finite result.
struct ScalarUpdate {
  Pos o;
  std::vector<Real> w;
  std::vector<float> self;
  std::vector<char> bad_at;  // kept for a non-finite result
};
ScalarUpdate scalar_update(const psm::Mesh& m, const Pos& p,
                           const std::vector<psm::detail::VertexMetric>& metric,
                           const std::vector<Real>& alpha, const psm::detail::StepConsts& c,
                           bool robust) {
  const Index nv = m.num_vertices();
  ScalarUpdate r{Pos(nv), std::vector<Real>(m.vv.size(), 0.0f), std::vector<float>(nv, 1.0f),
                 std::vector<char>(nv, 0)};
  const bool paper = c.paper_kernel && !robust;
  for (Index i = 0; i < nv; ++i) {
    float want[3] = {p.x[i], p.y[i], p.z[i]};
    if (!metric[i].keep) {
      const float* M = metric[i].m;
      float sw = metric[i].alpha, sx = 0, sy = 0, sz = 0;
      std::vector<float> wk;
      for (Index k = m.vv_offsets[i]; k < m.vv_offsets[i + 1]; ++k) {
        const Index j = m.vv[k];
        const float dx = p.x[j] - p.x[i], dy = p.y[j] - p.y[i], dz = p.z[j] - p.z[i];
        const float x = dx * c.s, y = dy * c.s, z = dz * c.s;
        float q = x * (M[0] * x + M[1] * y + M[2] * z) + y * (M[1] * x + M[3] * y + M[4] * z) +
                  z * (M[2] * x + M[4] * y + M[5] * z);
        if (paper) q = q * q;
        const float w = alpha[k] * psm::detail::exp_neg(q);
        wk.push_back(w);
        sw += w, sx += w * dx, sy += w * dy, sz += w * dz;
      }
      const float inv = 1.0f / sw;
      const float t[3] = {p.x[i] + sx * inv, p.y[i] + sy * inv, p.z[i] + sz * inv};
      if (std::isfinite(t[0]) && std::isfinite(t[1]) && std::isfinite(t[2]) &&
          (!robust || std::isfinite(inv))) {
        std::copy(t, t + 3, want);
        for (std::size_t u = 0; u < wk.size(); ++u) r.w[m.vv_offsets[i] + u] = wk[u] * inv;
        r.self[i] = metric[i].alpha * inv;
      } else {
        r.bad_at[i] = 1;
      }
    }
    r.o.x[i] = want[0], r.o.y[i] = want[1], r.o.z[i] = want[2];
  }
  return r;
}

bool same_bits(float a, float b) {
  return std::memcmp(&a, &b, sizeof a) == 0;
}

// The update kernels (16 vertices per lane block, a long ring by itself; packed gather) against
// their scalar form, bit for bit: every vertex of a sphere with two long-ring fans, the range
// cut into pieces that start and end inside lane blocks and next to the long rings. Metrics and
// alphas differ per vertex, one vertex is kept, and the overflowing offset is in y (the finite
// check must see every coordinate).
TEST(PsmKernels, UpdateIsItsScalarForm) {
  const psm::Mesh m = sphere_with_fans(8);
  const psm::MeshView v = psm::view(m);
  const Index nv = m.num_vertices();
  ASSERT_EQ(m.vv_offsets[643] - m.vv_offsets[642], 20u);
  ASSERT_EQ(m.vv_offsets[664] - m.vv_offsets[663], 600u);
  Pos p = positions_of(m);
  const Index far = m.vv[m.vv_offsets[9]];
  p.y[9] = 3e38f, p.y[far] = -3e38f;  // their offsets overflow in y
  std::vector<psm::detail::Point4> packed(nv);
  psm::detail::pack_range({p.x.data(), p.y.data(), p.z.data()}, 0, nv, packed.data(), false);
  std::vector<psm::detail::VertexMetric> metric(nv);
  for (Index i = 0; i < nv; ++i) {
    psm::detail::VertexMetric& vm = metric[i];
    const float mi[6] = {1.0f + 0.3f * float(i % 5), 0.1f * (float(i % 3) - 1), 0.05f, 1.2f, -0.07f,
                         0.9f + 0.1f * float(i % 4)};
    std::copy(mi, mi + 6, vm.m);
    // At the overflowing pair, off-diagonal signs that make each term of q +inf across their
    // edge (no inf - inf): w = 0 there, so only the y sum is NaN (0 * inf).
    if (i == 9 || i == far) {
      vm.m[1] = p.x[far] > p.x[9] ? -0.1f : 0.1f;
      vm.m[4] = p.z[far] > p.z[9] ? -0.1f : 0.1f;
    }
    vm.alpha = 0.5f + 0.01f * float(i % 9);
    vm.keep = i == 17 || i == 641;  // 641: in the partial block before the first long ring
  }
  std::vector<Real> alpha(m.vv.size());
  for (std::size_t k = 0; k < alpha.size(); ++k) alpha[k] = 0.2f + 0.03f * float(k % 11);
  const std::vector<Index> cuts = {0, 5, 37, 642, 643, 651, 663, 664, 700, nv - 3, nv};
  // Each range into outputs filled with a sentinel: inside it the scalar form, outside it
  // nothing written (the robust slot weights outside keep the alphas they started as). The whole
  // range [0, nv) as one call too: lane blocks there end before each long ring (640-641, 659-662).
  std::vector<std::pair<Index, Index>> ranges = {{0, nv}};
  for (std::size_t q = 0; q + 1 < cuts.size(); ++q) ranges.emplace_back(cuts[q], cuts[q + 1]);
  const float sentinel = std::bit_cast<float>(0x7fc0beefu);  // a NaN no kernel writes
  int moved = 0;
  struct Run {
    bool paper;
    float s;
    bool robust;  // always kernel heat
  };
  // s = 1: only the pair's own edge overflows (q = +inf on their other edges); s = 4 scales.
  for (const Run run : {Run{false, 1, false}, Run{true, 1, false}, Run{false, 4, false},
                        Run{true, 4, false}, Run{false, 1, true}, Run{false, 4, true}}) {
    psm::detail::StepConsts c;
    c.s = run.s;
    c.paper_kernel = run.paper;
    const ScalarUpdate want = scalar_update(m, p, metric, alpha, c, run.robust);
    for (const auto& [b, e] : ranges) {
      const std::string where = "paper " + std::to_string(run.paper) + " s " +
                                std::to_string(run.s) + " robust " + std::to_string(run.robust) +
                                " range [" + std::to_string(b) + ", " + std::to_string(e) + ")";
      Pos o(nv);
      std::fill(o.x.begin(), o.x.end(), sentinel);
      std::fill(o.y.begin(), o.y.end(), sentinel);
      std::fill(o.z.begin(), o.z.end(), sentinel);
      std::vector<Real> w = alpha;  // robust: overwritten with the normalised weights
      std::vector<float> self(nv, sentinel);
      std::vector<psm::detail::Point4> po(nv, psm::detail::Point4{sentinel, sentinel, sentinel,
                                                                  sentinel});
      Index bad = 0;
      if (run.robust)
        bad = psm::detail::robust_update_range(v, c, metric.data(), w.data(), self.data(),
                                               packed.data(), b, e, o.x.data(), o.y.data(),
                                               o.z.data(), po.data());
      else
        psm::detail::update_range(v, c, metric.data(), alpha.data(), packed.data(), b, e,
                                  o.x.data(), o.y.data(), o.z.data());
      Index want_bad = 0;
      for (Index i = 0; i < nv; ++i) {
        const bool in = i >= b && i < e;
        const float rx = in ? want.o.x[i] : sentinel, ry = in ? want.o.y[i] : sentinel,
                    rz = in ? want.o.z[i] : sentinel;
        EXPECT_TRUE(same_bits(o.x[i], rx) && same_bits(o.y[i], ry) && same_bits(o.z[i], rz))
            << where << " vertex " << i;
        if (in) moved += !(o.x[i] == p.x[i] && o.y[i] == p.y[i] && o.z[i] == p.z[i]);
        if (!run.robust) continue;
        want_bad += in && want.bad_at[i];
        EXPECT_TRUE(same_bits(self[i], in ? want.self[i] : sentinel)) << where << " vertex " << i;
        const psm::detail::Point4 pw = in ? psm::detail::Point4{o.x[i], o.y[i], o.z[i], 1.0f}
                                          : psm::detail::Point4{sentinel, sentinel, sentinel,
                                                                sentinel};
        EXPECT_EQ(std::memcmp(&po[i], &pw, sizeof pw), 0) << where << " vertex " << i;
        for (Index k = m.vv_offsets[i]; k < m.vv_offsets[i + 1]; ++k) {
          EXPECT_TRUE(same_bits(w[k], in ? want.w[k] : alpha[k])) << where << " slot " << k;
        }
      }
      if (run.robust) {
        EXPECT_EQ(bad, want_bad) << where;
        if (b == 0 && e == nv && run.s == 1) {
          EXPECT_EQ(bad, 2u) << where;  // the overflowing pair (s = 4 spreads the overflow)
        }
      }
    }
  }
  EXPECT_GT(moved, 11 * int(nv));  // most vertices moved in every run and range
}

// The back step kernel (Variant::robust and the risk tracker) over packed points: bitwise the
// scalar form o_i = p_i + mu sum_j w_ij (p_j - p_i), each coordinate summed in slot order, with
// its packed copy (x, y, z, 1); a vertex whose result is not finite keeps its position.
TEST(PsmKernels, BackStepIsItsScalarForm) {
  const psm::Mesh m = jittered_sphere(4);
  const psm::MeshView v = psm::view(m);
  const Index nv = m.num_vertices();
  Pos p = positions_of(m);
  const Index far = m.vv[m.vv_offsets[5]];
  p.x[5] = 3e38f, p.x[far] = -3e38f;  // their offsets overflow: both keep their positions
  std::vector<Real> w(m.vv.size());
  for (std::size_t k = 0; k < w.size(); ++k) w[k] = 0.05f + 0.1f * float(k % 7) / 7;
  std::vector<psm::detail::Point4> packed(nv), po(nv);
  psm::detail::pack_range({p.x.data(), p.y.data(), p.z.data()}, 0, nv, packed.data(), false);
  const float mu = -0.53f;
  Pos o(nv);
  psm::detail::back_step_range(v, mu, w.data(), packed.data(), 0, nv, o.x.data(), o.y.data(),
                               o.z.data(), po.data());
  for (Index i = 0; i < nv; ++i) {
    float sx = 0, sy = 0, sz = 0;
    for (Index k = m.vv_offsets[i]; k < m.vv_offsets[i + 1]; ++k) {
      const Index j = m.vv[k];
      sx += w[k] * (p.x[j] - p.x[i]), sy += w[k] * (p.y[j] - p.y[i]), sz += w[k] * (p.z[j] - p.z[i]);
    }
    const float tx = p.x[i] + mu * sx, ty = p.y[i] + mu * sy, tz = p.z[i] + mu * sz;
    const bool ok = std::isfinite(tx) && std::isfinite(ty) && std::isfinite(tz);
    const float want[3] = {ok ? tx : p.x[i], ok ? ty : p.y[i], ok ? tz : p.z[i]};
    const float have[3] = {o.x[i], o.y[i], o.z[i]};
    EXPECT_EQ(std::memcmp(want, have, sizeof want), 0) << i;
    EXPECT_TRUE(po[i].x == o.x[i] && po[i].y == o.y[i] && po[i].z == o.z[i] && po[i].w == 1) << i;
    if (i == 5 || i == far) {
      EXPECT_EQ(o.x[i], p.x[i]) << i;
    }
  }
}

// eq. 13: normalised weights are >= 0 with a positive self weight and sum to 1; on a smooth
// surface every weight is > 0 (no underflow across an edge without a feature).
TEST(PsmWeights, PositiveAndSumToOne) {
  const psm::Mesh cube = shapes::mesh([] {
    shapes::Soup s = shapes::cube(10);
    shapes::jitter(s, 0.02, 9);
    return s;
  }());
  const psm::Mesh sphere = shapes::mesh(shapes::icosphere(3));
  for (const psm::Mesh* m : {&cube, &sphere}) {
    const psm::RingWeights w = psm::ring_weights(psm::view(*m), SmoothParams{});
    for (Index i = 0; i < m->num_vertices(); ++i) {
      double s = w.self[i];
      EXPECT_GT(w.self[i], 0) << i;
      for (Index k = m->vv_offsets[i]; k < m->vv_offsets[i + 1]; ++k) {
        EXPECT_GE(w.neighbor[k], 0);
        if (m == &sphere) {
          EXPECT_GT(w.neighbor[k], 0);
        }
        s += w.neighbor[k];
      }
      EXPECT_NEAR(s, 1.0, 1e-6) << i;
    }
  }
}

// One step commutes with translations to the last bits: the curvature, the metric and the update
// (v_i plus normalised weights times differences, eq. 14) read differences only, so translating
// the mesh by c translates the result by c. Coordinates on a grid of 2^-12, so x + c is exact and
// every difference the step forms is the same; what is left is the rounding of the result at
// the magnitude of c (a result scaled by 1 + 1e-6 about the origin fails).
TEST(PsmWeights, TheUpdateIsTranslationInvariant) {
  shapes::Soup s = shapes::icosphere(3);
  shapes::jitter(s, 0.03, 5);
  for (auto* c : {&s.x, &s.y, &s.z})
    for (Real& v : *c) v = Real(std::round(double(v) * 4096) / 4096);
  const psm::Mesh m = shapes::mesh(s);
  const double shift = 64;
  shapes::Soup t = s;
  for (auto* c : {&t.x, &t.y, &t.z})
    for (Real& v : *c) v = Real(double(v) + shift);
  const psm::Mesh mt = shapes::mesh(t);
  for (const psm::Variant variant : {psm::Variant::paper, psm::Variant::robust}) {
    SmoothParams p;
    p.variant = variant;
    p.iterations = 1;
    p.stop = psm::StopRule::none;
    p.lambda_factor = 0;
    p.normal_filter_max = 0;
    const Pos a = run(m, p), b = run(mt, p);
    double worst = 0, moved = 0;
    for (Index i = 0; i < m.num_vertices(); ++i) {
      worst = std::max({worst, std::abs(double(b.x[i]) - shift - a.x[i]),
                        std::abs(double(b.y[i]) - shift - a.y[i]),
                        std::abs(double(b.z[i]) - shift - a.z[i])});
      moved = std::max(moved, std::abs(double(a.x[i]) - m.x[i]));
    }
    EXPECT_GT(moved, 1e-3) << int(variant);
    EXPECT_LE(worst, 2 * std::ldexp(1.0, -17)) << int(variant);  // 2 ulp at 64
  }
}

// eq. 14: the new position is the convex combination sum_j w_ij v_j of the closed ring (checked
// against ring_weights) and lies inside the ring's bounding box.
TEST(PsmUpdate, ConvexCombinationOfTheRing) {
  shapes::Soup s = shapes::cube(10);
  shapes::jitter(s, 0.03, 4);
  const psm::Mesh m = shapes::mesh(std::move(s));
  SmoothParams p;
  p.iterations = 1;
  const Pos in = positions(m), out = run(m, p);
  const psm::RingWeights w = psm::ring_weights(psm::view(m), p);
  const double e = mean_edge(m);
  int moved = 0;
  for (Index i = 0; i < m.num_vertices(); ++i) {
    D3 lo = at(in, i), hi = lo, comb = mul(w.self[i], at(in, i));
    for (Index k = m.vv_offsets[i]; k < m.vv_offsets[i + 1]; ++k) {
      const D3 v = at(in, m.vv[k]);
      comb = add(comb, mul(w.neighbor[k], v));
      for (int d = 0; d < 3; ++d) lo[d] = std::min(lo[d], v[d]), hi[d] = std::max(hi[d], v[d]);
    }
    const D3 o = at(out, i);
    moved += o != at(in, i);
    for (int d = 0; d < 3; ++d) {
      EXPECT_GE(o[d], lo[d] - 1e-6 * e) << i;
      EXPECT_LE(o[d], hi[d] + 1e-6 * e) << i;
    }
    EXPECT_LT(norm(sub(o, comb)), 1e-5 * e) << i;
  }
  EXPECT_GT(moved, int(m.num_vertices()) / 2);
}

// tau -> 0: every neighbour weight underflows to 0 next to the self weight: nothing moves.
TEST(PsmUpdate, TauToZeroIsTheIdentity) {
  const psm::Mesh m = shapes::mesh(noisy_torus(48, 24, 0.02));
  SmoothParams p;
  p.tau = 1e-30;
  EXPECT_TRUE(run(m, p) == positions(m));
}

TEST(PsmUpdate, ZeroIterationsIsTheIdentity) {
  const psm::Mesh m = shapes::mesh(noisy_torus(48, 24, 0.02));
  SmoothParams p;
  p.iterations = 0;
  psm::SmoothStats st;
  EXPECT_TRUE(run(m, p, &st) == positions(m));
  EXPECT_EQ(st.iterations_run, 0);
  EXPECT_EQ(st.max_displacement, 0);
}

// tau, lambda -> infinity: G = 1 and exp(...) = 1, so w_ij = alpha_j / sum_l alpha_l. With the
// alphas of eq. 10, every face at v_i adds |S|/3 to alpha_i and to the two other corners' alpha_j,
// so sum_j alpha_j = 2 alpha_i and
//   v' = (alpha_i v_i + sum_j alpha_j v_j) / (3 alpha_i) = v_i + 2/3 (u_i - v_i),
// u_i = sum_j alpha_j v_j / sum_j alpha_j the area-weighted umbrella: a step of exactly 2/3, self
// weight exactly 1/3. Computed here from the triangles, in double, independently of the engine.
TEST(PsmUpdate, LargeTauAndLambdaGiveTheUmbrellaStepOfTwoThirds) {
  const psm::Mesh m = shapes::mesh(noisy_torus(40, 20, 0.03));
  SmoothParams p;
  p.tau = 1e30;
  p.lambda = 1e30;
  p.iterations = 1;
  const Pos in = positions(m), out = run(m, p);
  const std::vector<Index> tri = tris(m);
  std::vector<double> ai(m.num_vertices(), 0.0);
  std::vector<std::map<Index, double>> aj(m.num_vertices());
  const auto fa = face_area_vectors(tri, in);
  for (std::size_t f = 0; f < fa.size(); ++f) {
    const double a3 = norm(fa[f]) / 6;  // |S| / 3
    for (int k = 0; k < 3; ++k) {
      const Index i = tri[3 * f + k];
      ai[i] += a3;
      aj[i][tri[3 * f + (k + 1) % 3]] += a3;
      aj[i][tri[3 * f + (k + 2) % 3]] += a3;
    }
  }
  const psm::RingWeights w = psm::ring_weights(psm::view(m), p);
  const double e = mean_edge(m);
  double worst = 0;
  for (Index i = 0; i < m.num_vertices(); ++i) {
    double sa = 0;
    D3 u{0, 0, 0};
    for (const auto& [j, a] : aj[i]) sa += a, u = add(u, mul(a, at(in, j)));
    EXPECT_NEAR(sa, 2 * ai[i], 1e-12 * ai[i]);
    u = mul(1 / sa, u);
    const D3 expect = add(at(in, i), mul(2.0 / 3.0, sub(u, at(in, i))));
    worst = std::max(worst, norm(sub(at(out, i), expect)) / e);
    EXPECT_NEAR(w.self[i], 1.0 / 3.0, 1e-6);
  }
  std::printf("[ umbrella ] max |psm - umbrella step 2/3| = %.3g e\n", worst);
  EXPECT_LT(worst, 1e-5);
}

// ---- geometry: planes, invariances ----------------------------------------------------------

// A plane stays a plane: in-plane jitter leaves z = 0 exactly; a tilted plane stays in its plane;
// out-of-plane noise is reduced.
TEST(PsmGeometry, NoisyPlaneBecomesFlatterAndStaysInItsPlane) {
  const int n = 30;
  shapes::Soup s = shapes::plane(n);
  for (Index i = 0; i < s.num_vertices(); ++i) {
    s.x[i] += Real(0.25 / n * shapes::hash_unit(3, 2 * i));
    s.y[i] += Real(0.25 / n * shapes::hash_unit(3, 2 * i + 1));
  }
  {
    const psm::Mesh m = shapes::mesh(s);
    const Pos o = run(m, SmoothParams{});
    for (Index i = 0; i < m.num_vertices(); ++i) EXPECT_EQ(o.z[i], 0.0f) << i;
  }
  {  // tilted: z = 0.3 x - 0.2 y
    shapes::Soup t = s;
    for (Index i = 0; i < t.num_vertices(); ++i) t.z[i] = Real(0.3 * t.x[i] - 0.2 * t.y[i]);
    const psm::Mesh m = shapes::mesh(t);
    const Pos o = run(m, SmoothParams{});
    double worst = 0;
    for (Index i = 0; i < m.num_vertices(); ++i)
      worst = std::max(worst, std::abs(o.z[i] - (0.3 * o.x[i] - 0.2 * o.y[i])));
    EXPECT_LT(worst, 1e-6);
  }
  {  // out-of-plane noise: the RMS height of interior vertices drops
    shapes::Soup t = shapes::plane(n);
    for (Index i = 0; i < t.num_vertices(); ++i) t.z[i] = Real(0.2 / n * gauss(8, i));
    const psm::Mesh m = shapes::mesh(t);
    const Pos o = run(m, SmoothParams{});
    double before = 0, after = 0;
    for (Index i = 0; i < m.num_vertices(); ++i) {
      if (m.vertex_flags[i] & psm::kBoundary) continue;
      before += double(t.z[i]) * t.z[i];
      after += double(o.z[i]) * o.z[i];
    }
    std::printf("[ noisy plane ] RMS height ratio after/before = %.3f\n", std::sqrt(after / before));
    EXPECT_LT(after, 0.1 * before);
  }
}

Pos transform(const Pos& p, double s, const double R[3][3], D3 t) {
  Pos o(p.size());
  for (Index i = 0; i < p.size(); ++i) {
    const D3 v = at(p, i);
    D3 w{};
    for (int r = 0; r < 3; ++r) w[r] = s * (R[r][0] * v[0] + R[r][1] * v[1] + R[r][2] * v[2]) + t[r];
    o.x[i] = Real(w[0]), o.y[i] = Real(w[1]), o.z[i] = Real(w[2]);
  }
  return o;
}

// The defaults, and the paper's variant with its kernel (tau_rel scales with e^4 there).
std::vector<std::pair<const char*, SmoothParams>> scaling_params() {
  SmoothParams paper;
  paper.variant = psm::Variant::paper;
  paper.kernel = psm::Kernel::paper;
  return {{"defaults", SmoothParams{}}, {"paper kernel", paper}};
}

// Smoothing commutes with rigid motions and uniform scaling (relative units): T(smooth(x)) =
// smooth(T(x)) up to float rounding, measured relative to the mean edge length.

TEST(PsmGeometry, CommutesWithRigidMotionsAndScaling) {
  shapes::Soup s = shapes::cube(12);
  shapes::jitter(s, 0.02, 21);
  const psm::Mesh m = shapes::mesh(std::move(s));
  for (const auto& [label, prm] : scaling_params()) {
    SCOPED_TRACE(label);
    psm::SmoothStats st0;
    const Pos in = positions(m), out = run(m, prm, &st0);
    const double e = mean_edge(m);
    const double e2 = e * e;
    // The absolute parameters the relative ones stand for (SPEC 1).
    EXPECT_DOUBLE_EQ(st0.tau, prm.tau_rel * (prm.kernel == psm::Kernel::paper ? e2 * e2 : e2));
    EXPECT_DOUBLE_EQ(st0.lambda, prm.lambda_rel / e);
    const double a = 0.7, b = -0.4;  // rotation: about z by a, then about x by b
    const double R[3][3] = {{std::cos(a), -std::sin(a), 0},
                            {std::cos(b) * std::sin(a), std::cos(b) * std::cos(a), -std::sin(b)},
                            {std::sin(b) * std::sin(a), std::sin(b) * std::cos(a), std::cos(b)}};
    const double I[3][3] = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
    struct Case {
      const char* name;
      double s;
      const double (*R)[3];
      D3 t;
    };
    for (const Case& c : {Case{"rigid", 1.0, R, D3{0.3, -1.2, 0.7}},
                          Case{"x1000", 1000.0, I, D3{}}, Case{"x0.001", 0.001, I, D3{}}}) {
      const psm::Mesh mt = with_positions(m, transform(in, c.s, c.R, c.t));
      const Pos got = run(mt, prm);
      const Pos want = transform(out, c.s, c.R, c.t);
      double worst = 0, rms = 0;
      for (Index i = 0; i < m.num_vertices(); ++i) {
        const double d = norm(sub(at(got, i), at(want, i))) / (c.s * e);
        worst = std::max(worst, d);
        rms += d * d;
      }
      rms = std::sqrt(rms / m.num_vertices());
      std::printf("[ invariance %s, %s ] max deviation %.3g e, rms %.3g e\n", label, c.name, worst,
                  rms);
      EXPECT_LT(worst, 1e-3) << c.name;
    }
  }
}

// The kernels work in units of a power of two near the mean edge (float arithmetic is then
// scale-free): scaling a mesh by 4^k scales the result by 4^k exactly, bit for bit, even at
// scales where mesh-unit products like l^4 would leave float's range.
TEST(PsmGeometry, PowerOfFourScalingIsExact) {
  shapes::Soup s = shapes::cube(8);
  shapes::jitter(s, 0.02, 5);
  const psm::Mesh m = shapes::mesh(std::move(s));
  for (const auto& [label, prm] : scaling_params()) {
    const Pos in = positions(m), out = run(m, prm);
    EXPECT_NE(out, in) << label;
    const double I[3][3] = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
    for (const double f : {std::ldexp(1.0, 40), std::ldexp(1.0, -40)}) {
      const psm::Mesh mt = with_positions(m, transform(in, f, I, D3{}));
      EXPECT_TRUE(run(mt, prm) == transform(out, f, I, D3{})) << label << " " << f;
    }
  }
}

// ---- boundary, mask ------------------------------------------------------------------------

TEST(PsmRules, BoundaryFixedKeepsBoundaryVerticesAndFreeMovesThem) {
  shapes::Soup s = shapes::plane(24, 0.2);
  shapes::jitter(s, 0.01, 13);
  const psm::Mesh m = shapes::mesh(std::move(s));
  const Pos in = positions(m);
  SmoothParams p;
  psm::SmoothStats st;
  const Pos fixed = run(m, p, &st);
  p.boundary = psm::Boundary::free;
  const Pos free = run(m, p);
  int boundary = 0, moved_free = 0, moved_interior = 0;
  for (Index i = 0; i < m.num_vertices(); ++i) {
    const bool b = m.vertex_flags[i] & psm::kBoundary;
    if (b) {
      ++boundary;
      EXPECT_EQ(at(fixed, i), at(in, i)) << i;
      moved_free += at(free, i) != at(in, i);
    } else {
      moved_interior += at(fixed, i) != at(in, i);
    }
  }
  EXPECT_GT(boundary, 100);
  EXPECT_EQ(st.fixed_vertices, Index(boundary));
  EXPECT_EQ(moved_free, boundary);
  EXPECT_EQ(moved_interior, int(m.num_vertices()) - boundary);
}

// A fin standing on a plane along an interior line of its grid: the line's vertices are
// non-manifold (three sheets meet there) and Boundary::fixed keeps them, so the plane stays
// flat to the bit (moving them pulled the plane towards the fin: z up to 0.27 e), while the
// fin's own interior is smoothed.
TEST(PsmRules, BoundaryFixedKeepsNonManifoldVertices) {
  const int n = 12;
  shapes::Soup s = shapes::plane(n);
  auto at = [&](int i, int j) { return Index(j * (n + 1) + i); };
  std::vector<Index> row;  // the fin's rows: row 0 is the plane's line y = 0.5
  for (int i = 0; i <= n; ++i) row.push_back(at(i, n / 2));
  for (int k = 1; k <= 4; ++k) {
    std::vector<Index> up;
    for (int i = 0; i <= n; ++i)
      up.push_back(s.add(double(i) / n, 0.5 + 0.01 * ((i * 7 + k * 3) % 5 - 2),
                         double(k) / n + 0.02 * ((i * 5 + k) % 3 - 1)));
    for (int i = 0; i < n; ++i)
      s.face(row[i], row[i + 1], up[i + 1]), s.face(row[i], up[i + 1], up[i]);
    row = up;
  }
  const psm::Mesh m = shapes::mesh(std::move(s));
  for (int i = 1; i < n; ++i) EXPECT_TRUE(m.vertex_flags[at(i, n / 2)] & psm::kNonManifold) << i;
  for (const psm::Variant v : {psm::Variant::paper, psm::Variant::robust}) {
    SmoothParams p;
    p.variant = v;
    p.iterations = 8;
    p.stop = psm::StopRule::none;
    // Robust's data-driven lambda reads the flat plane's zero curvature as the scale and keeps
    // everything; the paper's fixed lambda lets it move the fin.
    p.lambda_factor = 0;
    psm::SmoothStats st;
    const Pos out = run(m, p, &st);
    int fin_moved = 0;
    for (Index i = 0; i < m.num_vertices(); ++i) {
      if (i < Index((n + 1) * (n + 1)))
        EXPECT_EQ(out.z[i], 0.0f) << "plane vertex " << i;
      else
        fin_moved += out.x[i] != m.x[i] || out.y[i] != m.y[i] || out.z[i] != m.z[i];
    }
    EXPECT_GT(fin_moved, 2 * (n - 1)) << int(v);
    EXPECT_GE(st.fixed_vertices, Index(4 * n + n - 1)) << int(v);  // boundary and the fin's line
  }
}

TEST(PsmRules, PinnedVerticesNeverMove) {
  const psm::Mesh m = shapes::mesh(noisy_torus(40, 20, 0.03));
  std::vector<std::uint8_t> mask(m.num_vertices());
  for (Index i = 0; i < m.num_vertices(); ++i) mask[i] = shapes::hash_unit(2, i) > 0.3;
  SmoothParams p;
  p.pinned = mask;
  const Pos in = positions(m), out = run(m, p);
  int moved = 0;
  for (Index i = 0; i < m.num_vertices(); ++i) {
    if (mask[i]) EXPECT_EQ(at(out, i), at(in, i)) << i;
    else moved += at(out, i) != at(in, i);
  }
  EXPECT_GT(moved, 100);
}

// eq. 15 as printed: a curvature below lambda does not change the metric (G = 1), so a sphere of
// curvature 1 with lambda = 2 smooths exactly as with lambda = infinity; the continuous variant
// (G < 1 everywhere) differs.
TEST(PsmRules, ConductanceThreshold) {
  const psm::Mesh m = shapes::mesh(shapes::icosphere(3));
  SmoothParams p;
  p.iterations = 1;
  p.lambda = 1e30;
  const Pos iso = run(m, p);
  p.lambda = 2.0;
  EXPECT_TRUE(run(m, p) == iso);
  p.conductance = psm::Conductance::continuous;
  EXPECT_FALSE(run(m, p) == iso);
  p.lambda = 0.5;  // below the curvature: the printed conductance now acts
  p.conductance = psm::Conductance::printed;
  EXPECT_FALSE(run(m, p) == iso);
}

// ---- features ------------------------------------------------------------------------------

// On a noisy cube, PSM keeps the 12 edges sharp: the angle between the normals of the two faces
// at each edge-crossing mesh edge stays near 90 degrees (measured: mean 77), where uniform
// Laplacian smoothing with the same iteration count rounds the edges (measured: 29).
TEST(PsmFeatures, NoisyCubeKeepsSharpEdges) {
  const int n = 12;
  const psm::Mesh clean = shapes::mesh(shapes::cube(n));
  const std::vector<Index> tri = tris(clean);
  const Pos c = positions(clean);
  const double e = mean_edge(clean);
  const psm::Mesh noisy = with_positions(clean, normal_noise(tri, c, 0.15 * e, 17));
  // Face pairs across the cube's edges: mesh edges whose two faces have orthogonal normals.
  const auto fn = face_area_vectors(tri, c);
  std::map<std::pair<Index, Index>, std::vector<Index>> edge_faces;
  for (Index f = 0; f < tri.size() / 3; ++f)
    for (int k = 0; k < 3; ++k) {
      const Index a = tri[3 * f + k], b = tri[3 * f + (k + 1) % 3];
      edge_faces[std::minmax(a, b)].push_back(f);
    }
  std::vector<std::pair<Index, Index>> pairs;
  for (const auto& [edge, fs] : edge_faces)
    if (fs.size() == 2 && std::abs(angle_deg(fn[fs[0]], fn[fs[1]]) - 90) < 1) pairs.emplace_back(fs[0], fs[1]);
  ASSERT_EQ(pairs.size(), 12u * n);
  auto dihedral = [&](const Pos& p) {
    const auto f = face_area_vectors(tri, p);
    double s = 0;
    for (const auto& [a, b] : pairs) s += angle_deg(f[a], f[b]);
    return s / double(pairs.size());
  };
  const int iterations = SmoothParams{}.iterations;
  const double before = dihedral(positions(noisy));
  const double psm_angle = dihedral(run(noisy, SmoothParams{}));
  const double lap_angle = dihedral(laplacian(noisy, iterations));
  const Pos ps = run(noisy, SmoothParams{}), lp = laplacian(noisy, iterations);
  std::printf("[ cube edges ] mean angle across the edges: noisy %.1f, psm %.1f, laplacian %.1f deg;"
              " normal error noisy %.2f, psm %.2f, laplacian %.2f deg\n",
              before, psm_angle, lap_angle, normal_error_deg(tri, c, positions(noisy)),
              normal_error_deg(tri, c, ps), normal_error_deg(tri, c, lp));
  EXPECT_GT(psm_angle, 70);
  EXPECT_LT(lap_angle, 45);
  EXPECT_LT(normal_error_deg(tri, c, ps), 0.5 * normal_error_deg(tri, c, positions(noisy)));
}

// ---- determinism ----------------------------------------------------------------------------

TEST(PsmDeterminism, ParallelEqualsReferenceForAnyThreadCount) {
  shapes::Soup s = shapes::torus(1.0, 0.35, 240, 120);  // 28800 vertices: many TBB chunks
  shapes::jitter(s, 0.004, 31);
  const psm::Mesh m = shapes::mesh(std::move(s));
  for (const psm::Kernel k : {psm::Kernel::heat, psm::Kernel::paper}) {
    SmoothParams p;
    p.kernel = k;
    p.iterations = 3;
    const Pos ref = run_reference(m, p);
    for (const std::size_t threads : {1u, 2u, 8u}) {
      tbb::global_control gc(tbb::global_control::max_allowed_parallelism, threads);
      EXPECT_TRUE(run(m, p) == ref) << threads << " threads, kernel " << int(k);
    }
    EXPECT_FALSE(ref == positions(m));
  }
}

// psm_step (the partition-level entry point) is one iteration of smooth().
TEST(PsmDeterminism, StepComposesToSmooth) {
  const psm::Mesh m = shapes::mesh(noisy_torus(40, 20, 0.03));
  SmoothParams p;
  p.iterations = 2;
  const Pos want = run(m, p);
  const psm::StepParams sp = psm::resolve_step_params(p, mean_edge(m));
  psm::StepWorkspace ws;
  Pos a = positions(m), b(a.size());
  for (int k = 0; k < 2; ++k) {
    psm::psm_step(psm::view(m), sp, {}, a.x, a.y, a.z, b.x, b.y, b.z, ws);
    std::swap(a, b);
  }
  EXPECT_TRUE(a == want);
}

// A partition of a distributed mesh (psm_step's contract): its local mesh holds its own vertices
// and those within `depth` rings, numbered in the order of their global indices, and the faces
// among them in theirs; `dist` is each local vertex's ring distance from the own ones (0: own).
struct Partition {
  psm::Mesh mesh;
  std::vector<Index> global;
  std::vector<int> dist;
};
Partition partition(const psm::Mesh& m, const std::vector<char>& own, int depth) {
  const psm::MeshView v = psm::view(m);
  const Index n = m.num_vertices();
  std::vector<int> dist(n, -1);
  std::vector<Index> frontier;
  for (Index i = 0; i < n; ++i)
    if (own[i]) dist[i] = 0, frontier.push_back(i);
  for (int d = 1; d <= depth; ++d) {
    std::vector<Index> next;
    for (const Index i : frontier)
      for (Index k = v.vv_offsets[i]; k < v.vv_offsets[i + 1]; ++k)
        if (dist[v.vv[k]] < 0) dist[v.vv[k]] = d, next.push_back(v.vv[k]);
    frontier = std::move(next);
  }
  Partition p;
  std::vector<Index> id(n, Index(-1));
  std::vector<Real> x, y, z;
  for (Index i = 0; i < n; ++i)
    if (dist[i] >= 0) {
      id[i] = Index(p.global.size());
      p.global.push_back(i), p.dist.push_back(dist[i]);
      x.push_back(m.x[i]), y.push_back(m.y[i]), z.push_back(m.z[i]);
    }
  std::vector<Index> tri;
  for (std::size_t c = 0; c < m.triangles.size(); c += 3) {
    const Index a = m.triangles[c], b = m.triangles[c + 1], d = m.triangles[c + 2];
    if (dist[a] >= 0 && dist[b] >= 0 && dist[d] >= 0) tri.insert(tri.end(), {id[a], id[b], id[d]});
  }
  p.mesh = psm::build_mesh(x, y, z, tri);
  return p;
}

// psm_step on a partition, halo pinned from ring `pin_from` on, gives its own vertices what the
// whole mesh gives them, bit for bit (the local numbering keeps each ring's order): the paper's
// step with a halo of 2 rings, robust's (fixed lambda) with 3 rings and the first not pinned, as
// psm.hpp says; one ring less, or robust with its first halo ring pinned, does not.
TEST(PsmPartition, AHaloOfTheDocumentedDepthGivesTheWholeMeshResult) {
  const psm::Mesh m = shapes::mesh(noisy_torus(40, 20, 0.03));
  std::vector<char> own(m.num_vertices());
  for (Index i = 0; i < m.num_vertices(); ++i) own[i] = m.x[i] < 0.3f;
  auto own_results_match = [&](const SmoothParams& p, int depth, int pin_from) {
    const psm::StepParams sp = psm::resolve_step_params(p, mean_edge(m));
    psm::StepWorkspace ws;
    Pos whole(m.num_vertices());
    psm::psm_step(psm::view(m), sp, {}, m.x, m.y, m.z, whole.x, whole.y, whole.z, ws);
    const Partition part = partition(m, own, depth);
    const Index nl = part.mesh.num_vertices();
    std::vector<std::uint8_t> pinned(nl);
    for (Index l = 0; l < nl; ++l) pinned[l] = part.dist[l] >= pin_from;
    Pos local(nl);
    psm::StepWorkspace lws;
    psm::psm_step(psm::view(part.mesh), sp, pinned, part.mesh.x, part.mesh.y, part.mesh.z,
                  local.x, local.y, local.z, lws);
    Index owned = 0, same = 0;
    for (Index l = 0; l < nl; ++l) {
      if (part.dist[l] != 0) continue;
      const Index g = part.global[l];
      ++owned;
      auto bits = [](Real r) { return std::bit_cast<std::uint32_t>(r); };
      same += bits(local.x[l]) == bits(whole.x[g]) && bits(local.y[l]) == bits(whole.y[g]) &&
              bits(local.z[l]) == bits(whole.z[g]);
    }
    EXPECT_GT(owned, 100u);
    EXPECT_LT(owned, m.num_vertices());
    return same == owned;
  };
  SmoothParams paper;
  EXPECT_TRUE(own_results_match(paper, 2, 1));
  EXPECT_FALSE(own_results_match(paper, 1, 1));
  SmoothParams robust;
  robust.variant = psm::Variant::robust;
  robust.lambda_factor = 0;  // the data-driven lambda is a median over the whole mesh
  EXPECT_TRUE(own_results_match(robust, 3, 2));
  EXPECT_FALSE(own_results_match(robust, 3, 1));
  EXPECT_FALSE(own_results_match(robust, 2, 2));
  robust.mollify = 1;  // 3 + mollify rings
  EXPECT_TRUE(own_results_match(robust, 4, 2));
  EXPECT_FALSE(own_results_match(robust, 3, 2));
}

// ---- parameters, callbacks -------------------------------------------------------------------

void expect_invalid(const psm::Mesh& m, const SmoothParams& p, const std::string& word,
                    Pos* out = nullptr) {
  Pos o(m.num_vertices());
  Pos& t = out ? *out : o;
  try {
    psm::smooth(psm::view(m), p, t.x, t.y, t.z);
    ADD_FAILURE() << "no exception; expected one naming '" << word << "'";
  } catch (const psm::InvalidInput& e) {
    EXPECT_NE(std::string(e.what()).find(word), std::string::npos) << e.what();
  }
}

TEST(PsmParams, InvalidParametersThrowBeforeAnyWork) {
  const psm::Mesh m = shapes::mesh(shapes::icosphere(1));
  const double nan = std::nan(""), inf = INFINITY;
  auto with = [](auto f) {
    SmoothParams p;
    f(p);
    return p;
  };
  expect_invalid(m, with([](SmoothParams& p) { p.iterations = -1; }), "iterations");
  for (const double v : {0.0, -1.0, nan, inf}) {
    expect_invalid(m, with([&](SmoothParams& p) { p.tau_rel = v; }), "tau_rel");
    expect_invalid(m, with([&](SmoothParams& p) { p.tau = v; }), "tau");
    expect_invalid(m, with([&](SmoothParams& p) { p.lambda_rel = v; }), "lambda_rel");
    expect_invalid(m, with([&](SmoothParams& p) { p.lambda = v; }), "lambda");
  }
  std::vector<std::uint8_t> mask(m.num_vertices() + 1);
  expect_invalid(m, with([&](SmoothParams& p) { p.pinned = mask; }), "pinned");
  Pos shorter(m.num_vertices() - 1);
  expect_invalid(m, SmoothParams{}, "out_x", &shorter);
  // Outputs overlapping the input or each other.
  Pos o(m.num_vertices());
  Real* in_x = const_cast<Real*>(m.x.data());
  try {
    psm::smooth(psm::view(m), SmoothParams{}, {in_x, m.num_vertices()}, o.y, o.z);
    ADD_FAILURE() << "aliasing the input was accepted";
  } catch (const psm::InvalidInput& e) {
    EXPECT_NE(std::string(e.what()).find("overlaps"), std::string::npos) << e.what();
  }
  EXPECT_THROW(psm::smooth(psm::view(m), SmoothParams{}, o.x, o.x, o.z), psm::InvalidInput);
  EXPECT_TRUE(positions(m) == positions(shapes::mesh(shapes::icosphere(1))));  // input untouched
  // Enumerations out of range, and the outputs untouched by every refusal.
  Pos sentinel(m.num_vertices());
  std::fill(sentinel.x.begin(), sentinel.x.end(), Real(-7));
  expect_invalid(m, with([](SmoothParams& p) { p.variant = psm::Variant(9); }), "variant",
                 &sentinel);
  expect_invalid(m, with([](SmoothParams& p) { p.kernel = psm::Kernel(9); }), "kernel", &sentinel);
  expect_invalid(m, with([](SmoothParams& p) { p.conductance = psm::Conductance(9); }),
                 "conductance", &sentinel);
  expect_invalid(m, with([](SmoothParams& p) { p.boundary = psm::Boundary(9); }), "boundary",
                 &sentinel);
  expect_invalid(m, with([](SmoothParams& p) { p.tau_rel = 0; }), "tau_rel", &sentinel);
  for (const Real v : sentinel.x) ASSERT_EQ(v, Real(-7));
}

// psm_step, the partition-level entry, checks its arguments before any work: each refusal is
// InvalidInput naming what is wrong, and the outputs are untouched.
TEST(PsmParams, StepRejectsBadArgumentsBeforeAnyWork) {
  const psm::Mesh m = shapes::mesh(shapes::icosphere(2));
  const psm::MeshView v = psm::view(m);
  const std::size_t n = m.num_vertices();
  const psm::StepParams good = psm::resolve_step_params(SmoothParams{}, mean_edge(m));
  EXPECT_THROW(psm::resolve_step_params(SmoothParams{}, 0.0), psm::InvalidInput);
  const std::vector<Real> x(m.x.begin(), m.x.end()), y(m.y.begin(), m.y.end()),
      z(m.z.begin(), m.z.end());
  std::vector<Real> ox(n, -7), oy(n, -7), oz(n, -7);
  psm::StepWorkspace ws;
  auto expect = [&](const psm::StepParams& p, const std::string& word, auto&&... spans) {
    try {
      psm::psm_step(v, p, spans...);
      ADD_FAILURE() << "no exception; expected one naming '" << word << "'";
    } catch (const psm::InvalidInput& e) {
      EXPECT_NE(std::string(e.what()).find(word), std::string::npos) << e.what();
    }
    for (std::size_t i = 0; i < n; ++i) ASSERT_TRUE(ox[i] == -7 && oy[i] == -7 && oz[i] == -7);
  };
  const psm::Span<const std::uint8_t> none;
  auto with = [&](auto f) {
    psm::StepParams p = good;
    f(p);
    return p;
  };
  const std::vector<Real> shorter(n - 1);
  std::vector<Real> short_out(n - 1);
  const std::vector<std::uint8_t> mask(n + 1);
  expect(good, "x, y, z", none, shorter, y, z, ox, oy, oz, ws);
  expect(good, "pinned", psm::Span<const std::uint8_t>(mask), x, y, z, ox, oy, oz, ws);
  expect(good, "out", none, x, y, z, short_out, oy, oz, ws);
  expect(good, "overlaps", none, x, y, z, ox, ox, oz, ws);
  for (const double bad : {0.0, -1.0, std::nan("")}) {
    expect(with([&](psm::StepParams& p) { p.tau = bad; }), "tau", none, x, y, z, ox, oy, oz, ws);
    expect(with([&](psm::StepParams& p) { p.lambda = bad; }), "lambda", none, x, y, z, ox, oy,
           oz, ws);
    expect(with([&](psm::StepParams& p) { p.mean_edge = bad; }), "mean_edge", none, x, y, z, ox,
           oy, oz, ws);
  }
  expect(with([](psm::StepParams& p) { p.variant = psm::Variant(9); }), "variant", none, x, y, z,
         ox, oy, oz, ws);
  expect(with([](psm::StepParams& p) { p.kernel = psm::Kernel(9); }), "kernel", none, x, y, z, ox,
         oy, oz, ws);
  expect(with([](psm::StepParams& p) { p.conductance = psm::Conductance(9); }), "conductance",
         none, x, y, z, ox, oy, oz, ws);
  expect(with([](psm::StepParams& p) { p.boundary = psm::Boundary(9); }), "boundary", none, x, y,
         z, ox, oy, oz, ws);
  expect(with([](psm::StepParams& p) {
           p.variant = psm::Variant::robust;
           p.kernel = psm::Kernel::paper;
         }),
         "kernel heat", none, x, y, z, ox, oy, oz, ws);
  expect(with([](psm::StepParams& p) {
           p.variant = psm::Variant::robust;
           p.back_step = 5;
         }),
         "back_step", none, x, y, z, ox, oy, oz, ws);
  // And a good call writes them.
  psm::psm_step(v, good, none, x, y, z, ox, oy, oz, ws);
  EXPECT_NE(ox[0], -7);
}

TEST(PsmParams, ProgressAndCancellation) {
  const psm::Mesh m = shapes::mesh(noisy_torus(40, 20, 0.03));
  SmoothParams p;
  p.iterations = 5;
  std::vector<int> seen;
  p.progress = [&](int k, double t) {
    seen.push_back(k);
    EXPECT_GE(t, 0);
  };
  psm::SmoothStats st;
  run(m, p, &st);
  EXPECT_EQ(seen, (std::vector<int>{1, 2, 3, 4, 5}));
  EXPECT_EQ(st.iterations_run, 5);
  EXPECT_GT(st.max_displacement, 0);
  // Cancel before the third iteration: Cancelled, and the output holds iteration 2.
  SmoothParams q;
  q.iterations = 2;
  const Pos two = run(m, q);
  int polls = 0;
  p.progress = nullptr;
  p.cancel = [&] { return ++polls == 3; };
  Pos o(m.num_vertices());
  EXPECT_THROW(psm::smooth(psm::view(m), p, o.x, o.y, o.z), psm::Cancelled);
  EXPECT_TRUE(o == two);
}

// ---- degenerate input ------------------------------------------------------------------------

TEST(PsmDegenerate, FiniteOutputAndIsolatedVerticesStay) {
  // Sphere + isolated vertex + a zero-area face at the surface + a duplicate face + a bow-tie.
  shapes::Soup s = shapes::icosphere(2);
  shapes::jitter(s, 0.01, 3);
  const Index iso = s.add(3, 3, 3);
  const Index v0 = s.tri[0], v1 = s.tri[1];
  const Index twin = s.add(s.x[v0], s.y[v0], s.z[v0]);
  s.face(v0, v1, twin);                    // zero area
  s.face(s.tri[3], s.tri[4], s.tri[5]);    // duplicate face
  const Index base = s.num_vertices();
  const shapes::Soup bt = shapes::bowtie();
  for (Index i = 0; i < bt.num_vertices(); ++i) s.add(bt.x[i] + 4, bt.y[i], bt.z[i]);
  for (const Index c : bt.tri) s.tri.push_back(base + c);
  const Index line = s.num_vertices();  // a separate collinear face: zero area for ever
  s.add(5, 0, 0), s.add(6, 0, 0), s.add(7, 0, 0);
  s.face(line, line + 1, line + 2);
  const psm::Mesh m = shapes::mesh(s);
  for (const psm::Boundary b : {psm::Boundary::fixed, psm::Boundary::free}) {
    SmoothParams p;
    p.boundary = b;
    const Pos o = run(m, p);
    EXPECT_TRUE(all_finite(o));
    EXPECT_EQ(at(o, iso), at(positions(m), iso));
    for (Index k = 0; k < 3; ++k) EXPECT_EQ(at(o, line + k), at(positions(m), line + k));
    // The twin's only face has no area in the first iteration (later v0 has moved off it).
    p.iterations = 1;
    EXPECT_EQ(at(run(m, p), twin), at(positions(m), twin));
  }
  // Empty mesh, a single triangle, a mesh whose vertices all coincide.
  const psm::Mesh empty = psm::build_mesh(std::vector<Real>{}, {}, {}, {});
  Pos none;
  EXPECT_NO_THROW(psm::smooth(psm::view(empty), SmoothParams{}, none.x, none.y, none.z));
  const psm::Mesh one = psm::build_mesh({0, 1, 0}, {0, 0, 1}, {0, 0, 0}, {0, 1, 2});
  for (const psm::Boundary b : {psm::Boundary::fixed, psm::Boundary::free}) {
    SmoothParams p;
    p.boundary = b;
    const Pos o = run(one, p);
    EXPECT_TRUE(all_finite(o));
    for (Index i = 0; i < 3; ++i) EXPECT_EQ(o.z[i], 0.0f);
  }
  const psm::Mesh point = psm::build_mesh({1, 1, 1}, {2, 2, 2}, {3, 3, 3}, {0, 1, 2});
  EXPECT_TRUE(run(point, SmoothParams{}) == positions(point));
}

// Extreme but finite coordinates: nothing non-finite leaves smooth().
TEST(PsmDegenerate, ExtremeScalesStayFinite) {
  for (const double scale : {1e-15, 1e15}) {
    shapes::Soup s = shapes::cube(6, scale);
    shapes::jitter(s, 0.02 * scale, 2);
    const psm::Mesh m = shapes::mesh(std::move(s));
    psm::SmoothStats st;
    const Pos out = run(m, SmoothParams{}, &st);
    EXPECT_TRUE(all_finite(out)) << scale;
    // Smoothed there as anywhere: no vertex left unusable, and the noise visibly reduced.
    EXPECT_EQ(st.unusable, 0u) << scale;
    EXPECT_GT(st.max_displacement, 0.002 * scale) << scale;
  }
}

// ---- real data -------------------------------------------------------------------------------

// fandisk with Gaussian noise of 0.3 e along the normals: with the default parameters the mean
// face-normal error drops from about 28 degrees to below 5, and Ev to below 0.1 e.
TEST(PsmRealData, FandiskDefaults) {
  PSM_REQUIRE_DATA();
  Pos clean;
  std::vector<Index> tri;
  ASSERT_TRUE(read_data_ply((psm::test::data_dir() / "fandisk.ply").string(), clean, tri));
  const psm::Mesh cm = psm::build_mesh(clean.x, clean.y, clean.z, tri);
  const double e = mean_edge(cm);
  const Pos noisy = normal_noise(tri, clean, 0.3 * e, 1);
  const psm::Mesh nm = psm::build_mesh(noisy.x, noisy.y, noisy.z, tri);
  psm::SmoothStats st;
  const Pos out = run(nm, SmoothParams{}, &st);
  const Surface surf(tri, clean, 2 * e);
  const double ne0 = normal_error_deg(tri, clean, noisy), ne1 = normal_error_deg(tri, clean, out);
  const double ev0 = ev(tri, surf, noisy) / e, ev1 = ev(tri, surf, out) / e;
  std::printf("[ fandisk ] e = %.5f; normal error %.2f -> %.2f deg; Ev %.4f -> %.4f e; "
              "%.3f s, %llu unusable\n",
              e, ne0, ne1, ev0, ev1, st.seconds, static_cast<unsigned long long>(st.unusable));
  EXPECT_GT(ne0, 25);
  EXPECT_LT(ne1, 5);
  EXPECT_LT(ev1, 0.1);
}

}  // namespace
