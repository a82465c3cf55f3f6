// Mesh core: CSR invariants, topology flags, derived quantities, validation, determinism.
#include "engine/mesh.hpp"
#include "engine/seams.hpp"

#include "shapes.hpp"

#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <numbers>
#include <numeric>
#include <set>
#include <tuple>
#include <vector>

namespace {

using psm::Index;
using psm::Mesh;
namespace shapes = psm::shapes;

// Checks every CSR invariant of mesh.hpp against a brute-force reconstruction from triangles.
void expect_csr_consistent(const Mesh& m) {
  const Index nv = m.num_vertices(), nf = m.num_faces();
  ASSERT_EQ(m.vv_offsets.size(), nv + 1u);
  ASSERT_EQ(m.vf_offsets.size(), nv + 1u);
  EXPECT_EQ(m.vv_offsets[0], 0u);
  EXPECT_EQ(m.vv_offsets[nv], m.vv.size());
  EXPECT_EQ(m.vf_offsets[nv], 3u * nf);
  std::vector<std::set<Index>> ring(nv);
  std::vector<std::vector<Index>> corners(nv);
  for (Index c = 0; c < 3 * nf; ++c) {
    const Index f = c / 3, k = c % 3, i = m.triangles[c];
    ring[i].insert(m.triangles[3 * f + (k + 1) % 3]);
    ring[i].insert(m.triangles[3 * f + (k + 2) % 3]);
    corners[i].push_back(c);
  }
  for (Index i = 0; i < nv; ++i) {
    std::vector<Index> got(m.vv.begin() + m.vv_offsets[i], m.vv.begin() + m.vv_offsets[i + 1]);
    EXPECT_EQ(got, std::vector<Index>(ring[i].begin(), ring[i].end())) << "ring of " << i;
    std::vector<Index> vf(m.vf.begin() + m.vf_offsets[i], m.vf.begin() + m.vf_offsets[i + 1]);
    EXPECT_EQ(vf, corners[i]) << "incident corners of " << i;
    for (Index p = m.vf_offsets[i]; p < m.vf_offsets[i + 1]; ++p) {
      const Index c = m.vf[p], f = c / 3, k = c % 3;
      EXPECT_EQ(m.vv[m.vf_slots[2 * p]], m.triangles[3 * f + (k + 1) % 3]);
      EXPECT_EQ(m.vv[m.vf_slots[2 * p + 1]], m.triangles[3 * f + (k + 2) % 3]);
      for (int side = 0; side < 2; ++side) {  // in i's own ring (its entries are distinct)
        EXPECT_GE(m.vf_slots[2 * p + side], m.vv_offsets[i]);
        EXPECT_LT(m.vf_slots[2 * p + side], m.vv_offsets[i + 1]);
      }
    }
  }
  // edge_faces by brute force: the faces on i and j, those with the same third vertex (the same
  // vertices, in either orientation) once
  for (Index i = 0; i < nv; ++i)
    for (Index s = m.vv_offsets[i]; s < m.vv_offsets[i + 1]; ++s) {
      const Index j = m.vv[s];
      std::set<Index> thirds;
      for (Index f = 0; f < nf; ++f) {
        const Index* t = &m.triangles[3 * f];
        const bool hi = t[0] == i || t[1] == i || t[2] == i;
        const bool hj = t[0] == j || t[1] == j || t[2] == j;
        if (hi && hj) thirds.insert(t[0] ^ t[1] ^ t[2] ^ i ^ j);
      }
      EXPECT_EQ(m.edge_faces[s], thirds.size()) << "edge " << i << "-" << j;
    }
}

TEST(Mesh, TetrahedronCsr) {
  Mesh m = psm::build_mesh({0, 1, 0, 0}, {0, 0, 1, 0}, {0, 0, 0, 1},
                           {0, 2, 1, 0, 1, 3, 0, 3, 2, 1, 2, 3});
  expect_csr_consistent(m);
  for (Index i = 0; i < 4; ++i) EXPECT_EQ(m.vv_offsets[i + 1] - m.vv_offsets[i], 3u);
  const auto s = psm::mesh_stats(psm::view(m));
  EXPECT_EQ(s.edges, 6u);
  EXPECT_EQ(s.boundary_edges, 0u);
  EXPECT_EQ(s.boundary_loops, 0u);
  EXPECT_EQ(s.nonmanifold_edges, 0u);
  EXPECT_EQ(s.components, 1u);
  // 3 unit edges and 3 of length sqrt(2)
  EXPECT_NEAR(s.mean_edge, (3 + 3 * std::sqrt(2.0)) / 6, 1e-12);
  EXPECT_NEAR(s.bbox.diagonal(), std::sqrt(3.0), 1e-12);
}

TEST(Mesh, ShapesAreConsistent) {
  for (auto soup : {shapes::icosphere(2), shapes::torus(2, 0.5, 12, 8), shapes::cube(3),
                    shapes::plane(6, 0.2), shapes::cylinder(1, 2, 10, 4), shapes::bowtie()}) {
    const Mesh m = shapes::mesh(soup);
    expect_csr_consistent(m);
  }
}

TEST(Mesh, ClosedShapesHaveEulerCharacteristic) {
  struct Case {
    shapes::Soup soup;
    int chi;
  };
  for (auto& [soup, chi] : std::vector<Case>{{shapes::icosphere(3), 2},
                                             {shapes::uv_sphere(16, 9), 2},
                                             {shapes::cube(4), 2},
                                             {shapes::torus(2, 0.5, 16, 8), 0}}) {
    const Mesh m = shapes::mesh(soup);
    const auto s = psm::mesh_stats(psm::view(m));
    EXPECT_EQ(int(s.vertices) - int(s.edges) + int(s.faces), chi);
    EXPECT_EQ(s.boundary_edges, 0u);
    EXPECT_EQ(s.nonmanifold_vertices, 0u);
    EXPECT_EQ(s.degenerate_faces, 0u);
    EXPECT_EQ(s.components, 1u);
    for (auto f : m.vertex_flags) EXPECT_EQ(f, 0);
  }
}

TEST(Mesh, PlaneWithHoleHasTwoBoundaryLoops) {
  const Mesh m = shapes::mesh(shapes::plane(10, 0.25));
  const auto v = psm::view(m);
  const auto s = psm::mesh_stats(v);
  EXPECT_EQ(s.boundary_loops, 2u);
  const auto loops = psm::boundary_loops(v);
  ASSERT_EQ(loops.size(), 2u);
  std::size_t total = 0;
  for (const auto& l : loops) {
    total += l.size();
    for (Index i : l) EXPECT_TRUE(m.vertex_flags[i] & psm::kBoundary);
  }
  EXPECT_EQ(total, s.boundary_edges);  // a closed loop has as many edges as vertices
  EXPECT_EQ(loops[0].size(), 40u);     // the outer square: 4 * 10 edges
  EXPECT_EQ(s.nonmanifold_vertices, 0u);
}

TEST(Mesh, BowtieVertexIsNonManifold) {
  const Mesh m = shapes::mesh(shapes::bowtie());
  EXPECT_TRUE(m.vertex_flags[0] & psm::kNonManifold);
  for (Index i = 1; i < 5; ++i) EXPECT_FALSE(m.vertex_flags[i] & psm::kNonManifold);
  const auto s = psm::mesh_stats(psm::view(m));
  EXPECT_EQ(s.nonmanifold_vertices, 1u);
  EXPECT_EQ(s.nonmanifold_edges, 0u);
  EXPECT_EQ(s.boundary_edges, 6u);
  EXPECT_EQ(s.components, 1u);  // joined at the pinched vertex
}

TEST(Mesh, NonManifoldEdgeAndDuplicateFace) {
  // Three triangles sharing edge 0-1 (a fin), then a duplicate of one of them.
  std::vector<psm::Real> x{0, 1, 0.5f, 0.5f, 0.5f}, y{0, 0, 1, -1, 0}, z{0, 0, 0, 0, 1};
  Mesh m = psm::build_mesh(x, y, z, {0, 1, 2, 1, 0, 3, 0, 1, 4});
  expect_csr_consistent(m);
  auto s = psm::mesh_stats(psm::view(m));
  EXPECT_EQ(s.nonmanifold_edges, 1u);
  EXPECT_TRUE(m.vertex_flags[0] & psm::kNonManifold);
  EXPECT_TRUE(m.vertex_flags[1] & psm::kNonManifold);
  EXPECT_EQ(m.edge_faces[psm::find_slot(psm::view(m), 0, 1)], 3u);

  // A face repeating another's vertices (either orientation) is the same face to the topology:
  // a triangle and its reverse still have three boundary edges, and the fin stays a fin.
  Mesh d = psm::build_mesh(x, y, z, {0, 1, 2, 2, 1, 0});
  expect_csr_consistent(d);
  s = psm::mesh_stats(psm::view(d));
  EXPECT_EQ(s.boundary_edges, 3u);
  EXPECT_EQ(s.nonmanifold_edges, 0u);
  EXPECT_EQ(s.isolated_vertices, 2u);
  for (Index i = 0; i < 3; ++i) EXPECT_EQ(d.vertex_flags[i], psm::kBoundary) << i;
  Mesh f = psm::build_mesh(x, y, z, {0, 1, 2, 1, 0, 3, 0, 1, 4, 0, 1, 2, 3, 0, 1});
  expect_csr_consistent(f);
  EXPECT_EQ(f.edge_faces[psm::find_slot(psm::view(f), 0, 1)], 3u);
  EXPECT_EQ(psm::mesh_stats(psm::view(f)).nonmanifold_edges, 1u);
  EXPECT_EQ(psm::mesh_stats(psm::view(f)).boundary_edges, 6u);
  // A grid whose corner triangle is repeated: the corner, whose only face that is, stays on the
  // boundary (counting the copy, its two edges had two faces and it read as interior).
  shapes::Soup g = shapes::plane(3);
  ASSERT_EQ(std::vector<Index>(g.tri.begin() + 12, g.tri.begin() + 15),
            (std::vector<Index>{2, 3, 7}));  // vertex 3 is the corner (1, 0)
  g.tri.insert(g.tri.end(), {2, 3, 7});
  const Mesh gm = shapes::mesh(g);
  expect_csr_consistent(gm);
  EXPECT_EQ(psm::mesh_stats(psm::view(gm)).boundary_edges, 12u);
  for (Index i = 0; i < gm.num_vertices(); ++i) {
    const bool on_boundary = gm.x[i] == 0 || gm.x[i] == 1 || gm.y[i] == 0 || gm.y[i] == 1;
    EXPECT_EQ(gm.vertex_flags[i], on_boundary ? psm::kBoundary : 0) << i;
  }
}

TEST(Mesh, IsolatedAndDegenerate) {
  // Vertex 3 is isolated; face 1 is collinear (zero area); vertex 5 coincides with vertex 0.
  Mesh m = psm::build_mesh({0, 1, 0, 7, 2, 0}, {0, 0, 1, 7, 0, 0}, {0, 0, 0, 7, 0, 0},
                           {0, 1, 2, 0, 1, 4, 5, 1, 2});
  expect_csr_consistent(m);
  const auto v = psm::view(m);
  EXPECT_EQ(m.vertex_flags[3], psm::kIsolated);
  EXPECT_EQ(m.vv_offsets[4] - m.vv_offsets[3], 0u);
  const auto s = psm::mesh_stats(v);
  EXPECT_EQ(s.isolated_vertices, 1u);
  EXPECT_EQ(psm::degenerate_faces(v), std::vector<Index>{1});
  EXPECT_EQ(s.degenerate_faces, 1u);
  // The isolated vertex at (7,7,7) is not part of the surface's bounding box.
  EXPECT_DOUBLE_EQ(s.bbox.max[0], 2.0);
}

// Flags by their definition: boundary if an edge of i has one face, non-manifold if one has
// three or more (faces on the same three vertices counted once) or i's faces form more than one
// fan (faces joined through shared edges at i).
std::uint8_t brute_force_flags(const Mesh& m, Index i) {
  std::vector<Index> faces;
  for (Index f = 0; f < m.num_faces(); ++f)
    if (m.triangles[3 * f] == i || m.triangles[3 * f + 1] == i || m.triangles[3 * f + 2] == i)
      faces.push_back(f);
  if (faces.empty()) return psm::kIsolated;
  auto has = [&](Index f, Index v) {
    return m.triangles[3 * f] == v || m.triangles[3 * f + 1] == v || m.triangles[3 * f + 2] == v;
  };
  std::uint8_t flags = 0;
  std::set<Index> ring;
  for (const Index f : faces)
    for (int k = 0; k < 3; ++k)
      if (m.triangles[3 * f + k] != i) ring.insert(m.triangles[3 * f + k]);
  for (const Index j : ring) {
    std::set<Index> thirds;  // faces on the same vertices once
    for (const Index f : faces)
      if (has(f, j))
        thirds.insert(m.triangles[3 * f] ^ m.triangles[3 * f + 1] ^ m.triangles[3 * f + 2] ^ i ^ j);
    const std::size_t n = thirds.size();
    if (n == 1) flags |= psm::kBoundary;
    if (n > 2) flags |= psm::kNonManifold;
  }
  // Fans: flood fill over the faces at i, two joined when they share another vertex.
  std::vector<int> fan(faces.size(), -1);
  int fans = 0;
  for (std::size_t s = 0; s < faces.size(); ++s) {
    if (fan[s] >= 0) continue;
    std::vector<std::size_t> todo{s};
    fan[s] = fans;
    while (!todo.empty()) {
      const std::size_t a = todo.back();
      todo.pop_back();
      for (std::size_t b = 0; b < faces.size(); ++b)
        if (fan[b] < 0 && std::any_of(ring.begin(), ring.end(), [&](Index j) {
              return has(faces[a], j) && has(faces[b], j);
            }))
          fan[b] = fans, todo.push_back(b);
    }
    ++fans;
  }
  if (fans > 1) flags |= psm::kNonManifold;
  return flags;
}

TEST(Mesh, RandomSoupsMatchTheDefinitions) {
  // Faces on random vertices of a small set: rings of every size (up to about 100 entries),
  // edges of one to many faces, duplicate faces, several fans at a vertex, isolated vertices;
  // then a closed shape with one vertex joined to many extra faces.
  for (const auto& [nv, nf, seed] : {std::tuple{12u, 40u, 1u}, {30u, 200u, 2u}, {200u, 3000u, 3u},
                                    {1000u, 600u, 4u}, {60u, 60u, 5u}}) {
    shapes::Soup s;
    for (Index i = 0; i < nv; ++i) s.add(i, 0.5 * i, 0.25 * i);
    shapes::add_random_faces(s, 0, nv, nf, seed);
    const Mesh m = psm::build_mesh(s.x, s.y, s.z, s.tri);
    SCOPED_TRACE(::testing::Message() << nv << " vertices, " << nf << " faces");
    expect_csr_consistent(m);
    for (Index i = 0; i < nv; ++i)
      EXPECT_EQ(int(m.vertex_flags[i]), int(brute_force_flags(m, i))) << "vertex " << i;
  }
  shapes::Soup s = shapes::icosphere(1, 2);
  const Index hub = 0, n0 = s.num_vertices();
  for (Index k = 0; k < 150; ++k) s.add(3 + 0.01 * k, 0, 0);
  for (Index k = 0; k + 1 < 150; ++k) s.face(hub, n0 + k, n0 + k + 1);
  const Mesh m = psm::build_mesh(s.x, s.y, s.z, s.tri);
  expect_csr_consistent(m);
  for (Index i = 0; i < m.num_vertices(); ++i)
    EXPECT_EQ(int(m.vertex_flags[i]), int(brute_force_flags(m, i))) << "vertex " << i;
  EXPECT_EQ(m.vertex_flags[hub], psm::kBoundary | psm::kNonManifold);  // two fans, an open one
}

// Seams (engine/seams.hpp): boundary vertices at bitwise the same position map to the smallest
// of them (-0 and +0 alike); an interior vertex, an isolated one, or one a hair away does not.
TEST(Mesh, SeamRepresentatives) {
  shapes::Soup s;
  // Two triangles side by side that share no vertex along x = 1, and a third far off.
  s.add(0, 0, 0), s.add(1, 0, 0), s.add(1, 1, 0);           // 0 1 2
  s.add(1, 0, 0), s.add(2, 0, 0), s.add(1, 1, -0.0);        // 3 4 5: 3 = 1, 5 = 2 (-0 z)
  s.add(1, 1, 0), s.add(9, 9, 9);                           // 6: isolated at 2's place; 7
  s.add(std::nextafter(1.0f, 2.0f), 0, 0), s.add(3, 0, 0), s.add(3, 1, 0);  // 8 9 10
  s.face(0, 1, 2), s.face(3, 4, 5), s.face(8, 9, 10);
  const Mesh m = shapes::mesh(s);
  Index copies = 0;
  const std::vector<Index> rep = psm::seam_representatives(psm::view(m), &copies);
  EXPECT_EQ(rep, (std::vector<Index>{0, 1, 2, 1, 4, 2, 6, 7, 8, 9, 10}));
  EXPECT_EQ(copies, 2u);
  std::vector<Index> kept;
  EXPECT_EQ(psm::welded_triangles(psm::view(m), rep, &kept),
            (std::vector<Index>{0, 1, 2, 1, 4, 2, 8, 9, 10}));
  EXPECT_EQ(kept, (std::vector<Index>{0, 1, 2}));
  // Two closed tetrahedra with a corner at the same place (vertices 0 and 4): no boundary, so
  // nothing to weld although the positions repeat.
  shapes::Soup t;
  t.add(0, 0, 0), t.add(1, 0, 0), t.add(0, 1, 0), t.add(0, 0, 1);
  t.add(0, 0, 0), t.add(-1, 0, 0), t.add(0, -1, 0), t.add(0, 0, -1);
  for (const Index b : {Index(0), Index(4)})
    t.face(b, b + 2, b + 1), t.face(b, b + 1, b + 3), t.face(b, b + 3, b + 2),
        t.face(b + 1, b + 2, b + 3);
  const std::vector<Index> tr = psm::seam_representatives(psm::view(shapes::mesh(t)), &copies);
  std::vector<Index> identity(8);
  std::iota(identity.begin(), identity.end(), Index(0));
  EXPECT_EQ(tr, identity);
  EXPECT_EQ(copies, 0u);
}

TEST(Mesh, EmptyMesh) {
  Mesh m = psm::build_mesh(std::vector<psm::Real>{}, {}, {}, {});
  EXPECT_EQ(m.vv_offsets.size(), 1u);
  const auto s = psm::mesh_stats(psm::view(m));
  EXPECT_EQ(s.vertices, 0u);
  EXPECT_EQ(s.mean_edge, 0.0);
  EXPECT_EQ(s.components, 0u);
}

// Components numbered in the order of their smallest vertex, an isolated vertex one of its
// own; mesh_stats counts those with faces. The second cube's vertices come first in the file
// and two of the first cube's are renumbered to its end, so the labels are not in file order.
TEST(Mesh, ComponentLabels) {
  shapes::Soup s = shapes::cube(1);  // 8 vertices
  const Index loose = s.add(9, 9, 9);  // vertex 8: no face
  const shapes::Soup c = shapes::cube(1);
  for (Index i = 0; i < c.num_vertices(); ++i) s.add(c.x[i] + 3, c.y[i], c.z[i]);
  for (std::size_t k = 0; k < c.tri.size(); ++k) s.tri.push_back(c.tri[k] + 9);
  std::swap(s.x[0], s.x[12]), std::swap(s.y[0], s.y[12]), std::swap(s.z[0], s.z[12]);
  for (Index& t : s.tri) t = t == 0 ? 12 : t == 12 ? 0 : t;  // vertex 0 is the second cube's
  const Mesh m = psm::build_mesh(s.x, s.y, s.z, s.tri);
  Index count = 0;
  const std::vector<Index> label = psm::component_labels(psm::view(m), &count);
  EXPECT_EQ(count, 3u);
  for (Index i = 0; i < m.num_vertices(); ++i) {
    const bool second = i == 0 || (i >= 9 && i != 12);
    EXPECT_EQ(label[i], i == loose ? 2u : second ? 0u : 1u) << i;
  }
  EXPECT_EQ(psm::mesh_stats(psm::view(m)).components, 2u);
  EXPECT_TRUE(psm::component_labels(psm::view(Mesh{})).empty());
}

TEST(Mesh, ValidationNamesTheCulprit) {
  auto expect_msg = [](auto&& fn, const std::string& needle) {
    try {
      fn();
      ADD_FAILURE() << "expected InvalidInput containing: " << needle;
    } catch (const psm::InvalidInput& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  };
  expect_msg([] { psm::build_mesh({0, 1, 0}, {0, 0, 1}, {0, 0, 0}, {0, 1, 3}); },
             "face 0 (0, 1, 3) has an index out of range");
  expect_msg([] { psm::build_mesh({0, 1, 0}, {0, 0, 1}, {0, 0, 0}, {0, 1, 2, 0, 2, 2}); },
             "face 1 (0, 2, 2) has fewer than 3 distinct");
  expect_msg([] { psm::build_mesh({0, 1, NAN}, {0, 0, 1}, {0, 0, 0}, {0, 1, 2}); },
             "vertex 2 has a non-finite coordinate");
  expect_msg([] { psm::build_mesh({0, 1, 0}, {0, 0, 1}, {0, 0, INFINITY}, {0, 1, 2}); },
             "vertex 2 has a non-finite coordinate");
  expect_msg([] { psm::build_mesh({0, 1, 0}, {0, 0}, {0, 0, 0}, {0, 1, 2}); }, "equal sizes");
  expect_msg([] { psm::build_mesh({0, 1, 0}, {0, 0, 1}, {0, 0, 0}, {0, 1}); }, "multiple of 3");
}

TEST(Mesh, SetPositionsChecks) {
  Mesh m = shapes::mesh(shapes::icosphere(1));
  std::vector<psm::Real> x(m.x.begin(), m.x.end()), y(m.y.begin(), m.y.end()),
      z(m.z.begin(), m.z.end());
  x[3] = 5;
  psm::set_positions(m, x, y, z);
  EXPECT_EQ(m.x[3], 5);
  y[1] = NAN;
  EXPECT_THROW(psm::set_positions(m, x, y, z), psm::InvalidInput);
  x.pop_back();
  EXPECT_THROW(psm::set_positions(m, x, y, z), psm::InvalidInput);
}

TEST(Mesh, BuildIsIndependentOfThreadCount) {
  // A shuffled torus and a random soup of many fans, boundaries and non-manifold edges: several
  // tasks per pass, each vertex's ring from corners anywhere in the face list.
  auto soup = shapes::torus(3, 1, 120, 60);
  const Index n = soup.num_vertices();
  std::vector<Index> perm(n);
  for (Index i = 0; i < n; ++i) perm[i] = i;
  for (Index i = n - 1; i > 0; --i)
    std::swap(perm[i], perm[Index((shapes::hash_unit(7, i) + 1) / 2 * (i + 1)) % (i + 1)]);
  for (auto& c : soup.tri) c = perm[c];
  for (Index i = 0; i < 10000; ++i) soup.add(i, 0.5 * i, 0.25 * i);
  shapes::add_random_faces(soup, n, 10000, 15000, 9);
  auto build = [&](int threads) {
    tbb::global_control gc(tbb::global_control::max_allowed_parallelism, std::size_t(threads));
    return shapes::mesh(soup);
  };
  const Mesh a = build(1), b = build(2), c = build(8);
  for (const Mesh* o : {&b, &c}) {
    EXPECT_EQ(a.vv, o->vv);
    EXPECT_EQ(a.vv_offsets, o->vv_offsets);
    EXPECT_EQ(a.vf, o->vf);
    EXPECT_EQ(a.vf_slots, o->vf_slots);
    EXPECT_EQ(a.edge_faces, o->edge_faces);
    EXPECT_EQ(a.vertex_flags, o->vertex_flags);
  }
  const auto sa = psm::mesh_stats(psm::view(a)), sc = psm::mesh_stats(psm::view(c));
  EXPECT_EQ(sa.mean_edge, sc.mean_edge);  // bitwise: deterministic sum
}

// Vertex normals: radial on a sphere (outward, as its faces wind), the same bits for any thread
// count, zero at an isolated vertex and on a fan of zero area, and sizes checked.
TEST(Mesh, VertexNormalsAreTheUnitAreaWeightedNormals) {
  auto soup = shapes::icosphere(5, 2.0);  // 10,242 vertices: several tasks of 4,096
  soup.add(5, 5, 5);  // isolated
  const Index iso = soup.num_vertices() - 1;
  const Mesh m = shapes::mesh(soup);
  const Index n = m.num_vertices();
  auto normals = [&](int threads) {
    tbb::global_control gc(tbb::global_control::max_allowed_parallelism, std::size_t(threads));
    std::vector<float> nx(n), ny(n), nz(n);
    psm::vertex_normals(psm::view(m), nx, ny, nz);
    return std::array<std::vector<float>, 3>{nx, ny, nz};
  };
  const auto a = normals(1), b = normals(2);
  EXPECT_TRUE(a == b);
  std::vector<double> dx(n), dy(n), dz(n);  // the double version, which the float one rounds
  psm::vertex_normals(psm::view(m), psm::Span<double>(dx), psm::Span<double>(dy),
                      psm::Span<double>(dz));
  double worst = 0;
  for (Index i = 0; i < iso; ++i) {
    EXPECT_TRUE(a[0][i] == float(dx[i]) && a[1][i] == float(dy[i]) && a[2][i] == float(dz[i]));
    const double r = std::sqrt(double(m.x[i]) * m.x[i] + double(m.y[i]) * m.y[i] +
                               double(m.z[i]) * m.z[i]);
    const double len = std::sqrt(dx[i] * dx[i] + dy[i] * dy[i] + dz[i] * dz[i]);
    EXPECT_NEAR(len, 1.0, 1e-12) << i;
    const double c = (dx[i] * m.x[i] + dy[i] * m.y[i] + dz[i] * m.z[i]) / r;
    worst = std::max(worst, std::acos(std::min(1.0, c)));
  }
  std::printf("[ sphere ] largest angle of a vertex normal to the radius: %.3g degrees\n",
              worst * 180 / std::numbers::pi);
  EXPECT_LT(worst * 180 / std::numbers::pi, 1.0);
  EXPECT_EQ(a[0][iso], 0.0f);
  EXPECT_EQ(a[1][iso], 0.0f);
  EXPECT_EQ(a[2][iso], 0.0f);
  // A fan of zero area: all corners on one line.
  const Mesh flat = psm::build_mesh({0, 1, 2, 3}, {0, 0, 0, 0}, {0, 0, 0, 0}, {0, 1, 2, 0, 2, 3});
  std::vector<float> fx(4, 9), fy(4, 9), fz(4, 9);
  psm::vertex_normals(psm::view(flat), fx, fy, fz);
  for (int i = 0; i < 4; ++i) EXPECT_TRUE(fx[i] == 0 && fy[i] == 0 && fz[i] == 0) << i;
  std::vector<float> shorter(3);
  EXPECT_THROW(psm::vertex_normals(psm::view(flat), shorter, fy, fz), psm::InvalidInput);
}

}  // namespace

namespace {
// A view assembled by hand from positions and faces only (no adjacency): every function taking
// a MeshView refuses it, naming itself, instead of reading the empty CSR arrays.
TEST(Mesh, HandAssembledViewsAreRefused) {
  const auto s = shapes::icosphere(1);
  psm::MeshView v;
  v.x = s.x, v.y = s.y, v.z = s.z, v.triangles = s.tri;
  auto refused = [&](const char* who, auto&& call) {
    SCOPED_TRACE(who);
    try {
      call();
      ADD_FAILURE() << "no InvalidInput";
    } catch (const psm::InvalidInput& e) {
      EXPECT_EQ(std::string(e.what()).rfind(std::string(who) + ": mesh view is inconsistent", 0),
                0u) << e.what();
    }
  };
  std::vector<float> n(s.x.size());
  refused("mesh_stats", [&] { psm::mesh_stats(v); });
  refused("mean_edge_length", [&] { psm::mean_edge_length(v); });
  refused("bounding_box", [&] { psm::bounding_box(v); });
  refused("boundary_loops", [&] { psm::boundary_loops(v); });
  refused("degenerate_faces", [&] { psm::degenerate_faces(v); });
  refused("vertex_normals", [&] { psm::vertex_normals(v, n, n, n); });
  // A view of nothing (a default Mesh) is an empty mesh, not an inconsistent one.
  const Mesh none;
  EXPECT_EQ(psm::mesh_stats(psm::view(none)).vertices, 0u);
  EXPECT_EQ(psm::mean_edge_length(psm::view(none)), 0.0);
  // The same arrays through build_mesh pass.
  const Mesh m = shapes::mesh(s);
  psm::check_view("test", psm::view(m));
  EXPECT_GT(psm::mean_edge_length(psm::view(m)), 0.0);
}
}  // namespace
