// The roofline reference: a STREAM-like triad a = b + s c over float arrays far larger than the
// caches (3 x 256 MB), 1 and 2 threads, static partition (each thread touches the same part every
// pass, as in STREAM). bytes_per_second counts the three arrays once per pass (24 bytes per
// element pair of loads and one store of 4 bytes each; write-allocate traffic not counted, as
// STREAM does), the figure the update pass's bytes per vertex is held against.
#include <benchmark/benchmark.h>
#include <tbb/blocked_range.h>
#include <tbb/global_control.h>
#include <tbb/parallel_for.h>
#include <tbb/partitioner.h>

#include <cstddef>
#include <memory>

namespace {

constexpr std::size_t kN = std::size_t(64) << 20;  // 64M floats = 256 MB per array

struct Arrays {
  std::unique_ptr<float[]> a{new float[kN]}, b{new float[kN]}, c{new float[kN]};
  Arrays() {  // first touch in parallel, like the benchmark loop
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, kN), [&](const auto& r) {
      for (std::size_t i = r.begin(); i != r.end(); ++i) a[i] = 0, b[i] = 1, c[i] = 2;
    }, tbb::static_partitioner());
  }
};

Arrays& arrays() {
  static Arrays s;
  return s;
}

void BM_Triad(benchmark::State& state) {
  tbb::global_control gc(tbb::global_control::max_allowed_parallelism, std::size_t(state.range(0)));
  Arrays& m = arrays();
  float* __restrict a = m.a.get();
  const float* __restrict b = m.b.get();
  const float* __restrict c = m.c.get();
  const float s = 3.0f;
  for (auto _ : state) {
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, kN), [&](const auto& r) {
      for (std::size_t i = r.begin(); i != r.end(); ++i) a[i] = b[i] + s * c[i];
    }, tbb::static_partitioner());
    benchmark::ClobberMemory();
  }
  state.SetBytesProcessed(state.iterations() * std::int64_t(3 * kN * sizeof(float)));
}
BENCHMARK(BM_Triad)->ArgName("threads")->Arg(1)->Arg(2)->UseRealTime()->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
