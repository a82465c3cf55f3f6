// CSR build throughput (items = vertices) on generated tori of 100k, 1M and 4M vertices, 1 and
// 2 threads, in the torus' generated order and with a shuffled vertex order (as scanners write).
#include "engine/mesh.hpp"

#include "shapes.hpp"

#include <benchmark/benchmark.h>
#include <tbb/global_control.h>

#include <map>
#include <utility>

namespace {

namespace shapes = psm::shapes;

// Side n of an n x n torus; cached per (n, shuffled) so setup is paid once.
const shapes::Soup& torus_soup(int n, bool shuffled) {
  static std::map<std::pair<int, bool>, shapes::Soup> cache;
  auto key = std::make_pair(n, shuffled);
  auto it = cache.find(key);
  if (it != cache.end()) return it->second;
  shapes::Soup s = shapes::torus(3, 1, n, n);
  if (shuffled) {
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
    t.tri = s.tri;
    for (auto& c : t.tri) c = perm[c];
    s = std::move(t);
  }
  return cache.emplace(key, std::move(s)).first->second;
}

void BM_BuildMesh(benchmark::State& state) {
  const int n = int(state.range(0));
  const bool shuffled = state.range(2) != 0;
  const shapes::Soup& soup = torus_soup(n, shuffled);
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
// n = 316 (100k), 1000 (1M), 2000 (4M vertices); threads 1, 2; ordered / shuffled.
BENCHMARK(BM_BuildMesh)
    ->ArgsProduct({{316, 1000, 2000}, {1, 2}, {0, 1}})
    ->ArgNames({"side", "threads", "shuffled"})
    ->UseRealTime()
    ->Unit(benchmark::kMillisecond);

void BM_MeshStats(benchmark::State& state) {
  const psm::Mesh m = shapes::mesh(torus_soup(int(state.range(0)), false));
  for (auto _ : state) benchmark::DoNotOptimize(psm::mesh_stats(psm::view(m)));
  state.SetItemsProcessed(state.iterations() * int64_t(m.num_vertices()));
}
BENCHMARK(BM_MeshStats)->Arg(1000)->UseRealTime()->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
