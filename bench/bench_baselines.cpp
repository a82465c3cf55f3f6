// Baseline smoothers on the 1M scan-scale input (bench/scan_meshes.hpp: igea split 3-fold,
// scanner order; MCF's Cholesky also on a 100k jittered torus), 1 and 2 threads. items = vertex-iterations (Taubin: one lambda/mu pair = one iteration), so
// items_per_second compares directly with psm's smoother and with OpenMesh's uniform Laplacian
// (1.42e7 vertex-iterations/s on 2 threads, the figure the issue quotes).
#include "engine/bilateral.hpp"
#include "engine/laplacian.hpp"
#include "engine/mcf.hpp"
#include "engine/nim.hpp"

#include "scan_meshes.hpp"
#include "shapes.hpp"

#include <benchmark/benchmark.h>
#include <tbb/global_control.h>

#include <cmath>
#include <cstdint>
#include <map>
#include <vector>

namespace {

namespace shapes = psm::shapes;
using psm::Real;

// The scan-scale input of about n vertices when n is one of kScanSizes; otherwise a
// sqrt(n) x sqrt(n) torus, noise 0.1 e per coordinate (e ~ 2 pi / side around the tube). Built
// once per n.
const psm::Mesh& mesh_for(long n) {
  for (const long scan : psm::bench::kScanSizes)
    if (n == scan) return psm::bench::scan_mesh(n);
  const int side = int(std::lround(std::sqrt(double(n))));
  static std::map<int, psm::Mesh> cache;
  auto it = cache.find(side);
  if (it != cache.end()) return it->second;
  shapes::Soup s = shapes::torus(3, 1, side, side);
  shapes::jitter(s, 0.1 * 2 * 3.14159265 / side, 1);
  return cache.emplace(side, shapes::mesh(std::move(s))).first->second;
}

// Runs fn(view, ox, oy, oz) per benchmark iteration; `iters` smoothing iterations per call.
// Arguments: (vertices, threads).
template <class Fn>
void run(benchmark::State& state, int iters, Fn fn) {
  const psm::Mesh& m = mesh_for(state.range(0));
  tbb::global_control threads(tbb::global_control::max_allowed_parallelism,
                              std::size_t(state.range(1)));
  std::vector<Real> ox(m.num_vertices()), oy(ox.size()), oz(ox.size());
  for (auto _ : state) {
    fn(psm::view(m), psm::Span<Real>(ox), psm::Span<Real>(oy), psm::Span<Real>(oz));
    benchmark::DoNotOptimize(ox.data());
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(state.iterations() * int64_t(m.num_vertices()) * iters);
  state.counters["vertices"] = double(m.num_vertices());
  state.counters["iterations"] = iters;
}

void BM_Laplacian(benchmark::State& state) {
  psm::LaplacianParams p;
  p.iterations = 10;
  run(state, p.iterations,
      [&](auto v, auto x, auto y, auto z) { return psm::laplacian_smooth(v, p, x, y, z); });
}
void BM_Taubin(benchmark::State& state) {
  psm::TaubinParams p;
  p.iterations = 10;
  run(state, p.iterations,
      [&](auto v, auto x, auto y, auto z) { return psm::taubin_smooth(v, p, x, y, z); });
}
void BM_Hc(benchmark::State& state) {
  psm::HcParams p;
  p.iterations = 10;
  run(state, p.iterations,
      [&](auto v, auto x, auto y, auto z) { return psm::hc_smooth(v, p, x, y, z); });
}
void BM_Bilateral(benchmark::State& state) {
  psm::BilateralParams p;
  p.iterations = 3;
  run(state, p.iterations,
      [&](auto v, auto x, auto y, auto z) { return psm::bilateral_smooth(v, p, x, y, z); });
}
void BM_Nim(benchmark::State& state) {
  psm::NimParams p;  // one pass (the method)
  run(state, p.iterations,
      [&](auto v, auto x, auto y, auto z) { return psm::nim_smooth(v, p, x, y, z); });
}
void BM_McfLdlt(benchmark::State& state) {
  psm::McfParams p;
  p.iterations = 2;
  run(state, p.iterations,
      [&](auto v, auto x, auto y, auto z) { return psm::mcf_smooth(v, p, x, y, z); });
}
void BM_McfCg(benchmark::State& state) {
  psm::McfParams p;
  p.iterations = 10;
  p.solver = psm::McfSolver::cg;
  run(state, p.iterations,
      [&](auto v, auto x, auto y, auto z) { return psm::mcf_smooth(v, p, x, y, z); });
}

void one_million(benchmark::internal::Benchmark* b) {
  b->ArgsProduct({{psm::bench::kScanSizes[0]}, {1, 2}})->ArgNames({"V", "threads"});
  b->UseRealTime()->Unit(benchmark::kMillisecond);
}
// Sparse Cholesky's fill-in grows faster than V (about 2 s per factorisation at 100k vertices
// and 80 s at 1M on the shared 2-core VM this was written on), so 100k vertices are measured
// too.
void hundred_k_and_one_million(benchmark::internal::Benchmark* b) {
  b->ArgsProduct({{100'000, psm::bench::kScanSizes[0]}, {1, 2}})->ArgNames({"V", "threads"});
  b->UseRealTime()->Unit(benchmark::kMillisecond);
}

BENCHMARK(BM_Laplacian)->Apply(one_million);
BENCHMARK(BM_Taubin)->Apply(one_million);
BENCHMARK(BM_Hc)->Apply(one_million);
BENCHMARK(BM_Bilateral)->Apply(one_million);
BENCHMARK(BM_Nim)->Apply(one_million);
BENCHMARK(BM_McfLdlt)->Apply(hundred_k_and_one_million);
BENCHMARK(BM_McfCg)->Apply(one_million);

}  // namespace

BENCHMARK_MAIN();
