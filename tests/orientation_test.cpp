// Face winding (engine/orientation.hpp): the misoriented-edge count, the canonical winding, and
// smooth() giving the same positions for one surface however its faces are wound.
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
  const psm::Mesh m = shapes::mesh(out);
  psm::Orientation o = psm::canonical_orientation(psm::view(m));
  EXPECT_EQ(psm::misoriented_edges(psm::view(m)), 0u);
  EXPECT_EQ(o.flipped, 0u);  // wound outward: kept
  EXPECT_TRUE(o.flip.empty());

  // Wound inward as a whole: consistent, reversed as a whole.
  const psm::Mesh in = shapes::mesh(reversed(out, [](Index) { return true; }));
  o = psm::canonical_orientation(psm::view(in));
  EXPECT_EQ(o.misoriented_edges, 0u);
  EXPECT_EQ(o.flipped, nf);
  EXPECT_EQ(psm::oriented_triangles(psm::view(in), o), out.tri);

  // Faces 1, 4, 7, ... reversed: face 0 keeps its winding, so exactly those come back.
  auto third = [](Index f) { return f % 3 == 1; };
  const psm::Mesh mixed = shapes::mesh(reversed(out, third));
  o = psm::canonical_orientation(psm::view(mixed));
  EXPECT_GT(o.misoriented_edges, nf / 4);
  EXPECT_EQ(o.patches, 1u);
  EXPECT_EQ(o.nonorientable, 0u);
  for (Index f = 0; f < nf; ++f) EXPECT_EQ(o.flip[f], third(f) ? 1 : 0) << f;
  EXPECT_EQ(psm::oriented_triangles(psm::view(mixed), o), out.tri);
  // ... and the same set reversed on the inward mesh: the walk winds it like face 0 (inward),
  // the patch's volume turns it outward.
  const psm::Mesh mixed_in =
      shapes::mesh(reversed(reversed(out, [](Index) { return true; }), third));
  o = psm::canonical_orientation(psm::view(mixed_in));
  EXPECT_EQ(psm::oriented_triangles(psm::view(mixed_in), o), out.tri);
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
  const psm::Orientation o = psm::canonical_orientation(psm::view(m));
  EXPECT_GT(o.misoriented_edges, 0u);
  EXPECT_EQ(o.patches, 1u);
  EXPECT_EQ(o.nonorientable, 1u);
}

// smooth() works on the canonical winding: the same positions, to the bit, for the surface wound
// outward, inward, or with a third of its faces reversed; the stats say what it found.
TEST(Orientation, SmoothIsTheSameHoweverTheFacesAreWound) {
  const shapes::Soup out = noisy_sphere();
  auto run = [](const shapes::Soup& s, psm::SmoothStats* st) {
    const psm::Mesh m = shapes::mesh(s);
    std::vector<Real> x(s.num_vertices()), y(x.size()), z(x.size());
    *st = psm::smooth(psm::view(m), psm::SmoothParams{}, x, y, z);
    return std::vector<std::vector<Real>>{x, y, z};
  };
  psm::SmoothStats a, b, c;
  const auto want = run(out, &a);
  EXPECT_EQ(a.misoriented_edges, 0u);
  EXPECT_EQ(a.reoriented_faces, 0u);
  EXPECT_GT(a.iterations_run, 0);
  EXPECT_EQ(run(reversed(out, [](Index) { return true; }), &b), want);
  EXPECT_EQ(b.misoriented_edges, 0u);
  EXPECT_EQ(b.reoriented_faces, out.num_faces());
  EXPECT_EQ(run(reversed(out, [](Index f) { return f % 3 == 1; }), &c), want);
  EXPECT_GT(c.misoriented_edges, 0u);
  EXPECT_EQ(c.reoriented_faces, (out.num_faces() + 1) / 3);
  EXPECT_EQ(c.iterations_run, a.iterations_run);
  EXPECT_EQ(c.normal_iterations, a.normal_iterations);
}

}  // namespace
