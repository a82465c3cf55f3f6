// Normal filtering (engine/normal_filter.hpp): the filter and the fit on shapes with known
// answers, and the stage of Variant::robust whose count the risk estimate chooses.
#include "engine/normal_filter.hpp"

#include "engine/metrics.hpp"
#include "engine/noise.hpp"
#include "engine/psm.hpp"
#include "engine/risk.hpp"
#include "io/mesh_io.hpp"
#include "noisy_mesh.hpp"
#include "shapes.hpp"
#include "test_support.hpp"

#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <cmath>
#include <cstdio>
#include <tuple>
#include <utility>
#include <vector>

namespace {

namespace shapes = psm::shapes;
using psm::Index;
using psm::Real;

using psm::test::Noisy;
using psm::test::noisy;

struct Out {
  std::vector<Real> x, y, z;
  explicit Out(std::size_t n) : x(n), y(n), z(n) {}
  bool operator==(const Out& o) const { return x == o.x && y == o.y && z == o.z; }
};

psm::QualityReport measure(const Noisy& n, const Out& o) {
  const psm::Evaluator eval(psm::view(n.clean));
  psm::MeshView v = psm::view(n.clean);
  v.x = o.x, v.y = o.y, v.z = o.z;
  return eval.evaluate(
      v, {.two_sided_hausdorff = false, .hausdorff_sampling = psm::HausdorffSampling::vertices});
}

psm::SmoothParams robust() {
  psm::SmoothParams p;
  p.variant = psm::Variant::robust;
  p.iterations = psm::kDefaultRobustMaxIterations;
  return p;
}

Out smooth(const psm::MeshView& m, const psm::SmoothParams& p, psm::SmoothStats* st = nullptr) {
  Out o(m.num_vertices());
  const psm::SmoothStats s = psm::smooth(m, p, o.x, o.y, o.z);
  if (st) *st = s;
  return o;
}

// Robust with its stage and without (normal_filter_max 0) on the same input, printed.
struct WithAndWithout {
  psm::QualityReport with, without;
  psm::SmoothStats stats;  // of the run with the stage
};
WithAndWithout with_and_without(const Noisy& n, const char* label) {
  psm::SmoothParams off = robust();
  off.normal_filter_max = 0;
  WithAndWithout r;
  r.with = measure(n, smooth(n.view(), robust(), &r.stats));
  r.without = measure(n, smooth(n.view(), off));
  std::printf("[ %s ] robust %.2f deg / %.4f e; with the stage (%d normal iterations) %.2f / "
              "%.4f\n", label, r.without.normal_error_deg, r.without.ev_rel,
              r.stats.normal_iterations, r.with.normal_error_deg, r.with.ev_rel);
  return r;
}

// ---- the filter and the fit ---------------------------------------------------------------------

// The fit moves a vertex along each face normal by the offset of the face's centroid from it;
// with the mesh's own face normals that offset is 0 (the centroid lies in the face's plane), so a
// mesh is a fixed point of the fit whatever its shape.
TEST(NormalFilter, AMeshIsAFixedPointOfTheFitWithItsOwnNormals) {
  shapes::Soup s = shapes::torus(1.0, 0.35, 48, 24);
  shapes::jitter(s, 0.02, 5);
  const psm::Mesh m = shapes::mesh(std::move(s));
  const psm::MeshView v = psm::view(m);
  psm::NormalFilter f(v, v.x, v.y, v.z, psm::kDefaultNormalSigmaS);
  const std::size_t n = m.num_vertices();
  Out o(n);
  f.fit(10, {}, v.x, v.y, v.z, o.x, o.y, o.z);
  double worst = 0;
  for (std::size_t i = 0; i < n; ++i)
    worst = std::max({worst, std::abs(double(o.x[i]) - v.x[i]), std::abs(double(o.y[i]) - v.y[i]),
                      std::abs(double(o.z[i]) - v.z[i])});
  EXPECT_LT(worst, 1e-5);  // float rounding of coordinates of size 1.35
}

// The fit computes each face's corner terms once from its edge vectors (fit_faces_range) rather
// than once per corner's vertex; that must be the definition to the bit: the sums
// (a - x) + (b - x) + (c - x) written out per vertex and face, in vf order, skipping faces
// without a normal (here a zero-area face), a pinned vertex kept, after a few filter iterations.
TEST(NormalFilter, TheFitIsItsDefinitionToTheBit) {
  shapes::Soup s = shapes::torus(1.0, 0.35, 40, 20);
  shapes::jitter(s, 0.03, 7);
  const Index a = s.add(0.2, 0.1, 2.0), b = s.add(0.2, 0.1, 2.0), c = s.add(0.2, 0.1, 2.0);
  const Index zero_face = s.num_faces();
  s.face(a, b, c);
  s.face(0, 1, a);  // the zero-area face's corners also touch the torus
  const psm::Mesh m = shapes::mesh(std::move(s));
  const psm::MeshView v = psm::view(m);
  const std::size_t n = m.num_vertices();
  std::vector<std::uint8_t> keep(n, 0);
  keep[5] = 1;
  psm::NormalFilter f(v, v.x, v.y, v.z, psm::kDefaultNormalSigmaS);
  f.filter(3);
  // The zero-area face has no normal (its ring's normals are not spread onto it): the fit must
  // skip it, which the reference below does by testing for zero.
  const float* nz = f.normal(zero_face);
  ASSERT_TRUE(nz[0] == 0 && nz[1] == 0 && nz[2] == 0);
  constexpr int kIterations = 4;
  Out o(n);
  f.fit(kIterations, keep, v.x, v.y, v.z, o.x, o.y, o.z);

  std::vector<float> p(3 * n), q(3 * n);
  for (std::size_t i = 0; i < n; ++i)
    p[3 * i] = v.x[i], p[3 * i + 1] = v.y[i], p[3 * i + 2] = v.z[i];
  for (int k = 0; k < kIterations; ++k) {
    for (Index i = 0; i < Index(n); ++i) {
      const float* x = &p[3 * std::size_t(i)];
      float* y = &q[3 * std::size_t(i)];
      y[0] = x[0], y[1] = x[1], y[2] = x[2];
      if (keep[i]) continue;
      float d[3] = {0, 0, 0};
      int used = 0;
      for (Index e = v.vf_offsets[i]; e < v.vf_offsets[i + 1]; ++e) {
        const Index face = v.vf[e] / 3;
        const float* nf = f.normal(face);
        if (nf[0] == 0 && nf[1] == 0 && nf[2] == 0) continue;
        const Index* t = &v.triangles[3 * std::size_t(face)];
        float sum[3];
        for (int j = 0; j < 3; ++j)
          sum[j] = (p[3 * t[0] + j] - x[j]) + (p[3 * t[1] + j] - x[j]) + (p[3 * t[2] + j] - x[j]);
        const float h = (nf[0] * sum[0] + nf[1] * sum[1] + nf[2] * sum[2]) * (1.0f / 3.0f);
        for (int j = 0; j < 3; ++j) d[j] += h * nf[j];
        ++used;
      }
      if (used == 0) continue;
      const float inv = 1.0f / float(used);
      const float r[3] = {x[0] + d[0] * inv, x[1] + d[1] * inv, x[2] + d[2] * inv};
      if (std::isfinite(r[0]) && std::isfinite(r[1]) && std::isfinite(r[2]))
        y[0] = r[0], y[1] = r[1], y[2] = r[2];
    }
    std::swap(p, q);
  }
  Index moved = 0;
  for (std::size_t i = 0; i < n; ++i) {
    ASSERT_EQ(o.x[i], p[3 * i]) << i;
    ASSERT_EQ(o.y[i], p[3 * i + 1]) << i;
    ASSERT_EQ(o.z[i], p[3 * i + 2]) << i;
    moved += o.x[i] != v.x[i] || o.y[i] != v.y[i] || o.z[i] != v.z[i];
  }
  EXPECT_GT(moved, Index(n / 2));  // the filtered normals differ from the faces': vertices move
  EXPECT_EQ(o.x[5], v.x[5]);
  EXPECT_EQ(o.x[b], v.x[b]);  // only the zero-area face: no normal to fit to
  EXPECT_NE(o.x[a], v.x[a]);  // the zero-area face and one with a normal
}

// Two filters run in turn with one scratch passed between them (as the stage runs them) give
// what each gives alone, bit for bit; the scratch's previous contents (the other filter's normals
// and terms, on other positions) must not leak into either.
TEST(NormalFilter, PassingTheScratchChangesNothing) {
  const Noisy n = noisy(shapes::mesh(shapes::torus(1.0, 0.35, 40, 20)), 0.2);
  const psm::MeshView v = n.view();
  const std::size_t nv = n.x.size();
  std::vector<Real> x2(nv), y2(nv), z2(nv);  // other positions, as the stage's perturbed copy
  for (std::size_t i = 0; i < nv; ++i)
    x2[i] = n.x[i] + 0.01f, y2[i] = n.y[i] - 0.02f, z2[i] = n.z[i] * 1.01f;
  psm::NormalFilter a(v, n.x, n.y, n.z, psm::kDefaultNormalSigmaS);
  psm::NormalFilter b(v, x2, y2, z2, psm::kDefaultNormalSigmaS);
  psm::NormalFilter a_alone(v, n.x, n.y, n.z, psm::kDefaultNormalSigmaS);
  psm::NormalFilter b_alone(v, x2, y2, z2, psm::kDefaultNormalSigmaS);
  Out oa(nv), ob(nv), ea(nv), eb(nv);
  for (const int count : {1, 2, 4}) {
    a.filter(count - a.normal_iterations());
    a.fit(5, {}, n.x, n.y, n.z, oa.x, oa.y, oa.z);
    a.pass_scratch_to(b);
    b.filter(count - b.normal_iterations());
    b.fit(5, {}, x2, y2, z2, ob.x, ob.y, ob.z);
    b.pass_scratch_to(a);
    a_alone.filter(count - a_alone.normal_iterations());
    a_alone.fit(5, {}, n.x, n.y, n.z, ea.x, ea.y, ea.z);
    b_alone.filter(count - b_alone.normal_iterations());
    b_alone.fit(5, {}, x2, y2, z2, eb.x, eb.y, eb.z);
    EXPECT_TRUE(oa == ea) << count;
    EXPECT_TRUE(ob == eb) << count;
    EXPECT_FALSE(oa == ob);  // the two inputs differ, so must the fits
  }
}

// A noisy plane: the normals are filtered towards +z and the fit flattens the plane.
TEST(NormalFilter, FlattensANoisyPlane) {
  const Noisy n = noisy(shapes::mesh(shapes::plane(30)), 0.2);
  psm::NormalFilterParams p;
  p.normal_iterations = 20;
  Out o(n.x.size());
  const psm::BaselineStats st = psm::normal_filter_smooth(n.view(), p, o.x, o.y, o.z);
  EXPECT_EQ(st.iterations_run, 20);
  double before = 0, after = 0;
  Index moving = 0;
  for (Index i = 0; i < n.clean.num_vertices(); ++i) {
    if (n.clean.vertex_flags[i] & psm::kBoundary) {
      EXPECT_EQ(o.z[i], n.z[i]);  // Boundary::fixed
      continue;
    }
    before += double(n.z[i]) * n.z[i], after += double(o.z[i]) * o.z[i], ++moving;
  }
  ASSERT_GT(moving, 0u);
  // Measured 0.27 (the fixed boundary keeps its noise and holds its neighbours); 1 would be no
  // smoothing at all.
  EXPECT_LT(std::sqrt(after / moving), 0.35 * std::sqrt(before / moving));
}

// A noisy cube: the range weight keeps the faces of the two sides of each edge apart, so the
// normal error falls far (a plain average of neighbouring normals would bend them at the edges).
TEST(NormalFilter, KeepsTheEdgesOfACube) {
  const Noisy n = noisy(shapes::mesh(shapes::cube(16)), 0.2);
  psm::NormalFilterParams p;
  Out o(n.x.size());
  psm::normal_filter_smooth(n.view(), p, o.x, o.y, o.z);
  Out in(n.x.size());
  in.x = n.x, in.y = n.y, in.z = n.z;
  const double before = measure(n, in).normal_error_deg, after = measure(n, o).normal_error_deg;
  std::printf("[ cube 0.2 e ] normal error %.2f -> %.2f deg\n", before, after);
  EXPECT_LT(after, 0.2 * before);
  // Without the range weight (a huge sigma_s) the same count rounds the edges.
  p.sigma_s = 100;
  psm::normal_filter_smooth(n.view(), p, o.x, o.y, o.z);
  EXPECT_GT(measure(n, o).normal_error_deg, 2 * after);
}

TEST(NormalFilter, ScalesWithTheMeshAndIgnoresTheThreadCount) {
  shapes::Soup s = shapes::torus(1.0, 0.35, 160, 80);  // 12800 vertices: many TBB chunks
  shapes::jitter(s, 0.01, 9);
  const psm::Mesh m = shapes::mesh(s);
  for (Real& c : s.x) c *= 1024;
  for (Real& c : s.y) c *= 1024;
  for (Real& c : s.z) c *= 1024;
  const psm::Mesh big = shapes::mesh(std::move(s));
  psm::NormalFilterParams p;
  p.normal_iterations = 6;
  Out ref(m.num_vertices()), o(m.num_vertices());
  psm::normal_filter_smooth(psm::view(m), p, ref.x, ref.y, ref.z);
  for (const int threads : {1, 2, 8}) {
    tbb::global_control gc(tbb::global_control::max_allowed_parallelism, threads);
    psm::normal_filter_smooth(psm::view(m), p, o.x, o.y, o.z);
    EXPECT_TRUE(o == ref) << threads << " threads";
  }
  psm::normal_filter_smooth(psm::view(big), p, o.x, o.y, o.z);
  double worst = 0;
  for (std::size_t i = 0; i < o.x.size(); ++i)
    worst = std::max({worst, std::abs(o.x[i] / 1024.0 - ref.x[i]),
                      std::abs(o.y[i] / 1024.0 - ref.y[i]), std::abs(o.z[i] / 1024.0 - ref.z[i])});
  EXPECT_LT(worst, 1e-5);
}

// Zero-area faces, an isolated vertex, pinned vertices and open boundaries: handled, finite.
TEST(NormalFilter, DegenerateInput) {
  shapes::Soup s = shapes::plane(8);
  shapes::jitter(s, 0.01, 2);
  const Index a = s.add(0.5, 0.5, 0.0), b = s.add(0.5, 0.5, 0.0), c = s.add(0.5, 0.5, 0.0);
  s.face(a, b, c);  // zero area: three coincident corners
  const Index iso = s.add(3, 3, 3);
  const psm::Mesh m = shapes::mesh(std::move(s));
  std::vector<std::uint8_t> pinned(m.num_vertices(), 0);
  pinned[40] = 1;
  psm::NormalFilterParams p;
  p.pinned = pinned;
  Out o(m.num_vertices());
  const psm::BaselineStats st = psm::normal_filter_smooth(psm::view(m), p, o.x, o.y, o.z);
  for (std::size_t i = 0; i < o.x.size(); ++i)
    ASSERT_TRUE(std::isfinite(o.x[i]) && std::isfinite(o.y[i]) && std::isfinite(o.z[i])) << i;
  EXPECT_EQ(o.x[iso], m.x[iso]);
  EXPECT_EQ(o.z[40], m.z[40]);
  EXPECT_EQ(o.x[a], m.x[a]);  // only zero-area faces around it: no normal to fit to
  EXPECT_GT(st.fixed_vertices, 32u);  // the grid's boundary, the pin, the isolated vertex
}

// A vertex of 2000 faces (a cone's apex and the centre of its base): the rings stay linear in
// the mesh (the hubs are no path), the faces still reach their neighbours through the rim.
TEST(NormalFilter, HubVerticesKeepTheRingsSmall) {
  shapes::Soup s;
  const int k = 2000;
  const Index apex = s.add(0, 0, 1), centre = s.add(0, 0, 0);
  for (int i = 0; i < k; ++i)
    s.add(std::cos(2 * M_PI * i / k), std::sin(2 * M_PI * i / k), 0);
  for (int i = 0; i < k; ++i) {
    const Index a = 2 + i, b = 2 + (i + 1) % k;
    s.face(apex, a, b);
    s.face(centre, b, a);
  }
  const psm::Mesh m = shapes::mesh(std::move(s));
  const psm::FaceRings r = psm::face_rings(psm::view(m));
  EXPECT_LE(r.faces.size(), 8u * m.num_faces());  // each face: its rim neighbours only
  for (Index f = 0; f < m.num_faces(); ++f) EXPECT_GE(r.offsets[f + 1] - r.offsets[f], 2u) << f;
  psm::NormalFilterParams p;
  Out o(m.num_vertices());
  psm::normal_filter_smooth(psm::view(m), p, o.x, o.y, o.z);
  for (std::size_t i = 0; i < o.x.size(); ++i)
    ASSERT_TRUE(std::isfinite(o.x[i]) && std::isfinite(o.y[i]) && std::isfinite(o.z[i])) << i;
}

// The rings by their definition (normal_filter.hpp), written out with the faces' own vertices:
// around corner 0 in vf order without f, then around corner 1 without the faces having
// corner 0's vertex, then around corner 2 without those having corner 0's or 1's; a corner of
// more than 128 faces neither contributes nor excludes. Random soups (edges of one to many
// faces, duplicate faces, several fans at a vertex), and an icosphere with two hubs of 150 and
// 129 faces (over the limit) and one of 128 (at it).
TEST(NormalFilter, FaceRingsMatchTheirDefinition) {
  auto check = [](const psm::Mesh& m) {
    const psm::MeshView v = psm::view(m);
    const psm::FaceRings r = psm::face_rings(v);
    ASSERT_EQ(r.offsets.size(), std::size_t(m.num_faces()) + 1);
    ASSERT_EQ(r.faces.size(), std::size_t(r.offsets[m.num_faces()]));
    auto has = [&](Index h, Index x) {
      const Index* t = &m.triangles[3 * std::size_t(h)];
      return t[0] == x || t[1] == x || t[2] == x;
    };
    for (Index f = 0; f < m.num_faces(); ++f) {
      const Index* t = &m.triangles[3 * std::size_t(f)];
      bool used[3];
      for (int c = 0; c < 3; ++c) used[c] = v.vf_offsets[t[c] + 1] - v.vf_offsets[t[c]] <= 128;
      std::vector<Index> want;
      for (int c = 0; c < 3; ++c) {
        if (!used[c]) continue;
        for (Index k = v.vf_offsets[t[c]]; k < v.vf_offsets[t[c] + 1]; ++k) {
          const Index h = v.vf[k] / 3;
          if (h == f || (c >= 1 && used[0] && has(h, t[0])) || (c == 2 && used[1] && has(h, t[1])))
            continue;
          want.push_back(h);
        }
      }
      const Index* ring = r.faces.data();
      const std::vector<Index> got(ring + r.offsets[f], ring + r.offsets[f + 1]);
      ASSERT_EQ(got, want) << "face " << f;
    }
  };
  for (const auto& [nv, nf, seed] : {std::tuple{12u, 40u, 1u}, {30u, 200u, 2u}, {200u, 3000u, 3u},
                                    {1000u, 600u, 4u}, {60u, 60u, 5u}}) {
    shapes::Soup s;
    for (Index i = 0; i < nv; ++i) s.add(i, 0.5 * i, 0.25 * i);
    shapes::add_random_faces(s, 0, nv, nf, seed);
    SCOPED_TRACE(::testing::Message() << nv << " vertices, " << nf << " faces");
    check(shapes::mesh(std::move(s)));
  }
  {
    // Several blocks of the construction (65536 faces each, the last one partial), each split
    // into several tasks: the same rings on 1 thread and on 2.
    shapes::Soup s;
    for (Index i = 0; i < 40000; ++i) s.add(i, 0.5 * i, 0.25 * i);
    shapes::add_random_faces(s, 0, 40000, 150000, 6);
    const psm::Mesh m = shapes::mesh(std::move(s));
    check(m);
    auto rings_on = [&](int threads) {
      tbb::global_control gc(tbb::global_control::max_allowed_parallelism, threads);
      const psm::FaceRings r = psm::face_rings(psm::view(m));
      return std::pair{std::vector<Index>(r.offsets.begin(), r.offsets.end()),
                       std::vector<Index>(r.faces.begin(), r.faces.end())};
    };
    EXPECT_TRUE(rings_on(1) == rings_on(2));
  }
  // Hubs of exactly `fan` faces, each fan's first rim vertex on the sphere (so the sphere's
  // faces there reach into the fan).
  shapes::Soup s = shapes::icosphere(2);
  Index rim0 = 0;
  for (const Index fan : {150u, 129u, 128u}) {
    const Index hub = s.add(3, 0.1 * rim0, 0), n0 = s.num_vertices();
    for (Index k = 0; k < fan; ++k) s.add(3 + 0.01 * k, 0.1 * rim0, 1);
    s.face(hub, rim0, n0);
    for (Index k = 0; k + 1 < fan; ++k) s.face(hub, n0 + k, n0 + k + 1);
    rim0 += 7;
  }
  const psm::Mesh m = shapes::mesh(std::move(s));
  const Index hubs = m.num_vertices() - 150 - 129 - 128 - 3;  // the first hub's index
  EXPECT_EQ(m.vf_offsets[hubs + 1] - m.vf_offsets[hubs], 150u);
  EXPECT_EQ(m.vf_offsets[hubs + 152] - m.vf_offsets[hubs + 151], 129u);
  EXPECT_EQ(m.vf_offsets[hubs + 282] - m.vf_offsets[hubs + 281], 128u);
  check(m);
}

TEST(NormalFilter, BadArguments) {
  const psm::Mesh m = shapes::mesh(shapes::icosphere(2));
  const psm::MeshView v = psm::view(m);
  Out o(m.num_vertices());
  psm::NormalFilterParams p;
  p.sigma_s = 0;
  EXPECT_THROW(psm::normal_filter_smooth(v, p, o.x, o.y, o.z), psm::InvalidInput);
  p = {};
  p.normal_iterations = -1;
  EXPECT_THROW(psm::normal_filter_smooth(v, p, o.x, o.y, o.z), psm::InvalidInput);
  p = {};
  p.vertex_iterations = -1;
  EXPECT_THROW(psm::normal_filter_smooth(v, p, o.x, o.y, o.z), psm::InvalidInput);
  psm::SmoothParams sp = robust();
  sp.normal_filter_max = 201;
  EXPECT_THROW(smooth(v, sp), psm::InvalidInput);
  sp = robust();
  sp.normal_sigma_s = -1;
  EXPECT_THROW(smooth(v, sp), psm::InvalidInput);
  const psm::RiskTracker risk(v, 0.01);
  std::vector<Real> shortx(3);
  EXPECT_THROW(psm::normal_filter_stage(v, robust(), risk, 0.0, shortx, shortx, shortx),
               psm::InvalidInput);
}

// ---- the stage of Variant::robust ---------------------------------------------------------------

// On a CAD-like shape the risk estimate takes normal iterations and the error falls far below
// robust without the stage; the chosen count is the last one before the risk rose.
TEST(NormalStage, TakesNormalIterationsOnACube) {
  const Noisy n = noisy(shapes::mesh(shapes::cube(16)), 0.3);
  psm::SmoothParams with = robust(), without = robust();
  without.normal_filter_max = 0;
  psm::SmoothStats sw, so;
  const Out a = smooth(n.view(), with, &sw), b = smooth(n.view(), without, &so);
  const psm::QualityReport ra = measure(n, a), rb = measure(n, b);
  std::printf("[ cube 0.3 e ] robust %.2f deg / %.4f e at %d; with the stage (%d normal "
              "iterations) %.2f / %.4f\n", rb.normal_error_deg, rb.ev_rel, so.iterations_run,
              sw.normal_iterations, ra.normal_error_deg, ra.ev_rel);
  EXPECT_EQ(sw.iterations_run, so.iterations_run);  // the stage comes after the same iteration
  EXPECT_GT(sw.normal_iterations, 0);
  EXPECT_EQ(so.normal_iterations, 0);
  EXPECT_LT(ra.normal_error_deg, 0.7 * rb.normal_error_deg);
  EXPECT_LT(ra.ev_rel, rb.ev_rel);
  // A maximum at the chosen count gives the same bytes (the schedule is cut there).
  psm::SmoothParams capped = robust();
  capped.normal_filter_max = sw.normal_iterations;
  psm::SmoothStats sc;
  EXPECT_TRUE(smooth(n.view(), capped, &sc) == a);
  EXPECT_EQ(sc.normal_iterations, sw.normal_iterations);
}

// Smooth detail finer than the filter's range scale: a sphere with bumps. Filtering would
// flatten the bumps; the stage must not make the result worse than robust alone (by the risk's
// accuracy: at most 3%).
TEST(NormalStage, DoesNotFlattenSmoothDetail) {
  shapes::Soup s = shapes::icosphere(5);
  for (std::size_t i = 0; i < s.x.size(); ++i) {
    const double x = s.x[i], y = s.y[i], z = s.z[i];
    const double r = 1.0 + 0.04 * std::sin(9 * x) * std::sin(9 * y) * std::sin(9 * z);
    s.x[i] = Real(x * r), s.y[i] = Real(y * r), s.z[i] = Real(z * r);
  }
  const WithAndWithout r = with_and_without(noisy(std::move(s), 0.2), "bumpy sphere 0.2 e");
  EXPECT_LE(r.with.normal_error_deg, 1.03 * r.without.normal_error_deg);
  EXPECT_LE(r.with.ev_rel, 1.03 * r.without.ev_rel);
}

// The risk estimate of each candidate against the true error along the input normals (known
// here): the candidate chosen is within 10% of the best true error over the schedule.
TEST(NormalStage, ChoosesNearTheTrueMinimum) {
  const Noisy n = noisy(shapes::mesh(shapes::cube(16)), 0.3);
  const psm::MeshView in = n.view();
  psm::SmoothParams p = robust();
  p.normal_filter_max = 0;
  psm::SmoothStats st;
  const Out base = smooth(in, p, &st);
  // The tracker as smooth() left it: replay the iterations.
  psm::RiskTracker risk(in, st.noise_sigma);
  const psm::StepParams sp = psm::resolve_step_params(p, psm::mean_edge_length(in));
  psm::StepWorkspace ws;
  Out a(n.x.size()), b(n.x.size());
  a.x = n.x, a.y = n.y, a.z = n.z;
  double last = risk.initial_risk();
  for (int k = 0; k < st.iterations_run; ++k) {
    psm::psm_step(in, sp, {}, a.x, a.y, a.z, b.x, b.y, b.z, ws);
    last = risk.advance(ws, sp.back_step, b.x, b.y, b.z);
    std::swap(a, b);
  }
  ASSERT_TRUE(a == base);
  // True error along the normals of the input for the result of each maximum count.
  std::vector<double> nrm(3 * n.x.size(), 0.0);
  for (Index f = 0; f < n.clean.num_faces(); ++f) {
    const Index* t = &n.clean.triangles[3 * f];
    const double u[3] = {n.x[t[1]] - n.x[t[0]], n.y[t[1]] - n.y[t[0]], n.z[t[1]] - n.z[t[0]]};
    const double w[3] = {n.x[t[2]] - n.x[t[0]], n.y[t[2]] - n.y[t[0]], n.z[t[2]] - n.z[t[0]]};
    const double c[3] = {u[1] * w[2] - u[2] * w[1], u[2] * w[0] - u[0] * w[2],
                         u[0] * w[1] - u[1] * w[0]};
    for (int q = 0; q < 3; ++q)
      for (int d = 0; d < 3; ++d) nrm[3 * t[q] + d] += c[d];
  }
  const auto truth = [&](const Out& o) {
    double s = 0;
    for (std::size_t i = 0; i < o.x.size(); ++i) {
      const double* v = &nrm[3 * i];
      const double l = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
      const double e = (v[0] * (o.x[i] - n.clean.x[i]) + v[1] * (o.y[i] - n.clean.y[i]) +
                        v[2] * (o.z[i] - n.clean.z[i])) / l;
      s += e * e;
    }
    return s / double(o.x.size());
  };
  // Each candidate of the schedule built from the public pieces (not through the stage).
  double best = truth(base);
  psm::NormalFilter f(in, base.x, base.y, base.z, psm::kDefaultNormalSigmaS);
  Out q(n.x.size());
  for (const int count : {1, 2, 4, 8, 16, 32}) {
    f.filter(count - f.normal_iterations());
    f.fit(psm::kDefaultVertexIterations, {}, base.x, base.y, base.z, q.x, q.y, q.z);
    best = std::min(best, truth(q));
  }
  Out chosen = a;
  const int kept = psm::normal_filter_stage(in, robust(), risk, last, chosen.x, chosen.y, chosen.z);
  EXPECT_TRUE(chosen == smooth(in, robust()));  // what smooth() does
  std::printf("[ cube 0.3 e ] stage kept %d: true error %.3g sigma^2 (%.3g without the stage), "
              "best over the schedule %.3g\n", kept, truth(chosen) / (n.sigma * n.sigma),
              truth(base) / (n.sigma * n.sigma), best / (n.sigma * n.sigma));
  EXPECT_LE(truth(chosen), 1.1 * best);
}

TEST(NormalStage, ThreadCountIndependent) {
  const Noisy n = noisy(shapes::mesh(shapes::cube(40)), 0.3);  // 9602 vertices
  const Out ref = smooth(n.view(), robust());
  for (const int threads : {1, 2, 8}) {
    tbb::global_control gc(tbb::global_control::max_allowed_parallelism, threads);
    EXPECT_TRUE(smooth(n.view(), robust()) == ref) << threads << " threads";
  }
}

// Real CAD part and real scan (skips without ../shared/data): fandisk at 0.3 e gains far over
// robust alone and beats the bilateral / guided normal-filtering references the issue quotes
// (2.95 deg / 0.072 e); on bunny_small the stage declines.
TEST(NormalStageRealData, FandiskAndBunnySmall) {
  PSM_REQUIRE_DATA();
  struct Case {
    const char* mesh;
    double level;
  };
  for (const Case c : {Case{"fandisk", 0.3}, Case{"bunny_small", 0.1}}) {
    const std::string label = std::string(c.mesh) + " " + std::to_string(c.level).substr(0, 3) +
                              " e";
    const WithAndWithout r =
        with_and_without(psm::test::noisy_data_mesh(c.mesh, c.level), label.c_str());
    if (std::string(c.mesh) == "fandisk") {
      EXPECT_LT(r.with.normal_error_deg, 2.95);
      EXPECT_LT(r.with.ev_rel, 0.072);
      EXPECT_LT(r.with.normal_error_deg, 0.7 * r.without.normal_error_deg);
    } else {
      EXPECT_EQ(r.stats.normal_iterations, 0);
      EXPECT_LE(r.with.normal_error_deg, r.without.normal_error_deg);
    }
  }
}

}  // namespace
