// CSR build throughput (items = vertices) on the scan-scale inputs (bench/scan_meshes.hpp: igea
// split to about 1M, 4M and 16M vertices, scanner order) and, at 1M, with a shuffled vertex
// order; 1 and 2 threads.
#include "engine/mesh.hpp"
#include "scan_meshes.hpp"
#include "shapes.hpp"

#include <benchmark/benchmark.h>
#include <tbb/global_control.h>

#include <map>
#include <utility>
#include <vector>

namespace {

namespace shapes = psm::shapes;

// The scan-scale soup of about n vertices, or (shuffled) the same with its vertex indices permuted
// by a fixed pseudo-random permutation; cached so setup is paid once.
const shapes::Soup& soup_for(long n, bool shuffled) {
  if (!shuffled) return psm::bench::scan_soup(n);
  static std::map<long, shapes::Soup> cache;
  if (auto it = cache.find(n); it != cache.end()) return it->second;
  shapes::Soup s = psm::bench::scan_soup(n);
  const psm::Index nv = s.num_vertices();
  std::vector<psm::Index> perm(nv);
  for (psm::Index i = 0; i < nv; ++i) perm[i] = i;
  for (psm::Index i = nv - 1; i > 0; --i) {
    const auto j = psm::Index((shapes::hash_unit(11, i) + 1) / 2 * (i + 1)) % (i + 1);
    std::swap(perm[i], perm[j]);
  }
  shapes::Soup t;
  t.x.resize(nv), t.y.resize(nv), t.z.resize(nv);
  for (psm::Index i = 0; i < nv; ++i)
    t.x[perm[i]] = s.x[i], t.y[perm[i]] = s.y[i], t.z[perm[i]] = s.z[i];
  t.tri = std::move(s.tri);
  for (auto& c : t.tri) c = perm[c];
  return cache.emplace(n, std::move(t)).first->second;
}

void BM_BuildMesh(benchmark::State& state) {
  const shapes::Soup& soup = soup_for(state.range(0), state.range(2) != 0);
  tbb::global_control threads(tbb::global_control::max_allowed_parallelism,
                              std::size_t(state.range(1)));
  for (auto _ : state) {
    state.PauseTiming();
    auto x = soup.x, y = soup.y, z = soup.z;
    auto t = soup.tri;
    state.ResumeTiming();
    psm::Mesh m = psm::build_mesh(std::move(x), std::move(y), std::move(z), std::move(t));
    benchmark::DoNotOptimize(m.vv.data());
  }
  state.SetItemsProcessed(state.iterations() * int64_t(soup.num_vertices()));
  state.counters["vertices"] = double(soup.num_vertices());
}
void build_sizes(benchmark::internal::Benchmark* b) {
  for (const long n : psm::bench::kScanSizes)
    for (const long threads : {1L, 2L}) b->Args({n, threads, 0});
  for (const long threads : {1L, 2L}) b->Args({psm::bench::kScanSizes[0], threads, 1});
  b->ArgNames({"V", "threads", "shuffled"})->UseRealTime()->Unit(benchmark::kMillisecond);
}
BENCHMARK(BM_BuildMesh)->Apply(build_sizes);

void BM_MeshStats(benchmark::State& state) {
  const psm::Mesh& m = psm::bench::scan_mesh(state.range(0));
  for (auto _ : state) benchmark::DoNotOptimize(psm::mesh_stats(psm::view(m)));
  state.SetItemsProcessed(state.iterations() * int64_t(m.num_vertices()));
}
BENCHMARK(BM_MeshStats)->Arg(psm::bench::kScanSizes[0])->UseRealTime()->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
