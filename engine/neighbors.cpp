// Point kd-tree with radius search.
//
// Based on: J. L. Blanco, P. K. Rai, nanoflann (2014), a header-only kd-tree after FLANN
// (M. Muja, D. Lowe, "Scalable nearest neighbor algorithms for high dimensional data", 2014):
// the tree adaptor reads our SoA copy directly; a custom result set collects indices only (no
// (index, distance) pairs to allocate and sort by distance), then they are sorted by index.
#include "engine/neighbors.hpp"

#include "engine/buffer.hpp"

#include <nanoflann.hpp>

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

namespace psm {

namespace {

// nanoflann's dataset interface over SoA coordinates (float storage, double arithmetic).
struct SoaCloud {
  Buffer<Real> x, y, z;  // huge pages, no zero fill
  std::size_t kdtree_get_point_count() const { return x.size(); }
  double kdtree_get_pt(Index i, std::size_t d) const {
    return d == 0 ? double(x[i]) : d == 1 ? double(y[i]) : double(z[i]);
  }
  template <class BBox>
  bool kdtree_get_bbox(BBox&) const {
    return false;
  }  // let nanoflann compute it
};

using Tree = nanoflann::KDTreeSingleIndexAdaptor<
    nanoflann::L2_Simple_Adaptor<double, SoaCloud, double, Index>, SoaCloud, 3, Index>;

// Collects the indices with squared distance < r2 (the interface nanoflann's searches call).
class IndexCollector {
 public:
  IndexCollector(double r2, std::vector<Index>& out) : r2_(r2), out_(out) {}
  void init() { out_.clear(); }
  std::size_t size() const { return out_.size(); }
  bool full() const { return true; }
  bool addPoint(double d2, Index i) {
    if (d2 < r2_) out_.push_back(i);
    return true;  // keep searching: every point in the ball is wanted
  }
  double worstDist() const { return r2_; }

 private:
  double r2_;
  std::vector<Index>& out_;
};

constexpr std::size_t kLeafSize = 10;  // points per leaf: nanoflann's default, good for 3D

}  // namespace

class PointIndex::Impl {
 public:
  SoaCloud cloud;
  Tree tree;
  explicit Impl(SoaCloud c)
      : cloud(std::move(c)), tree(3, cloud, nanoflann::KDTreeSingleIndexAdaptorParams(kLeafSize)) {}
};

PointIndex::PointIndex(Span<const Real> x, Span<const Real> y, Span<const Real> z) {
  if (x.size() != y.size() || x.size() != z.size())
    throw InvalidInput("PointIndex: x, y, z have " + std::to_string(x.size()) + ", " +
                       std::to_string(y.size()) + ", " + std::to_string(z.size()) +
                       " elements; expected equal sizes");
  if (x.size() >= std::numeric_limits<Index>::max())
    throw InvalidInput("PointIndex: " + std::to_string(x.size()) + " points exceed 32-bit indices");
  SoaCloud c;
  c.x.assign(x.begin(), x.end());
  c.y.assign(y.begin(), y.end());
  c.z.assign(z.begin(), z.end());
  impl_ = std::make_unique<Impl>(std::move(c));  // builds the tree
}

PointIndex::~PointIndex() = default;
PointIndex::PointIndex(PointIndex&&) noexcept = default;
PointIndex& PointIndex::operator=(PointIndex&&) noexcept = default;

Index PointIndex::size() const {
  return Index(impl_->cloud.x.size());
}

void PointIndex::radius_search(const std::array<double, 3>& q, double radius,
                               std::vector<Index>& out) const {
  out.clear();
  if (!(radius > 0) || impl_->cloud.x.empty()) return;
  IndexCollector hits(radius * radius, out);
  // eps = 0: exact search; sorted is irrelevant for a custom result set.
  impl_->tree.findNeighbors(hits, q.data(), nanoflann::SearchParams(32, 0.0f, false));
  std::sort(out.begin(), out.end());
}

}  // namespace psm
