// Exact point-to-surface distance over a triangle mesh.
//
// Point-triangle: the classical decomposition (e.g. Ericson, "Real-Time Collision Detection",
// 2005, section 5.1.5): the closest point is the orthogonal projection when that lies inside the
// triangle, else a point of the boundary. Written here as "project, test the three signed
// sub-areas, else take the nearest of the three edge segments", which stays well defined for
// degenerate triangles (they are just their edges).
//
// Surface queries: nanoflann (Blanco and Rai 2014) kd-trees over triangle centroids, searched
// with a shrinking radius. Correctness rests on one bound: if triangle t has a point q with
// |p - q| <= d, then |p - c_t| <= d + R_t, where c_t is its centroid and R_t the largest distance
// from c_t to a corner (the triangle is the convex hull of its corners). So once any triangle at
// exact distance d is known, every triangle that can beat it has its centroid inside the ball of
// radius d + R around p. The ball shrinks as better triangles are found (branch and bound on the
// tree), and triangles are bucketed by R (factor 2 per bucket) so that a few large triangles do
// not inflate the ball for the many small ones.
#include "engine/triangle_locator.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <nanoflann.hpp>
#include <numeric>
#include <string>
#include <vector>

namespace psm {
namespace {

constexpr Index kNoFace = std::numeric_limits<Index>::max();
constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kThin = 1e-8;  // |n| / (longest edge)^2 below which a triangle is its edges
// Search radii are widened by this relative amount (plus an absolute term from the coordinate
// scale) so that rounding in the kd-tree's distance arithmetic can never prune a candidate.
constexpr double kRadiusSlack = 1e-9;
constexpr int kMaxGroups = 8;         // buckets of R, factor 2 each; smaller R joins the last
constexpr std::size_t kLeafSize = 8;  // centroids per kd-tree leaf
constexpr std::size_t kQueryGrain = 256;

inline Point3 sub(const Point3& a, const Point3& b) {
  return {a[0] - b[0], a[1] - b[1], a[2] - b[2]};
}
inline double dot(const Point3& a, const Point3& b) {
  return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}
inline Point3 cross(const Point3& a, const Point3& b) {
  return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}

inline TriangleClosest closest_on_segment(const Point3& p, const Point3& a, const Point3& b) {
  const Point3 d = sub(b, a);
  const double dd = dot(d, d);
  const double t = dd > 0 ? dot(sub(p, a), d) / dd : 0.0;
  TriangleClosest r;
  // The end points themselves when clamped (a + 1 * (b - a) need not round to b).
  if (t <= 0)
    r.point = a;
  else if (t >= 1)
    r.point = b;
  else
    r.point = {a[0] + t * d[0], a[1] + t * d[1], a[2] + t * d[2]};
  const Point3 e = sub(p, r.point);
  r.distance_squared = dot(e, e);
  return r;
}

inline TriangleClosest closest_on_triangle(const Point3& p, const Point3& a, const Point3& b,
                                           const Point3& c) {
  const Point3 ab = sub(b, a), ac = sub(c, a), bc = sub(c, b);
  const Point3 n = cross(ab, ac);
  const double nn = dot(n, n);
  // Projection needs a plane. For a sliver of width w (|n| ~ w L), rounding in the cross product
  // tilts n by ~1e-16 L / w, so projecting errs by ~1e-16 L^2 / w, while treating the sliver as
  // its edges errs by at most w. The two balance at w ~ 1e-8 L: below that (and for collinear
  // or coincident corners, n == 0) the edges are the answer. Worst case either way ~1e-8 L.
  const double l2 = std::max({dot(ab, ab), dot(ac, ac), dot(bc, bc)});
  if (nn > kThin * kThin * l2 * l2) {
    const Point3 ap = sub(p, a), bp = sub(p, b);
    // Signed sub-areas (times |n|^2) of the projection against each edge: all >= 0 iff inside.
    const double wa = dot(n, cross(bc, bp));
    const double wb = dot(n, cross(ap, ac));
    const double wc = dot(n, cross(ab, ap));
    if (wa >= 0 && wb >= 0 && wc >= 0) {
      // Height above the plane, measured from the nearest corner: smallest operands, least
      // rounding, and exactly 0 when p is a corner (a mesh is then at distance 0 from itself).
      const Point3 cp = sub(p, c);
      const double la = dot(ap, ap), lb = dot(bp, bp), lc = dot(cp, cp);
      const double h = dot(n, la <= lb && la <= lc ? ap : (lb <= lc ? bp : cp));
      const double t = h / nn;
      TriangleClosest r;
      r.point = {p[0] - t * n[0], p[1] - t * n[1], p[2] - t * n[2]};
      r.distance_squared = h * t;  // (n.ap)^2 / |n|^2, more accurate than |p - point|^2
      return r;
    }
  }
  // Outside (or degenerate): the closest point is on the boundary.
  TriangleClosest best = closest_on_segment(p, a, b);
  const TriangleClosest s1 = closest_on_segment(p, b, c);
  if (s1.distance_squared < best.distance_squared) best = s1;
  const TriangleClosest s2 = closest_on_segment(p, c, a);
  if (s2.distance_squared < best.distance_squared) best = s2;
  return best;
}

// nanoflann dataset adaptor over one group's centroids.
struct Centroids {
  std::vector<Point3> p;
  std::size_t kdtree_get_point_count() const { return p.size(); }
  double kdtree_get_pt(std::uint32_t i, std::size_t d) const { return p[i][d]; }
  template <class Box>
  bool kdtree_get_bbox(Box&) const {
    return false;
  }
};

using Tree = nanoflann::KDTreeSingleIndexAdaptor<
    nanoflann::L2_Simple_Adaptor<double, Centroids, double, std::uint32_t>, Centroids, 3,
    std::uint32_t>;

// Triangles whose R lies in one factor-2 bucket, with their own kd-tree.
struct Group {
  Centroids centroids;         // #T
  std::vector<Real> corners;   // #T*9: a, b, c (the mesh's own values: exact)
  std::vector<double> radius;  // #T: R_t
  std::vector<Index> face;     // #T: face index in the mesh
  double r_max = 0;
  std::unique_ptr<Tree> tree;  // references `centroids`: Group is never moved once built
};

// The best triangle so far for one query; doubles as a nanoflann result set whose radius
// shrinks as better triangles are found.
struct Best {
  double d2 = kInf, d = kInf;
  Point3 point{};
  Index face = kNoFace;
};

class GroupSearch {
public:
  GroupSearch(const Group& g, const Point3& p, Best& best, double slack_abs)
      : g_(g), p_(p), best_(best), slack_abs_(slack_abs) {}

