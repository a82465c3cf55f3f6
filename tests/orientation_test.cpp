// Face winding (engine/orientation.hpp): the misoriented-edge count, the consistent winding, and
// smooth() giving the same positions for one surface with some of its faces reversed.
#include "engine/orientation.hpp"
#include "engine/psm.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <vector>

#include "shapes.hpp"

namespace {

using psm::Index;
using psm::Real;
namespace shapes = psm::shapes;

// s with the faces where pick(f) holds reversed (corners 1 and 2 swapped).
template <class Pick>
shapes::Soup reversed(shapes::Soup s, Pick pick) {
  for (Index f = 0; f < s.num_faces(); ++f)
    if (pick(f)) std::swap(s.tri[3 * f + 1], s.tri[3 * f + 2]);
  return s;
}

shapes::Soup noisy_sphere() {
  shapes::Soup s = shapes::icosphere(3);
  shapes::jitter(s, 0.02, 9);
  return s;
}

TEST(Orientation, CountsAndRewindsMisorientedFaces) {
  const shapes::Soup out = noisy_sphere();
  const Index nf = out.num_faces();
  auto all = [](Index) { return true; };
  auto third = [](Index f) { return f % 3 == 1; };
  const psm::Mesh m = shapes::mesh(out);
  psm::Orientation o = psm::consistent_orientation(psm::view(m));
  EXPECT_EQ(psm::misoriented_edges(psm::view(m)), 0u);
  EXPECT_EQ(o.flipped, 0u);
  EXPECT_TRUE(o.flip.empty());

  // Wound inward as a whole: consistent, kept.
  const shapes::Soup in = reversed(out, all);
  o = psm::consistent_orientation(psm::view(shapes::mesh(in)));
  EXPECT_EQ(o.misoriented_edges, 0u);
  EXPECT_EQ(o.flipped, 0u);

  // Faces 1, 4, 7, ... reversed: exactly those come back (the majority's winding).
  const psm::Mesh mixed = shapes::mesh(reversed(out, third));
  o = psm::consistent_orientation(psm::view(mixed));
  EXPECT_GT(o.misoriented_edges, nf / 4);
  EXPECT_EQ(o.patches, 1u);
  EXPECT_EQ(o.nonorientable, 0u);
  for (Index f = 0; f < nf; ++f) EXPECT_EQ(o.flip[f], third(f) ? 1 : 0) << f;
  EXPECT_EQ(psm::oriented_triangles(psm::view(mixed), o), out.tri);
  // Faces 0, 3, 6, ... reversed, the walk's first face among them: the majority (outward) wins.
  const psm::Mesh first = shapes::mesh(reversed(out, [](Index f) { return f % 3 == 0; }));
  o = psm::consistent_orientation(psm::view(first));
  EXPECT_EQ(psm::oriented_triangles(psm::view(first), o), out.tri);
  // Two faces in three reversed: the majority is inward, and the rest follow it.
  const psm::Mesh most = shapes::mesh(reversed(out, [&](Index f) { return !third(f); }));
  o = psm::consistent_orientation(psm::view(most));
  EXPECT_EQ(psm::oriented_triangles(psm::view(most), o), in.tri);
}

// A hollow ball (its cavity wound into the cavity) and a second ball wound inward, in one file,
// with one face of the outer surface reversed: only that face comes back; each shell keeps its
// own winding. A face reversed and repeated is still found (its copy is no second neighbour).
TEST(Orientation, EachPartKeepsItsWinding) {
  shapes::Soup s = noisy_sphere();
  const Index nf1 = s.num_faces();
  auto append = [&](shapes::Soup p, double scale, double shift, bool inward) {
    const Index base = s.num_vertices();
    for (Index i = 0; i < p.num_vertices(); ++i)
      s.add(scale * p.x[i] + shift, scale * p.y[i], scale * p.z[i]);
    for (Index f = 0; f < p.num_faces(); ++f) {
      const Index* c = p.tri.data() + 3 * f;
      if (inward)
        s.face(base + c[0], base + c[2], base + c[1]);
      else
        s.face(base + c[0], base + c[1], base + c[2]);
    }
  };
  const shapes::Soup ball = shapes::icosphere(2);
  append(ball, 0.5, 0.0, true);  // the cavity
  append(ball, 1.0, 5.0, true);  // another ball, wound inward
  const shapes::Soup good = s;
  std::swap(s.tri[3 * 7 + 1], s.tri[3 * 7 + 2]);  // one face of the outer surface
  psm::Orientation o = psm::consistent_orientation(psm::view(shapes::mesh(s)));
  EXPECT_EQ(o.misoriented_edges, 3u);
  EXPECT_EQ(o.patches, 3u);
  EXPECT_EQ(o.flipped, 1u);
  ASSERT_EQ(o.flip.size(), s.num_faces());
  EXPECT_EQ(o.flip[7], 1);
  EXPECT_EQ(psm::oriented_triangles(psm::view(shapes::mesh(s)), o), good.tri);
  // Faces 7, 57, 107, ... of the outer surface reversed, each with a copy (either way round)
  // appended: the faces come back as without copies, and each copy is wound like its face (a
  // copy against the reversed face counts as misoriented too).
  auto picked = [](Index f) { return f % 50 == 7; };
  shapes::Soup r = reversed(good, [&](Index f) { return f < nf1 && picked(f); });
  const Index mis = psm::misoriented_edges(psm::view(shapes::mesh(r)));
  EXPECT_GE(mis, 3u * (nf1 / 50));
  for (const bool copy_reversed : {false, true}) {
    shapes::Soup d = r;
    for (Index f = 0; f < nf1; ++f)
      if (picked(f)) {
        const Index* c = r.tri.data() + 3 * f;
        copy_reversed ? d.face(c[0], c[2], c[1]) : d.face(c[0], c[1], c[2]);
      }
    const psm::Mesh dm = shapes::mesh(d);
    o = psm::consistent_orientation(psm::view(dm));
    const Index copies = d.num_faces() - s.num_faces();
    EXPECT_EQ(o.misoriented_edges, mis + (copy_reversed ? copies : 0)) << copy_reversed;
    ASSERT_EQ(o.flip.size(), d.num_faces()) << copy_reversed;
    for (Index f = 0; f < nf1; ++f) EXPECT_EQ(o.flip[f], picked(f) ? 1 : 0) << f;
    const std::vector<Index> t = psm::oriented_triangles(psm::view(dm), o);
    for (Index k = 0, f = 0; f < nf1; ++f)
      if (picked(f)) {  // copy k: the good face's corners in its order (a rotation of it)
        const Index* g = good.tri.data() + 3 * f;
        const Index* c = t.data() + 3 * (s.num_faces() + k++);
        const bool same_cycle = (c[0] == g[0] && c[1] == g[1]) || (c[0] == g[1] && c[1] == g[2]) ||
                                (c[0] == g[2] && c[1] == g[0]);
        EXPECT_TRUE(same_cycle) << "copy of face " << f << ", " << copy_reversed;
      }
  }
}

TEST(Orientation, AMoebiusStripCannotBeWoundOneWay) {
  shapes::Soup s;
  const int n = 24;  // quads around, two triangles each, half a twist
  for (int i = 0; i < n; ++i) {
    const double u = 2 * std::numbers::pi * i / n, c = std::cos(u / 2), sn = std::sin(u / 2);
    for (const double w : {-0.3, 0.3})
      s.add((1 + w * c) * std::cos(u), (1 + w * c) * std::sin(u), w * sn);
  }
  for (int i = 0; i < n; ++i) {
    const Index a = 2 * i, b = 2 * i + 1;
    // The last quad joins the first with its sides swapped (the twist).
    const Index c = i + 1 < n ? 2 * (i + 1) : 1, d = i + 1 < n ? 2 * (i + 1) + 1 : 0;
    s.face(a, c, d), s.face(a, d, b);
  }
  const psm::Mesh m = shapes::mesh(s);
  const psm::Orientation o = psm::consistent_orientation(psm::view(m));
  EXPECT_GT(o.misoriented_edges, 0u);
  EXPECT_EQ(o.patches, 1u);
  EXPECT_EQ(o.nonorientable, 1u);
}

// smooth() works on a consistent winding: the same positions, to the bit, for the surface wound
// outward and with a third of its faces reversed (robust: the variant whose estimate reads the
// normals' sign); the stats say what it found.
TEST(Orientation, SmoothIsTheSameWithFacesReversed) {
  const shapes::Soup out = noisy_sphere();
  auto run = [](const shapes::Soup& s, psm::SmoothStats* st) {
    const psm::Mesh m = shapes::mesh(s);
    std::vector<Real> x(s.num_vertices()), y(x.size()), z(x.size());
    *st = psm::smooth(psm::view(m), psm::robust_params(), x, y, z);
    return std::vector<std::vector<Real>>{x, y, z};
  };
  psm::SmoothStats a, c;
  const auto want = run(out, &a);
  EXPECT_EQ(a.misoriented_edges, 0u);
  EXPECT_EQ(a.reoriented_faces, 0u);
  EXPECT_GT(a.iterations_run, 0);
  EXPECT_EQ(run(reversed(out, [](Index f) { return f % 3 == 1; }), &c), want);
  EXPECT_GT(c.misoriented_edges, 0u);
  EXPECT_EQ(c.reoriented_faces, (out.num_faces() + 1) / 3);
  EXPECT_EQ(c.nonorientable_parts, 0u);
  EXPECT_EQ(c.iterations_run, a.iterations_run);
  EXPECT_EQ(c.normal_iterations, a.normal_iterations);
}

}  // namespace
