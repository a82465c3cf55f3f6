// Unbiased risk estimate of the robust iterates (risk.hpp).
#include "engine/risk.hpp"

#include "engine/detail/psm_kernels.hpp"
#include "engine/detail/psm_robust_kernels.hpp"
#include "engine/detail/point_cells.hpp"
#include "engine/detail/vertex_normal.hpp"
#include "engine/smoother.hpp"  // detail::check_view

#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <string>

namespace psm {
namespace {

constexpr Index kChunk = 8192;
constexpr std::uint64_t kProbeSeed = 0x9e0be5;  // any fixed value

// Sums of f(begin, end) (two of them) over fixed chunks, combined in chunk order: the same bits
// for any thread count.
template <class F>
std::array<double, 2> chunked_sums(Index n, F&& f) {
  const Index chunks = (n + kChunk - 1) / kChunk;
  std::vector<std::array<double, 2>> part(chunks);
  tbb::parallel_for(Index(0), chunks,
                    [&](Index c) { part[c] = f(c * kChunk, std::min(n, (c + 1) * kChunk)); });
  std::array<double, 2> s{0, 0};
  for (const auto& v : part) s[0] += v[0], s[1] += v[1];
  return s;
}

}  // namespace

RiskTracker::RiskTracker(const MeshView& input, double sigma) : mesh_(input), sigma_(sigma) {
  if (!(sigma >= 0) || !std::isfinite(sigma))
    throw InvalidInput("RiskTracker: sigma is " + detail::num(sigma) +
                       "; expected a finite value >= 0 (mesh units)");
  detail::check_view("RiskTracker", input);
  const Index n = input.num_vertices();
  normal_.assign(3 * std::size_t(n), 0.0f);
  probe_.assign(3 * std::size_t(n), Real(0));
  sign_.assign(n, 0.0f);
  const detail::PointCells cells(input);
  tbb::parallel_for(Index(0), n, [&](Index i) {
    double v[3];
    if (!std::isfinite(input.x[i]) || !std::isfinite(input.y[i]) || !std::isfinite(input.z[i]))
      return;
    if (!detail::unit_vertex_normal(input, i, v)) return;
    // Drawn per cell of the input position, not per index: a renumbered, moved or scaled mesh
    // gets the same probe, and with it the same stop and stage (point_cells.hpp;
    // Risk.TheDefaultSmoothDoesNotDependOnNumberingPlaceOrScale).
    const std::uint64_t w = cells.word(kProbeSeed, input.x[i], input.y[i], input.z[i]);
    const float p = (w >> 63) ? 1.0f : -1.0f;
    sign_[i] = p;
    for (int d = 0; d < 3; ++d) {
      normal_[3 * std::size_t(i) + d] = float(v[d]);
      probe_[std::size_t(d) * n + i] = Real(p * float(v[d]));
    }
  });
  Index with = 0;
  for (const float p : sign_) with += p != 0;
  probed_ = with;
}

double RiskTracker::initial_risk() const {
  // p . J_0 p counts the probed vertices (each p_i n_i has unit length).
  const Index n = mesh_.num_vertices();
  return n == 0 ? 0.0 : sigma_ * sigma_ * (2.0 * double(probed_) / double(n) - 1.0);
}

double RiskTracker::advance(StepWorkspace& ws, double back_step, Span<const Real> x,
                            Span<const Real> y, Span<const Real> z) {
  const Index n = mesh_.num_vertices();
  if (x.size() != std::size_t(n) || y.size() != std::size_t(n) || z.size() != std::size_t(n))
    throw InvalidInput("RiskTracker::advance: the iterate has " + std::to_string(x.size()) +
                       " vertices, the mesh " + std::to_string(n));
  const Real* w = detail::robust_slot_weights(ws, mesh_);
  if (!w)
    throw InvalidInput("RiskTracker::advance: the workspace holds no Variant::robust step of "
                       "this mesh");
  if (n == 0) return initial_risk();
  // J_k p = B W J_{k-1} p: the forward map is the back-step kernel with factor +1
  // (v + (W v - v) = W v, the weights summing to 1), then the back step itself. The kernel reads
  // packed points (one vector load per neighbour): the probe is packed first, the forward map
  // writes its result packed for the back step.
  // The new probe goes into previous_, then the two swap: previous_ keeps J_{k-1} p.
  const bool back = back_step > 0;
  if (previous_.size() != 3 * std::size_t(n)) previous_.resize(3 * std::size_t(n));
  // The two packed arrays live in the step's workspace where it has room (its face records,
  // dead until the next step rewrites them), else in the tracker's own buffers.
  detail::Point4* pk = nullptr;
  detail::Point4* fk = nullptr;
  const std::size_t arrays = back ? 2 : 1;
  if (void* at = detail::robust_step_scratch(ws, mesh_, arrays * n * sizeof(Point4))) {
    packed_ = Buffer<Point4>(), packed_front_ = Buffer<Point4>();
    pk = static_cast<detail::Point4*>(at);
    fk = pk + n;
  } else {
    if (packed_.size() != std::size_t(n)) packed_.resize(n);
    if (back && packed_front_.size() != std::size_t(n)) packed_front_.resize(n);
    pk = packed_.data();
    fk = packed_front_.data();
  }
  const Real* ox = probe_.data();
  Real* px = previous_.data();
  const detail::Coords o{ox, ox + n, ox + 2 * std::size_t(n)};
  tbb::parallel_for(tbb::blocked_range<Index>(0, n, kChunk),
                    [&](const tbb::blocked_range<Index>& r) {
                      detail::pack_range(o, r.begin(), r.end(), pk, false);
                    });
  // Without a back step the forward map's result is the new probe; with one it is only read
  // packed, and previous_ is scratch until the back step writes it.
  tbb::parallel_for(tbb::blocked_range<Index>(0, n, kChunk),
                    [&](const tbb::blocked_range<Index>& r) {
                      detail::back_step_range(mesh_, 1.0f, w, pk, r.begin(), r.end(), px,
                                              px + n, px + 2 * std::size_t(n),
                                              back ? fk : nullptr);
                    });
  if (back)
    tbb::parallel_for(tbb::blocked_range<Index>(0, n, kChunk),
                      [&](const tbb::blocked_range<Index>& r) {
                        detail::back_step_range(mesh_, float(-back_step), w, fk, r.begin(),
                                                r.end(), px, px + n, px + 2 * std::size_t(n),
                                                nullptr);
                      });
  probe_.swap(previous_);
  can_undo_ = true;
  return risk(x, y, z, probe_);
}

void RiskTracker::release_scratch() {
  packed_ = Buffer<Point4>();
  packed_front_ = Buffer<Point4>();
  previous_ = Buffer<Real>();
  can_undo_ = false;
}

void RiskTracker::undo_last() {
  if (!can_undo_) throw InvalidInput("RiskTracker::undo_last: no advance() to take back");
  probe_.swap(previous_);
  can_undo_ = false;
}

double RiskTracker::risk(Span<const Real> x, Span<const Real> y, Span<const Real> z,
                         Span<const Real> jp) const {
  const Index n = mesh_.num_vertices();
  if (x.size() != std::size_t(n) || y.size() != std::size_t(n) || z.size() != std::size_t(n) ||
      jp.size() != 3 * std::size_t(n))
    throw InvalidInput("RiskTracker::risk: the output has " + std::to_string(x.size()) +
                       " vertices and the probe " + std::to_string(jp.size()) +
                       " entries; expected " + std::to_string(n) + " and 3 x that");
  if (n == 0) return initial_risk();
  const Real* px = jp.data();
  // sum_i (n_i . (y_k,i - y_i))^2 and p . J p, in double over fixed chunks, in one pass.
  const auto [res, div] = chunked_sums(n, [&](Index b, Index e) {
    double r = 0, d = 0;
    for (Index i = b; i < e; ++i) {
      const float* ni = &normal_[3 * std::size_t(i)];
      const double t = ni[0] * (double(x[i]) - mesh_.x[i]) + ni[1] * (double(y[i]) - mesh_.y[i]) +
                       ni[2] * (double(z[i]) - mesh_.z[i]);
      r += t * t;
      d += sign_[i] * (double(ni[0]) * px[i] + double(ni[1]) * px[n + i] +
                       double(ni[2]) * px[2 * std::size_t(n) + i]);
    }
    return std::array<double, 2>{r, d};
  });
  const double s2 = sigma_ * sigma_;
  return (res + 2.0 * s2 * div) / double(n) - s2;
}

}  // namespace psm
