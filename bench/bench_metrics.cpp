// evaluate() on a ~1M-vertex reference against a noisy copy, and its two parts: building the
// closest-point structure and querying it. items = candidate vertices.
#include <benchmark/benchmark.h>
#include <tbb/global_control.h>

#include <vector>

#include "engine/metrics.hpp"
#include "engine/noise.hpp"
#include "engine/triangle_locator.hpp"
#include "shapes.hpp"

namespace {

// Torus with 1000 x 1000 vertices (2M faces) and its normal-noise copy (sigma = 0.1 e).
struct Pair {
  psm::Mesh ref, cand;
};

const Pair& pair() {
  static const Pair p = [] {
    Pair r;
    r.ref = psm::shapes::mesh(psm::shapes::torus(1.0, 0.35, 1000, 1000));
    std::vector<psm::Real> x(r.ref.num_vertices()), y(x.size()), z(x.size());
    psm::NoiseParams params;
    params.level = 0.1;
    psm::add_noise(psm::view(r.ref), params, x, y, z);
    r.cand = r.ref;
    psm::set_positions(r.cand, x, y, z);
    return r;
  }();
  return p;
}

void BM_Evaluate(benchmark::State& state) {
  const Pair& p = pair();
  tbb::global_control threads(tbb::global_control::max_allowed_parallelism,
                              std::size_t(state.range(0)));
  psm::QualityReport q;
  for (auto _ : state) {
    q = psm::evaluate(psm::view(p.ref), psm::view(p.cand));
    benchmark::DoNotOptimize(q.ev);
  }
  state.counters["ev_rel"] = q.ev_rel;
  state.SetItemsProcessed(state.iterations() * int64_t(p.cand.num_vertices()));
}
BENCHMARK(BM_Evaluate)->Arg(1)->Arg(2)->UseRealTime()->Unit(benchmark::kMillisecond);

void BM_LocatorBuild(benchmark::State& state) {
  const Pair& p = pair();
  tbb::global_control threads(tbb::global_control::max_allowed_parallelism,
                              std::size_t(state.range(0)));
  for (auto _ : state) {
    psm::TriangleLocator loc(psm::view(p.ref));
    benchmark::DoNotOptimize(loc.num_faces());
  }
  state.SetItemsProcessed(state.iterations() * int64_t(p.ref.num_faces()));
}
BENCHMARK(BM_LocatorBuild)->Arg(1)->Arg(2)->UseRealTime()->Unit(benchmark::kMillisecond);

void BM_LocatorQuery(benchmark::State& state) {
  const Pair& p = pair();
  static const psm::TriangleLocator loc(psm::view(p.ref));
  tbb::global_control threads(tbb::global_control::max_allowed_parallelism,
                              std::size_t(state.range(0)));
  std::vector<double> d(p.cand.num_vertices());
  for (auto _ : state) {
    loc.distances(p.cand.x, p.cand.y, p.cand.z, d);
    benchmark::DoNotOptimize(d.data());
  }
  state.SetItemsProcessed(state.iterations() * int64_t(p.cand.num_vertices()));
}
BENCHMARK(BM_LocatorQuery)->Arg(1)->Arg(2)->UseRealTime()->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
