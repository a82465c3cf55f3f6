// Smoothing quality metrics (SPEC section 3).
//
// Based on: A. Belyaev and Y. Ohtake, "A comparison of mesh smoothing methods", Israel-Korea
// Bi-National Conference on Geometric Modeling and Computer Graphics, 2003: the error
// Ev = sqrt( (1 / A(M')) sum_{v in M'} A(v) dist(v, M)^2 ), M the clean mesh, M' the smoothed
// one, A(v) the area of the faces of M' around v (here one third of it: the barycentric share,
// so that sum_v A(v) = A(M')), dist the distance to the closest point of M's triangles. The
// closest points come from TriangleLocator (exact, see triangle_locator.cpp). Volumes by the
// divergence theorem (sum of signed tetrahedra over the faces).
//
// Determinism: per-vertex / per-face terms are reduced over fixed chunks of kChunk elements,
// chunk results combined serially in chunk order; max is order-free.
#include "engine/metrics.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_invoke.h>
#include <tbb/parallel_reduce.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <string>
#include <vector>

#include "engine/buffer.hpp"
#include "engine/triangle_locator.hpp"

namespace psm {
namespace {

constexpr Index kChunk = 4096;

struct Vec {
  double x, y, z;
};
inline Vec corner(const MeshView& m, Index i) {
  return {m.x[i], m.y[i], m.z[i]};
}
inline Vec sub(Vec a, Vec b) {
  return {a.x - b.x, a.y - b.y, a.z - b.z};
}
inline Vec cross(Vec a, Vec b) {
  return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
inline double dot(Vec a, Vec b) {
  return a.x * b.x + a.y * b.y + a.z * b.z;
}
inline double norm(Vec a) {
  return std::sqrt(dot(a, a));
}

// (b - a) x (c - a) of face f: twice the area times the unit normal.
inline Vec face_cross(const MeshView& m, std::size_t f) {
  const Index* t = m.triangles.data() + 3 * f;
  const Vec a = corner(m, t[0]);
  return cross(sub(corner(m, t[1]), a), sub(corner(m, t[2]), a));
}

// Fixed-chunk deterministic sum: chunk c covers [c * kChunk, min(n, (c+1) * kChunk)); part(b, e)
// returns T with operator+=; chunk results are added in chunk order.
template <class T, class Part>
T chunked_sum(Index n, Part part) {
  const Index chunks = (n + kChunk - 1) / kChunk;
  std::vector<T> partial(chunks);
  tbb::parallel_for(Index(0), chunks,
                    [&](Index c) { partial[c] = part(c * kChunk, std::min(n, (c + 1) * kChunk)); });
  T total{};
  for (const T& p : partial) total += p;
  return total;
}

struct EvSum {
  double weighted = 0, area = 0, max_dist = 0;
  EvSum& operator+=(const EvSum& o) {
    weighted += o.weighted;
    area += o.area;
    max_dist = std::max(max_dist, o.max_dist);
    return *this;
  }
};

struct AngleSum {
  double degrees = 0;
  Index faces = 0, skipped = 0, unmatched = 0;
  AngleSum& operator+=(const AngleSum& o) {
    degrees += o.degrees;
    faces += o.faces;
    skipped += o.skipped;
    unmatched += o.unmatched;
    return *this;
  }
};

// Face f of a and of b has the same three vertices (in any order: a flipped face still matches).
bool same_corners(const MeshView& a, const MeshView& b, Index f) {
  Index p[3] = {a.triangles[3 * f], a.triangles[3 * f + 1], a.triangles[3 * f + 2]};
  Index q[3] = {b.triangles[3 * f], b.triangles[3 * f + 1], b.triangles[3 * f + 2]};
  std::sort(p, p + 3);
  std::sort(q, q + 3);
  return p[0] == q[0] && p[1] == q[1] && p[2] == q[2];
}

struct Max {
  double v = 0;
  Max& operator+=(const Max& o) {
    v = std::max(v, o.v);
    return *this;
  }
};

void validate(const MeshView& m, const char* what) {
  const std::size_t n = m.x.size();
  if (m.y.size() != n || m.z.size() != n || m.vertex_flags.size() != n ||
      m.vf_offsets.size() != n + 1 || m.triangles.size() % 3 != 0 ||
      m.vf.size() != m.triangles.size())
    throw InvalidInput(
        std::string("evaluate: ") + what + " view is inconsistent (x " + std::to_string(n) +
        ", y " + std::to_string(m.y.size()) + ", z " + std::to_string(m.z.size()) +
        ", vertex_flags " + std::to_string(m.vertex_flags.size()) + ", vf_offsets " +
        std::to_string(m.vf_offsets.size()) + ", triangles " + std::to_string(m.triangles.size()) +
        ", vf " + std::to_string(m.vf.size()) + "); build it with build_mesh()");
  if (m.num_faces() == 0)
    throw InvalidInput(std::string("evaluate: ") + what +
                       " has no faces; the metrics need a surface");
  // A diverged result (a coordinate at infinity or NaN) has no distance to measure.
  for (std::size_t i = 0; i < n; ++i)
    if (!(m.vertex_flags[i] & kIsolated) &&
        !(std::isfinite(m.x[i]) && std::isfinite(m.y[i]) && std::isfinite(m.z[i])))
      throw InvalidInput(std::string("evaluate: ") + what + " vertex " + std::to_string(i) +
                         " has a coordinate that is not finite (" + std::to_string(m.x[i]) +
                         ", " + std::to_string(m.y[i]) + ", " + std::to_string(m.z[i]) + ")");
}

bool closed_manifold(const MeshView& m) {
  for (std::uint8_t f : m.vertex_flags)
    if (f & (kBoundary | kNonManifold)) return false;
  return true;
}

// Max over non-isolated vertices of d[i] (NaN where isolated).
double max_distance(const MeshView& m, const Buffer<double>& d) {
  return chunked_sum<Max>(m.num_vertices(),
                          [&](Index b, Index e) {
                            Max r;
                            for (Index i = b; i < e; ++i)
                              if (!(m.vertex_flags[i] & kIsolated)) r.v = std::max(r.v, d[i]);
                            return r;
                          })
      .v;
}

// Surface samples of the Hausdorff distance (HausdorffSampling::surface), beyond the vertices.
// Parts of edge length l at spacing h: at least 2 (the midpoint), capped so that a spacing far
// below the edge (before the budget coarsens it) cannot overflow the count.
inline double edge_parts(double l, double h) {
  return std::clamp(std::ceil(l / h), 2.0, double(1 << 24));
}
inline double face_order(const MeshView& m, std::size_t f, double h) {
  const Index* t = m.triangles.data() + 3 * f;
  const Vec a = corner(m, t[0]), b = corner(m, t[1]), c = corner(m, t[2]);
  const double l = std::max({norm(sub(b, a)), norm(sub(c, b)), norm(sub(a, c))});
  return std::clamp(std::ceil(l / h), 3.0, double(1 << 24));
}

// Calls on_edge(i, j) for every edge of m once (i < j, from i's sorted ring) in vertices
// [b, e).
template <class F>
void for_edges(const MeshView& m, Index b, Index e, F&& on_edge) {
  for (Index i = b; i < e; ++i)
    for (Index k = m.vv_offsets[i]; k < m.vv_offsets[i + 1]; ++k)
      if (m.vv[k] > i) on_edge(i, m.vv[k]);
}

// Samples beyond the vertices at spacing h (fixed chunks summed in order: the same bits for any
// thread count, which keeps the choice of h deterministic).
double surface_samples(const MeshView& m, double h) {
  const double edges = chunked_sum<double>(m.num_vertices(), [&](Index b, Index e) {
    double s = 0;
    for_edges(m, b, e, [&](Index i, Index j) {
      s += edge_parts(norm(sub(corner(m, j), corner(m, i))), h) - 1;
    });
    return s;
  });
  const double faces = chunked_sum<double>(m.num_faces(), [&](Index b, Index e) {
    double s = 0;
    for (Index f = b; f < e; ++f) {
      const double n = face_order(m, f, h);
      s += (n - 1) * (n - 2) / 2;
    }
    return s;
  });
  return edges + faces;
}

// The spacing for sampling m: h0, coarsened until the samples fit the budget (or every edge
// and face is down to its midpoint and centroid, which the budget does not cut). NaN, for no
// surface samples, where the count is not finite (evaluate refuses such coordinates first).
double sample_spacing(const MeshView& m, double h0, double budget) {
  double h = h0;
  // At infinite spacing: one midpoint an edge (the ring CSR holds each edge twice) and one
  // centroid a face.
  const double least = 0.5 * double(m.vv.size()) + double(m.num_faces());
  double n = surface_samples(m, h);
  if (!std::isfinite(n)) return std::numeric_limits<double>::quiet_NaN();
  for (; n > budget && n > least; n = surface_samples(m, h))
    h *= std::max(1.125, std::sqrt(n / budget));
  return h;
}

// The distance of p to face f of `to` (the locator's own primitive, on the same values: the
// locator's distance, a minimum over the faces, is never larger).
double face_distance(const MeshView& to, Index f, const Vec& p) {
  if (f >= to.num_faces()) return std::numeric_limits<double>::infinity();
  const Index* t = to.triangles.data() + 3 * std::size_t(f);
  auto at = [&](Index i) { return Point3{to.x[i], to.y[i], to.z[i]}; };
  return std::sqrt(closest_point_on_triangle({p.x, p.y, p.z}, at(t[0]), at(t[1]), at(t[2]))
                       .distance_squared);
}

// Max distance to the surface `to` (its locator `loc`) over the surface samples of m at spacing
// h, or `floor` (a max already reached, at the vertices) if none is farther. `near`: the face of
// `to` closest to each vertex of m. A sample whose distance to some face of `to` (the near face
// of one of its corners, or a face around the first one's) is at most the max so far cannot
// raise it, and is not queried (the queried distance is a minimum over all faces): the same
// result as querying all (max is order-free), with queries saved where the surfaces are close.
double sampled_max(const MeshView& m, const TriangleLocator& loc, const MeshView& to,
                   const Index* near, double h, double floor) {
  using Range = tbb::blocked_range<Index>;
  auto farther = [&](const Vec& p, const Index* v, int nv, double acc) {
    double bound = std::numeric_limits<double>::infinity();
    for (int k = 0; k < nv && bound > acc; ++k)
      bound = std::min(bound, face_distance(to, near[v[k]], p));
    // Then the faces around the first corner's near face (a sample between two vertices is
    // often nearest a neighbour of their near faces).
    const Index f0 = near[v[0]];
    if (bound > acc && f0 < to.num_faces())
      for (int c = 0; c < 3 && bound > acc; ++c) {
        const Index w = to.triangles[3 * std::size_t(f0) + std::size_t(c)];
        for (Index q = to.vf_offsets[w]; q < to.vf_offsets[w + 1] && bound > acc; ++q)
          bound = std::min(bound, face_distance(to, to.vf[q] / 3, p));
      }
    return bound > acc ? std::max(acc, loc.closest({p.x, p.y, p.z}).distance) : acc;
  };
  const double on_edges = tbb::parallel_reduce(
      Range(0, m.num_vertices(), 256), floor,
      [&](const Range& r, double acc) {
        for_edges(m, r.begin(), r.end(), [&](Index i, Index j) {
          const Vec a = corner(m, i), d = sub(corner(m, j), a);
          const double parts = edge_parts(norm(d), h);
          const Index ends[2] = {i, j};
          for (double s = 1; s < parts; ++s) {
            const double t = s / parts;
            acc = farther({a.x + t * d.x, a.y + t * d.y, a.z + t * d.z}, ends, 2, acc);
          }
        });
        return acc;
      },
      [](double a, double b) { return std::max(a, b); });
  const double in_faces = tbb::parallel_reduce(
      Range(0, m.num_faces(), 64), floor,
      [&](const Range& r, double acc) {
        for (Index f = r.begin(); f < r.end(); ++f) {
          const Index* t = m.triangles.data() + 3 * std::size_t(f);
          const Vec a = corner(m, t[0]), u = sub(corner(m, t[1]), a), v = sub(corner(m, t[2]), a);
          const double n = face_order(m, f, h);
          for (double j = 1; j < n - 1; ++j)
            for (double k = 1; j + k < n; ++k) {
              const double s = j / n, q = k / n;
              acc = farther({a.x + s * u.x + q * v.x, a.y + s * u.y + q * v.y,
                             a.z + s * u.z + q * v.z},
                            t, 3, acc);
            }
        }
        return acc;
      },
      [](double a, double b) { return std::max(a, b); });
  return std::max(on_edges, in_faces);
}

}  // namespace

double signed_volume(const MeshView& m, const std::array<double, 3>& origin) {
  check_view("signed_volume", m);
  const Vec o{origin[0], origin[1], origin[2]};
  return chunked_sum<double>(m.num_faces(),
                             [&](Index b, Index e) {
                               double s = 0;
                               for (Index f = b; f < e; ++f) {
                                 const Index* t = m.triangles.data() + 3 * std::size_t(f);
                                 const Vec a = sub(corner(m, t[0]), o),
                                           bb = sub(corner(m, t[1]), o),
                                           c = sub(corner(m, t[2]), o);
                                 s += dot(a, cross(bb, c));
                               }
                               return s;
                             }) /
         6.0;
}

class Evaluator::Impl {
public:
  explicit Impl(const MeshView& ref) : ref_(ref), locator_((validate(ref, "reference"), ref)) {
    mean_edge_ = mean_edge_length(ref);
    const BoundingBox box = bounding_box(ref);
    for (int d = 0; d < 3; ++d) origin_[d] = 0.5 * (box.min[d] + box.max[d]);
    diagonal_ = box.diagonal();
    volume_ = signed_volume(ref, origin_);
    closed_ = closed_manifold(ref);
  }

