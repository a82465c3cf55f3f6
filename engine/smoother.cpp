// Entry-point checks and the Jacobi driver shared by the baseline smoothers (smoother.hpp).
//
// Double buffering as in psm.cpp: iteration k reads `cur` and writes `nxt`; the first target is
// chosen by the parity of the remaining count so that the last iteration lands in the caller's
// output without a final copy.
#include "engine/smoother.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <functional>
#include <string>

namespace psm::detail {
namespace {

constexpr Index kGrain = 8192;

bool overlaps(const void* a, std::size_t abytes, const void* b, std::size_t bbytes) {
  if (abytes == 0 || bbytes == 0) return false;
  const std::less<const char*> lt;
  const char* pa = static_cast<const char*>(a);
  const char* pb = static_cast<const char*>(b);
  return lt(pa, pb + bbytes) && lt(pb, pa + abytes);
}

void copy3(Span<const Real> x, Span<const Real> y, Span<const Real> z, Span<Real> ox, Span<Real> oy,
           Span<Real> oz) {
  std::copy(x.begin(), x.end(), ox.begin());
  std::copy(y.begin(), y.end(), oy.begin());
  std::copy(z.begin(), z.end(), oz.begin());
}

}  // namespace

double max_displacement(const MeshView& m, Span<const Real> ox, Span<const Real> oy,
                        Span<const Real> oz) {
  return tbb::parallel_reduce(
      tbb::blocked_range<Index>(0, m.num_vertices(), kGrain), 0.0,
      [&](const tbb::blocked_range<Index>& r, double acc) {
        for (Index i = r.begin(); i < r.end(); ++i) {
          const double dx = double(ox[i]) - m.x[i], dy = double(oy[i]) - m.y[i],
                       dz = double(oz[i]) - m.z[i];
          acc = std::max(acc, std::sqrt(dx * dx + dy * dy + dz * dz));
        }
        return acc;
      },
      [](double a, double b) { return std::max(a, b); });  // max is order-free
}

std::string num(double v) {
  char b[32];
  return std::string(b, std::to_chars(b, b + sizeof b, v).ptr);
}

void check_outputs(const char* who, const MeshView& m, Span<Real> ox, Span<Real> oy,
                   Span<Real> oz) {
  check_outputs(who, m.num_vertices(), m.x, m.y, m.z, ox, oy, oz);
}

void check_outputs(const char* who, std::size_t nv, Span<const Real> x, Span<const Real> y,
                   Span<const Real> z, Span<Real> ox, Span<Real> oy, Span<Real> oz) {
  const char* names[3] = {"out_x", "out_y", "out_z"};
  const char* in_names[3] = {"x", "y", "z"};
  const Span<Real> outs[3] = {ox, oy, oz};
  const Span<const Real> ins[3] = {x, y, z};
  for (int a = 0; a < 3; ++a)
    if (outs[a].size() != nv)
      throw InvalidInput(std::string(who) + ": " + names[a] + " has " +
                         std::to_string(outs[a].size()) + " elements, mesh has " +
                         std::to_string(nv) + " vertices");
  for (int a = 0; a < 3; ++a) {
    for (int b = 0; b < 3; ++b)
      if (overlaps(outs[a].data(), outs[a].size_bytes(), ins[b].data(), ins[b].size_bytes()))
        throw InvalidInput(std::string(who) + ": " + names[a] + " overlaps the input positions (" +
                           in_names[b] + "); the output must be separate storage");
    for (int b = a + 1; b < 3; ++b)
      if (overlaps(outs[a].data(), outs[a].size_bytes(), outs[b].data(), outs[b].size_bytes()))
        throw InvalidInput(std::string(who) + ": " + names[a] + " overlaps " + names[b]);
  }
}

void check_range(const char* who, const char* name, double v, double lo, double hi, bool open_lo,
                 bool open_hi) {
  const bool ok_lo = open_lo ? v > lo : v >= lo;
  const bool ok_hi = open_hi ? v < hi : v <= hi;
  if (!(ok_lo && ok_hi))
    throw InvalidInput(std::string(who) + ": " + name + " must be in " + (open_lo ? "(" : "[") +
                       num(lo) + ", " + num(hi) + (open_hi ? ")" : "]") + ", got " + num(v));
}

void check_positive(const char* who, const char* name, double v) {
  if (!(v > 0) || !std::isfinite(v))
    throw InvalidInput(std::string(who) + ": " + name + " must be > 0 and finite, got " + num(v));
}

void check_common(const char* who, const MeshView& m, int iterations, const SmootherControl& c) {
  check_view(who, m);
  if (iterations < 0)
    throw InvalidInput(std::string(who) + ": iterations must be >= 0, got " +
                       std::to_string(iterations));
  if (c.boundary != Boundary::fixed && c.boundary != Boundary::free)
    throw InvalidInput(std::string(who) + ": unknown boundary rule " +
                       std::to_string(int(c.boundary)));
  const Index nv = m.num_vertices();
  if (!c.pinned.empty() && c.pinned.size() != nv)
    throw InvalidInput(std::string(who) + ": pinned has " + std::to_string(c.pinned.size()) +
                       " elements, expected 0 or " + std::to_string(nv) + " (one per vertex)");
  // The view may not come from build_mesh: the positions must be finite. First bad index, so
  // the message does not depend on the thread count.
  const Index bad = tbb::parallel_reduce(
      tbb::blocked_range<Index>(0, nv, kGrain), nv,
      [&](const tbb::blocked_range<Index>& r, Index best) {
        for (Index i = r.begin(); i < r.end() && i < best; ++i)
          if (!std::isfinite(m.x[i]) || !std::isfinite(m.y[i]) || !std::isfinite(m.z[i])) return i;
        return best;
      },
      [](Index a, Index b) { return std::min(a, b); });
  if (bad != nv)
    throw InvalidInput(std::string(who) + ": vertex " + std::to_string(bad) +
                       " has a non-finite coordinate");
}

std::vector<std::uint8_t> keep_mask(const MeshView& m, const SmootherControl& c, Index& fixed) {
  const Index nv = m.num_vertices();
  std::vector<std::uint8_t> keep(nv);
  const bool fix_boundary = c.boundary == Boundary::fixed;
  fixed = tbb::parallel_reduce(
      tbb::blocked_range<Index>(0, nv, kGrain), Index(0),
      [&](const tbb::blocked_range<Index>& r, Index n) {
        for (Index i = r.begin(); i < r.end(); ++i) {
          const std::uint8_t f = m.vertex_flags[i];
          const bool k = (f & kIsolated) || (fix_boundary && (f & kFixedByBoundaryRule)) ||
                         (!c.pinned.empty() && c.pinned[i]);
          keep[i] = k;
          n += k;
        }
        return n;
      },
      [](Index a, Index b) { return a + b; });  // integer sum: exact in any order
  return keep;
}

void run_jacobi(const MeshView& m, int iterations, const SmootherControl& c, Span<Real> ox,
                Span<Real> oy, Span<Real> oz, const JacobiStep& step,
                std::chrono::steady_clock::time_point t0, BaselineStats& st) {
  using clock = std::chrono::steady_clock;
  const auto elapsed = [&] { return std::chrono::duration<double>(clock::now() - t0).count(); };
  const Index nv = m.num_vertices();
  const int n = iterations;
  if (n == 0) copy3(m.x, m.y, m.z, ox, oy, oz);
  // Scratch is needed only when two iterations follow each other.
  Buffer<Real> scratch(n >= 2 ? 3 * std::size_t(nv) : 0);
  Real* sx = scratch.data();
  Real* sy = sx + (n >= 2 ? nv : 0);
  Real* sz = sy + (n >= 2 ? nv : 0);
  const Real *cx = m.x.data(), *cy = m.y.data(), *cz = m.z.data();
  for (int k = 0; k < n; ++k) {
    if (c.cancel && c.cancel()) {
      if (cx != ox.data())  // leave the last completed iteration in the output
        copy3({cx, nv}, {cy, nv}, {cz, nv}, ox, oy, oz);
      throw Cancelled();
    }
    const bool to_out = ((n - k) % 2) == 1;  // the remaining count decides the parity
    Real* tx = to_out ? ox.data() : sx;
    Real* ty = to_out ? oy.data() : sy;
    Real* tz = to_out ? oz.data() : sz;
    st.unusable += step(k, cx, cy, cz, tx, ty, tz);
    cx = tx, cy = ty, cz = tz;
    st.iterations_run = k + 1;
    if (c.progress) c.progress(k + 1, elapsed());
  }
  st.max_displacement = max_displacement(m, ox, oy, oz);
  st.seconds = elapsed();
}

}  // namespace psm::detail