  // The nanoflann result-set interface.
  bool full() const { return true; }
  double worstDist() const { return bound2(g_.r_max); }
  bool addPoint(double centroid_d2, std::uint32_t i) {
    if (centroid_d2 > bound2(g_.radius[i])) return true;  // this triangle cannot beat best
    const Real* v = g_.corners.data() + 9 * std::size_t(i);
    const TriangleClosest r =
        closest_on_triangle(p_, {v[0], v[1], v[2]}, {v[3], v[4], v[5]}, {v[6], v[7], v[8]});
    const Index f = g_.face[i];
    if (r.distance_squared < best_.d2 || (r.distance_squared == best_.d2 && f < best_.face)) {
      best_.d2 = r.distance_squared;
      best_.d = std::sqrt(r.distance_squared);
      best_.point = r.point;
      best_.face = f;
    }
    return true;
  }

private:
  double bound2(double r) const {
    if (best_.d == kInf) return kInf;
    const double b = (best_.d + r) * (1 + kRadiusSlack) + slack_abs_;
    return b * b;
  }
  const Group& g_;
  const Point3& p_;
  Best& best_;
  double slack_abs_;
};

}  // namespace

TriangleClosest closest_point_on_triangle(const Point3& p, const Point3& a, const Point3& b,
                                          const Point3& c) {
  return closest_on_triangle(p, a, b, c);
}

class TriangleLocator::Impl {
public:
  explicit Impl(const MeshView& m) {
    check_view("TriangleLocator", m);
    const Index nf = m.num_faces();
    if (nf == 0) return;
    const Index* t = m.triangles.data();
    // A corner at infinity (or NaN) would make every search radius infinite: each query would
    // visit every face.
    for (std::size_t c = 0; c < 3 * std::size_t(nf); ++c) {
      const Index i = t[c];
      if (!std::isfinite(m.x[i]) || !std::isfinite(m.y[i]) || !std::isfinite(m.z[i]))
        throw InvalidInput("TriangleLocator: vertex " + std::to_string(i) + " of face " +
                           std::to_string(c / 3) + " has a coordinate that is not finite");
    }
    // Per face: centroid, R, and the bucket key floor(log2 R).
    std::vector<Point3> cen(nf);
    std::vector<double> rad(nf);
    tbb::parallel_for(tbb::blocked_range<Index>(0, nf, 4096), [&](const auto& r) {
      for (Index f = r.begin(); f < r.end(); ++f) {
        Point3 v[3];
        for (int k = 0; k < 3; ++k) {
          const Index i = t[3 * std::size_t(f) + k];
          v[k] = {m.x[i], m.y[i], m.z[i]};
        }
        cen[f] = {(v[0][0] + v[1][0] + v[2][0]) / 3, (v[0][1] + v[1][1] + v[2][1]) / 3,
                  (v[0][2] + v[1][2] + v[2][2]) / 3};
        double r2 = 0;
        for (const Point3& q : v) {
          const Point3 e = sub(q, cen[f]);
          r2 = std::max(r2, dot(e, e));
        }
        rad[f] = std::sqrt(r2);
      }
    });
    double r_all = 0, scale = 0;
    for (Index f = 0; f < nf; ++f) {
      r_all = std::max(r_all, rad[f]);
      for (int d = 0; d < 3; ++d) scale = std::max(scale, std::abs(cen[f][d]) + rad[f]);
    }
    slack_abs_ = scale * 1e-12;
    // Bucket b holds R in (r_all / 2^(b+1), r_all / 2^b]; the last bucket takes everything
    // smaller (those triangles are so small that their R hardly widens the search).
    auto bucket = [&](double r) {
      if (!(r > 0) || r_all <= 0) return kMaxGroups - 1;
      const double b = std::floor(std::log2(r_all / r));  // clamped before it becomes an int
      return b >= kMaxGroups - 1 ? kMaxGroups - 1 : b > 0 ? int(b) : 0;
    };
    std::vector<Index> count(kMaxGroups, 0);
    std::vector<int> key(nf);
    for (Index f = 0; f < nf; ++f) ++count[key[f] = bucket(rad[f])];
    std::vector<int> slot(kMaxGroups, -1);
    for (int b = 0; b < kMaxGroups; ++b) {
      if (count[b] == 0) continue;
      slot[b] = int(groups_.size());
      auto g = std::make_unique<Group>();
      g->centroids.p.reserve(count[b]);
      g->corners.reserve(9 * std::size_t(count[b]));
      g->radius.reserve(count[b]);
      g->face.reserve(count[b]);
      groups_.push_back(std::move(g));
    }
    for (Index f = 0; f < nf; ++f) {
      Group& g = *groups_[std::size_t(slot[key[f]])];
      g.centroids.p.push_back(cen[f]);
      g.radius.push_back(rad[f]);
      g.r_max = std::max(g.r_max, rad[f]);
      g.face.push_back(f);
      for (int k = 0; k < 3; ++k) {
        const Index i = t[3 * std::size_t(f) + k];
        g.corners.insert(g.corners.end(), {m.x[i], m.y[i], m.z[i]});
      }
    }
    // Trees are built serially by nanoflann (deterministic); the groups in parallel.
    tbb::parallel_for(std::size_t(0), groups_.size(), [&](std::size_t k) {
      Group& g = *groups_[k];
      g.tree = std::make_unique<Tree>(3, g.centroids,
                                      nanoflann::KDTreeSingleIndexAdaptorParams(kLeafSize));
    });
    // Query order: the most populous group first (its nearest triangle gives a tight bound for
    // the rest), then by increasing R.
    order_.resize(groups_.size());
    std::iota(order_.begin(), order_.end(), std::size_t(0));
    const auto largest = std::max_element(
        groups_.begin(), groups_.end(),
        [](const auto& a, const auto& b) { return a->face.size() < b->face.size(); });
    const std::size_t first = std::size_t(largest - groups_.begin());
    std::sort(order_.begin(), order_.end(), [&](std::size_t a, std::size_t b) {
      if ((a == first) != (b == first)) return a == first;
      return groups_[a]->r_max < groups_[b]->r_max;
    });
    num_faces_ = nf;
  }