  // cand_prebuilt: the candidate's locator if the caller already has one (evaluate() builds it
  // alongside the reference's), else null.
  QualityReport evaluate(const MeshView& cand, const EvalOptions& opt,
                         const TriangleLocator* cand_prebuilt = nullptr) const {
    validate(cand, "candidate");
    const bool surface = opt.hausdorff_sampling == HausdorffSampling::surface;
    if (surface && !(opt.hausdorff_spacing_rel > 0 && std::isfinite(opt.hausdorff_spacing_rel)))
      throw InvalidInput("evaluate: hausdorff_spacing_rel must be > 0 and finite, got " +
                         std::to_string(opt.hausdorff_spacing_rel));
    QualityReport q;
    q.mean_edge_ref = mean_edge_;
    const Index nv = cand.num_vertices();

    // Candidate -> reference distances, and (concurrently) the candidate's locator for the
    // other direction. Both are deterministic on their own.
    // Each vertex's nearest face too, which bounds the surface samples near it (sampled_max).
    Buffer<double> dist(nv);
    Buffer<Index> near(surface ? nv : 0);
    std::unique_ptr<TriangleLocator> cand_owned;
    const TriangleLocator* cand_locator = opt.two_sided_hausdorff ? cand_prebuilt : nullptr;
    tbb::parallel_invoke(
        [&] {
          locator_.distances(cand.x, cand.y, cand.z, dist, cand.vertex_flags,
                             Span<Index>(near.data(), near.size()));
        },
        [&] {
          if (opt.two_sided_hausdorff && !cand_locator)
            cand_owned = std::make_unique<TriangleLocator>(cand);
        });
    if (cand_owned) cand_locator = cand_owned.get();

    // Ev: per-face areas first (each face once), then per-vertex barycentric areas gathered
    // over the sorted incident corners.
    const Index nf = cand.num_faces();
    Buffer<double> area(nf);
    tbb::parallel_for(Index(0), (nf + kChunk - 1) / kChunk, [&](Index c) {
      const Index e = std::min(nf, (c + 1) * kChunk);
      for (Index f = c * kChunk; f < e; ++f) area[f] = 0.5 * norm(face_cross(cand, f));
    });
    const EvSum ev = chunked_sum<EvSum>(nv, [&](Index b, Index e) {
      EvSum s;
      for (Index i = b; i < e; ++i) {
        if (cand.vertex_flags[i] & kIsolated) continue;
        double a = 0;
        for (Index p = cand.vf_offsets[i]; p < cand.vf_offsets[i + 1]; ++p)
          a += area[cand.vf[p] / 3];
        a /= 3;
        s.weighted += a * dist[i] * dist[i];
        s.area += a;
        s.max_dist = std::max(s.max_dist, dist[i]);
      }
      return s;
    });
    if (ev.area > 0) q.ev = std::sqrt(ev.weighted / ev.area);
    if (mean_edge_ > 0) q.ev_rel = q.ev / mean_edge_;
    q.hausdorff_cand_to_ref = ev.max_dist;
    // Surface samples: one spacing h0 for both directions, from the finer mesh (of the two mean
    // edges that are positive and finite: a mesh collapsed to points has none); each direction
    // coarsened on its own if its samples would outgrow the budget.
    double finer = std::numeric_limits<double>::infinity();
    if (surface)  // (the candidate's mean edge is a pass of its own: only when it is needed)
      for (const double e : {mean_edge_, mean_edge_length(cand)})
        if (e > 0 && e < finer) finer = e;
    const double h0 = opt.hausdorff_spacing_rel * finer;
    const bool sample_surface = surface && h0 > 0 && std::isfinite(h0);
    const double budget =
        kHausdorffSampleBudget * (double(nv) + double(ref_.num_vertices())) + 65536;
    // m's samples against `to` (its locator `loc`; near: to's face nearest each vertex of m),
    // from the max at m's vertices.
    auto sample = [&](const MeshView& m, const TriangleLocator& loc, const MeshView& to,
                      const Buffer<Index>& to_near, double at_vertices) {
      const double h = sample_spacing(m, h0, budget);
      if (!(h > 0)) return at_vertices;  // NaN: not sampled
      q.hausdorff_spacing = std::isnan(q.hausdorff_spacing) ? h : std::max(q.hausdorff_spacing, h);
      return sampled_max(m, loc, to, to_near.data(), h, at_vertices);
    };
    if (sample_surface)
      q.hausdorff_cand_to_ref = sample(cand, locator_, ref_, near, q.hausdorff_cand_to_ref);

    if (cand_locator) {
      Buffer<double> back(ref_.num_vertices());
      Buffer<Index> back_near(surface ? ref_.num_vertices() : 0);
      cand_locator->distances(ref_.x, ref_.y, ref_.z, back, ref_.vertex_flags,
                              Span<Index>(back_near.data(), back_near.size()));
      q.hausdorff_ref_to_cand = max_distance(ref_, back);
      if (sample_surface)
        q.hausdorff_ref_to_cand =
            sample(ref_, *cand_locator, cand, back_near, q.hausdorff_ref_to_cand);
      q.hausdorff = std::max(q.hausdorff_cand_to_ref, q.hausdorff_ref_to_cand);
    } else {
      q.hausdorff = q.hausdorff_cand_to_ref;
    }

    // Normal error, faces matched by index: only where face f has the same vertices in both
    // meshes (a reordered face list would compare unrelated faces). atan2(|n x m|, n.m) rather
    // than acos of the normalised dot product: accurate for small angles too, and needs no
    // clamping.
    if (nf == ref_.num_faces()) {
      const AngleSum s = chunked_sum<AngleSum>(nf, [&](Index b, Index e) {
        AngleSum r;
        for (Index f = b; f < e; ++f) {
          if (!same_corners(ref_, cand, f)) {
            ++r.unmatched;
            continue;
          }
          const Vec n = face_cross(ref_, f), m = face_cross(cand, f);
          const double nn = dot(n, n), mm = dot(m, m);
          if (nn == 0 || mm == 0) {
            ++r.skipped;
            continue;
          }
          r.degrees += std::atan2(norm(cross(n, m)), dot(n, m)) * (180.0 / std::numbers::pi);
          ++r.faces;
        }
        return r;
      });
      q.normal_faces_unmatched = s.unmatched;
      if (s.unmatched == 0) {
        q.normal_faces = s.faces;
        q.normal_skipped_faces = s.skipped;
        if (s.faces > 0) q.normal_error_deg = s.degrees / s.faces;
      }
    }

    q.volume_ref = volume_;
    q.volume_cand = signed_volume(cand, origin_);
    if (std::abs(volume_) > 1e-12 * diagonal_ * diagonal_ * diagonal_)
      q.volume_change = (q.volume_cand - volume_) / std::abs(volume_);
    q.closed = closed_ && closed_manifold(cand);

    // Vertices pair by index only where the faces do too (a reordered vertex list, as an STL
    // round trip makes, would pair unrelated vertices).
    if (nv == ref_.num_vertices() && nf == ref_.num_faces() && q.normal_faces_unmatched == 0) {
      q.max_displacement = chunked_sum<Max>(nv, [&](Index b, Index e) {
                             Max r;
                             for (Index i = b; i < e; ++i)
                               r.v = std::max(r.v, norm(sub(corner(cand, i), corner(ref_, i))));
                             return r;
                           }).v;
    }
    return q;
  }

private:
  MeshView ref_;
  TriangleLocator locator_;
  double mean_edge_ = 0, diagonal_ = 0, volume_ = 0;
  std::array<double, 3> origin_{};
  bool closed_ = false;
};

Evaluator::Evaluator(const MeshView& reference) : impl_(std::make_unique<Impl>(reference)) {}
Evaluator::~Evaluator() = default;
Evaluator::Evaluator(Evaluator&&) noexcept = default;
Evaluator& Evaluator::operator=(Evaluator&&) noexcept = default;

QualityReport Evaluator::evaluate(const MeshView& candidate, const EvalOptions& options) const {
  return impl_->evaluate(candidate, options);
}

QualityReport evaluate(const MeshView& reference, const MeshView& candidate,
                       const EvalOptions& options) {
  // Validate both before the (costly) kd-trees are built; then build the two concurrently
  // (each tree build is mostly serial).
  validate(reference, "reference");
  validate(candidate, "candidate");
  std::unique_ptr<Evaluator> ev;
  std::unique_ptr<TriangleLocator> cand_locator;
  tbb::parallel_invoke([&] { ev = std::make_unique<Evaluator>(reference); },
                       [&] {
                         if (options.two_sided_hausdorff)
                           cand_locator = std::make_unique<TriangleLocator>(candidate);
                       });
  return ev->impl_->evaluate(candidate, options, cand_locator.get());
}

}  // namespace psm