  TriangleLocator::Hit closest(const Point3& p) const {
    Best best;
    const nanoflann::SearchParams params(0, 0.0f, false);
    for (std::size_t k : order_) {
      const Group& g = *groups_[k];
      GroupSearch search(g, p, best, slack_abs_);
      g.tree->findNeighbors(search, p.data(), params);
    }
    TriangleLocator::Hit h;
    h.point = best.point;
    h.distance = best.d;
    h.face = best.face;
    return h;
  }

  Index num_faces_ = 0;

private:
  std::vector<std::unique_ptr<Group>> groups_;
  std::vector<std::size_t> order_;
  double slack_abs_ = 0;
};

TriangleLocator::TriangleLocator(const MeshView& mesh) : impl_(std::make_unique<Impl>(mesh)) {}
TriangleLocator::~TriangleLocator() = default;
TriangleLocator::TriangleLocator(TriangleLocator&&) noexcept = default;
TriangleLocator& TriangleLocator::operator=(TriangleLocator&&) noexcept = default;

Index TriangleLocator::num_faces() const {
  return impl_->num_faces_;
}

TriangleLocator::Hit TriangleLocator::closest(const Point3& p) const {
  return impl_->closest(p);
}

void TriangleLocator::distances(Span<const Real> x, Span<const Real> y, Span<const Real> z,
                                Span<double> out, Span<const std::uint8_t> vertex_flags,
                                Span<Index> faces) const {
  const std::size_t n = x.size();
  if (y.size() != n || z.size() != n || out.size() != n ||
      (!vertex_flags.empty() && vertex_flags.size() != n) || (!faces.empty() && faces.size() != n))
    throw InvalidInput("TriangleLocator::distances: x, y, z, out, vertex_flags, faces have " +
                       std::to_string(x.size()) + ", " + std::to_string(y.size()) + ", " +
                       std::to_string(z.size()) + ", " + std::to_string(out.size()) + ", " +
                       std::to_string(vertex_flags.size()) + ", " +
                       std::to_string(faces.size()) +
                       " elements; expected equal sizes (vertex_flags and faces may be empty)");
  const Impl& impl = *impl_;
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, kQueryGrain), [&](const auto& r) {
    for (std::size_t i = r.begin(); i < r.end(); ++i) {
      if (!vertex_flags.empty() && (vertex_flags[i] & kIsolated)) {
        out[i] = std::numeric_limits<double>::quiet_NaN();
        if (!faces.empty()) faces[i] = kNoFace;
        continue;
      }
      const Hit h = impl.closest({x[i], y[i], z[i]});
      out[i] = h.distance;
      if (!faces.empty()) faces[i] = h.face;
    }
  });
}

}  // namespace psm
