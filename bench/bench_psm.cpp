// Benchmarks of the PSM engine on the scan-scale inputs (bench/scan_meshes.hpp: igea split to
// about 1M, 4M and 16M vertices, in scanner order), with 1 and 2 threads: each pass of one
// iteration (and metric + update fused per chunk, as psm_step runs them), the curvature estimate,
// a whole iteration (psm_step) and smooth() with the default 8 iterations; at 1M also with a
// shuffled vertex order (order 1: no locality, every gather misses) and Morton-reordered (order 2).
// items_per_second = vertex-iterations per second. The update pass also reports the bytes it must
// move per vertex (update_bytes_per_vertex) for the roofline against bench_stream's triad.
// Peak memory: BM_PeakMemory reports ru_maxrss per vertex; run it alone
// (--benchmark_filter=PeakMemory/<size>) so the figure is its own.
#include "engine/curvature.hpp"
#include "engine/detail/curvature_kernels.hpp"
#include "engine/detail/psm_kernels.hpp"
#include "engine/noise_level.hpp"
#include "engine/normal_filter.hpp"
#include "engine/psm.hpp"
#include "engine/reorder.hpp"
#include "engine/risk.hpp"
#include "io/mesh_io.hpp"
#include "scan_meshes.hpp"
#include "shapes.hpp"

#include <benchmark/benchmark.h>
#include <sys/resource.h>
#include <tbb/blocked_range.h>
#include <tbb/global_control.h>
#include <tbb/parallel_for.h>
#include <tbb/partitioner.h>

#include <cmath>
#include <filesystem>
#include <map>
#include <memory>
#include <numeric>
#include <optional>
#include <utility>
#include <vector>

namespace {

using psm::Index;
using psm::Real;
namespace shapes = psm::shapes;

// The scan-scale input of about n vertices (scan_meshes.hpp: igea split k-fold, scanner order);
// order 1 permutes its vertex indices by a fixed pseudo-random permutation (no locality: the
// worst order a file can have).
// Order 2: the scan input renumbered along a Morton curve (psm::reorder, what smooth() does to a
// poorly ordered input).
const psm::Mesh& mesh_for(long n, long order) {
  if (order == 0) return psm::bench::scan_mesh(n);
  static std::map<std::pair<long, long>, std::unique_ptr<psm::Mesh>> cache;
  auto& slot = cache[{n, order}];
  if (slot) return *slot;
  if (order == 2) {
    const psm::Mesh& m = psm::bench::scan_mesh(n);
    psm::Reordered r = psm::reorder(psm::view(m), psm::spatial_order(m.x, m.y, m.z));
    slot = std::make_unique<psm::Mesh>(std::move(r.mesh));
    return *slot;
  }
  const shapes::Soup& s = psm::bench::scan_soup(n);
  const Index V = s.num_vertices();
  std::vector<Index> perm(V);
  std::iota(perm.begin(), perm.end(), Index(0));
  for (Index i = V - 1; i > 0; --i) {  // Fisher-Yates on hash_unit
    const Index j = Index((shapes::hash_unit(99, i) * 0.5 + 0.5) * (i + 1)) % (i + 1);
    std::swap(perm[i], perm[j]);
  }
  shapes::Soup t;
  t.x.resize(V), t.y.resize(V), t.z.resize(V);
  for (Index i = 0; i < V; ++i) t.x[perm[i]] = s.x[i], t.y[perm[i]] = s.y[i], t.z[perm[i]] = s.z[i];
  t.tri = s.tri;
  for (Index& c : t.tri) c = perm[c];
  slot = std::make_unique<psm::Mesh>(shapes::mesh(std::move(t)));
  return *slot;
}

void set_counters(benchmark::State& state, const psm::Mesh& m, int iterations_per_op) {
  state.SetItemsProcessed(state.iterations() * int64_t(m.num_vertices()) * iterations_per_op);
  state.counters["V"] = double(m.num_vertices());
  // What Reorder::automatic looks at (over 0.2: smooth() renumbers).
  state.counters["far_fraction"] = psm::far_neighbour_fraction(psm::view(m));
}

// Everything one iteration needs, for the per-pass benchmarks: the same range functions and the
// same TBB driver as psm.cpp (blocked_range of 4096, one affinity_partitioner per pass).
struct PassFixture {
  const psm::Mesh& m;
  psm::MeshView v;
  psm::detail::StepConsts c;
  psm::Buffer<psm::detail::VertexFrame> fb;
  psm::Buffer<psm::detail::FaceRecord> faces;
  psm::Buffer<psm::detail::VertexMetric> metric;
  psm::Buffer<Real> alpha;
  psm::Buffer<psm::detail::Point4> packed;
  std::vector<Real> ox, oy, oz;
  tbb::affinity_partitioner ap[5];
  bool stream;  // non-temporal record stores, as psm_step decides them

  explicit PassFixture(const psm::Mesh& mesh)
      : m(mesh), v(psm::view(mesh)), fb(mesh.num_vertices()),
        faces(mesh.num_faces()), metric(mesh.num_vertices()), alpha(mesh.vv.size()),
        packed(mesh.num_vertices()), ox(mesh.num_vertices()), oy(ox.size()), oz(ox.size()) {
    c = psm::detail::step_consts(
        psm::resolve_step_params(psm::SmoothParams{}, psm::mean_edge_length(v)));
    stream = psm::detail::stream_curvature_records(m.num_vertices(), m.num_faces());
  }
  psm::detail::Coords p() const { return {m.x.data(), m.y.data(), m.z.data()}; }
  psm::detail::FramesOut fo() { return fb.data(); }
  psm::detail::Frames fr() { return fb.data(); }
  template <class F>
  void each(Index count, tbb::affinity_partitioner& a, F&& f) {
    tbb::parallel_for(tbb::blocked_range<Index>(0, count, 4096),
                      [&](const tbb::blocked_range<Index>& r) { f(r.begin(), r.end()); }, a);
  }
  void frames() {
    const psm::detail::FramesOut o = fo();
    // As psm_step: the positions packed for the frames' and the update's gathers, then the
    // frames (so this row includes pack_range, since fa62540).
    each(m.num_vertices(), ap[4],
         [&](Index b, Index e) { psm::detail::pack_range(p(), b, e, packed.data(), false); });
    each(m.num_vertices(), ap[0], [&](Index b, Index e) {
      psm::detail::frames_range(v, p(), packed.data(), c.s, b, e, o, stream);
    });
  }
  void face_pass() {
    const psm::detail::Frames f = fr();
    each(m.num_faces(), ap[1], [&](Index b, Index e) {
      psm::detail::faces_range(v, f, c.s, b, e, faces.data(), stream);
    });
  }
  void metric_pass() {
    const psm::detail::Frames f = fr();
    each(m.num_vertices(), ap[2], [&](Index b, Index e) {
      psm::detail::metric_range(v, c, nullptr, f, faces.data(), b, e, metric.data(),
                                alpha.data());
    });
  }
  // Passes 3 and 4 fused per chunk, as psm_step runs them.
  void metric_update() {
    const psm::detail::Frames f = fr();
    each(m.num_vertices(), ap[2], [&](Index b, Index e) {
      psm::detail::metric_range(v, c, nullptr, f, faces.data(), b, e, metric.data(),
                                alpha.data());
      psm::detail::update_range(v, c, metric.data(), alpha.data(), packed.data(), b, e, ox.data(),
                                oy.data(), oz.data());
    });
  }
  void update() {
    each(m.num_vertices(), ap[3], [&](Index b, Index e) {
      psm::detail::update_range(v, c, metric.data(), alpha.data(), packed.data(), b, e, ox.data(),
                                oy.data(), oz.data());
    });
  }
};

enum Pass { kFrames, kFaces, kMetric, kUpdate, kMetricUpdate };

void BM_Pass(benchmark::State& state, Pass pass) {
  const psm::Mesh& m = mesh_for(state.range(0), state.range(2));
  tbb::global_control gc(tbb::global_control::max_allowed_parallelism, std::size_t(state.range(1)));
  PassFixture f(m);
  f.frames();
  f.face_pass();
  f.metric_pass();
  for (auto _ : state) {
    switch (pass) {
      case kFrames: f.frames(); break;
      case kFaces: f.face_pass(); break;
      case kMetric: f.metric_pass(); break;
      case kUpdate: f.update(); break;
      case kMetricUpdate: f.metric_update(); break;
    }
    benchmark::ClobberMemory();
  }
  set_counters(state, m, 1);
  if (pass == kUpdate) {
    // Compulsory traffic of the update pass per vertex (each array streamed once; neighbour
    // positions are reused from cache): its metric record, ring offset, ring entries and alphas,
    // its packed position read and its output written (write-allocate not counted, as STREAM
    // does).
    const double slots = double(m.vv.size()) / m.num_vertices();
    const double bytes = sizeof(psm::detail::VertexMetric) + sizeof(Index) +
                         slots * (sizeof(Index) + sizeof(Real)) + sizeof(psm::detail::Point4) +
                         3 * sizeof(Real);
    state.counters["update_bytes_per_vertex"] = bytes;
    state.counters["update_bytes_per_second"] = benchmark::Counter(
        bytes * double(m.num_vertices()) * double(state.iterations()), benchmark::Counter::kIsRate);
  }
}

void BM_Curvature(benchmark::State& state) {
  const psm::Mesh& m = mesh_for(state.range(0), state.range(2));
  tbb::global_control gc(tbb::global_control::max_allowed_parallelism, std::size_t(state.range(1)));
  psm::CurvatureFields out;
  psm::CurvatureWorkspace ws;  // as a caller that estimates repeatedly would
  psm::compute_curvature(psm::view(m), m.x, m.y, m.z, out, ws);
  for (auto _ : state) {
    psm::compute_curvature(psm::view(m), m.x, m.y, m.z, out, ws);
    benchmark::DoNotOptimize(out.k1.data());
  }
  set_counters(state, m, 1);
}

void BM_Iteration(benchmark::State& state) {
  const psm::Mesh& m = mesh_for(state.range(0), state.range(2));
  tbb::global_control gc(tbb::global_control::max_allowed_parallelism, std::size_t(state.range(1)));
  const psm::StepParams sp =
      psm::resolve_step_params(psm::SmoothParams{}, psm::mean_edge_length(psm::view(m)));
  psm::StepWorkspace ws;
  std::vector<Real> ox(m.num_vertices()), oy(ox.size()), oz(ox.size());
  psm::psm_step(psm::view(m), sp, {}, m.x, m.y, m.z, ox, oy, oz, ws);  // sizes the workspace
  for (auto _ : state) {
    psm::psm_step(psm::view(m), sp, {}, m.x, m.y, m.z, ox, oy, oz, ws);
    benchmark::DoNotOptimize(ox.data());
  }
  set_counters(state, m, 1);
}

// One iteration of the variant robust (beyond the paper: data-driven lambda, back step), and with
// each part switched off or on, at the 1M input: what each part costs against BM_Iteration
// (the paper's step). Argument 3: 0 robust defaults, 1 no data-driven lambda, 2 no back step,
// 3 mollify 1, 4 robust defaults plus the risk estimate of StopRule::risk (RiskTracker::advance
// after the step: what the default stop costs per iteration).
void BM_IterationRobust(benchmark::State& state) {
  const psm::Mesh& m = mesh_for(state.range(0), 0);
  tbb::global_control gc(tbb::global_control::max_allowed_parallelism, std::size_t(state.range(1)));
  psm::SmoothParams params;
  params.variant = psm::Variant::robust;
  if (state.range(2) == 1) params.lambda_factor = 0;
  if (state.range(2) == 2) params.back_step = 0;
  if (state.range(2) == 3) params.mollify = 1;
  const psm::StepParams sp = psm::resolve_step_params(params, psm::mean_edge_length(psm::view(m)));
  psm::StepWorkspace ws;
  std::vector<Real> ox(m.num_vertices()), oy(ox.size()), oz(ox.size());
  psm::psm_step(psm::view(m), sp, {}, m.x, m.y, m.z, ox, oy, oz, ws);
  std::optional<psm::RiskTracker> risk;
  if (state.range(2) == 4) risk.emplace(psm::view(m), 0.1 * sp.mean_edge);
  for (auto _ : state) {
    psm::psm_step(psm::view(m), sp, {}, m.x, m.y, m.z, ox, oy, oz, ws);
    if (risk) benchmark::DoNotOptimize(risk->advance(ws, sp.back_step, ox, oy, oz));
    benchmark::DoNotOptimize(ox.data());
  }
  set_counters(state, m, 1);
}

// The noise-level estimate StopRule::risk runs once per smooth() (noise_level.hpp).
void BM_NoiseSigma(benchmark::State& state) {
  const psm::Mesh& m = mesh_for(state.range(0), 0);
  tbb::global_control gc(tbb::global_control::max_allowed_parallelism, std::size_t(state.range(1)));
  for (auto _ : state) benchmark::DoNotOptimize(psm::estimate_noise_sigma(psm::view(m)));
  set_counters(state, m, 1);
}

// The normal-filtering stage of variant robust (normal_filter.hpp), by part. Argument 2:
// 0 a NormalFilter built on the positions (face centroids, areas, normals, sigma_c),
// 1 one normal iteration (the bilateral filter of every face normal), 2 one fit as the stage
// calls it (kDefaultVertexIterations vertex iterations). Items: vertices (one call each).
void BM_NormalFilterPass(benchmark::State& state) {
  const psm::Mesh& m = mesh_for(state.range(0), 0);
  tbb::global_control gc(tbb::global_control::max_allowed_parallelism, std::size_t(state.range(1)));
  const psm::MeshView v = psm::view(m);
  psm::NormalFilter f(v, v.x, v.y, v.z, psm::kDefaultNormalSigmaS);
  std::vector<Real> ox(m.num_vertices()), oy(ox.size()), oz(ox.size());
  for (auto _ : state) {
    if (state.range(2) == 0) {
      psm::NormalFilter g(v, v.x, v.y, v.z, psm::kDefaultNormalSigmaS);
      benchmark::DoNotOptimize(g.sigma_c());
    } else if (state.range(2) == 1) {
      f.filter(1);
      benchmark::DoNotOptimize(f.normal(0));
    } else {
      f.fit(psm::kDefaultVertexIterations, {}, v.x, v.y, v.z, ox, oy, oz);
      benchmark::DoNotOptimize(ox.data());
    }
  }
  set_counters(state, m, 1);
}

// The whole stage as smooth() runs it after the stop: after one robust step with the risk
// estimate at sigma 0.1 e (the scan-scale input's noise), normal_filter_stage() on that
// iterate; counter normal_iterations: the count it kept. Items: vertices (one stage).
void BM_NormalStage(benchmark::State& state) {
  const psm::Mesh& m = mesh_for(state.range(0), 0);
  tbb::global_control gc(tbb::global_control::max_allowed_parallelism, std::size_t(state.range(1)));
  const psm::MeshView v = psm::view(m);
  psm::SmoothParams params;
  params.variant = psm::Variant::robust;
  const psm::StepParams sp = psm::resolve_step_params(params, psm::mean_edge_length(v));
  psm::StepWorkspace ws;
  std::vector<Real> bx(m.num_vertices()), by(bx.size()), bz(bx.size());
  psm::psm_step(v, sp, {}, m.x, m.y, m.z, bx, by, bz, ws);
  psm::RiskTracker risk(v, 0.1 * sp.mean_edge);
  const double r = risk.advance(ws, sp.back_step, bx, by, bz);
  std::vector<Real> ox(bx.size()), oy(bx.size()), oz(bx.size());
  int kept = 0;
  for (auto _ : state) {
    ox = bx, oy = by, oz = bz;
    kept = psm::normal_filter_stage(v, params, risk, r, ox, oy, oz);
    benchmark::DoNotOptimize(ox.data());
  }
  state.counters["normal_iterations"] = kept;
  set_counters(state, m, 1);
}

void BM_Smooth(benchmark::State& state) {
  const psm::Mesh& m = mesh_for(state.range(0), state.range(2));
  tbb::global_control gc(tbb::global_control::max_allowed_parallelism, std::size_t(state.range(1)));
  const psm::SmoothParams params;
  std::vector<Real> ox(m.num_vertices()), oy(ox.size()), oz(ox.size());
  for (auto _ : state) {
    psm::smooth(psm::view(m), params, ox, oy, oz);
    benchmark::DoNotOptimize(ox.data());
  }
  set_counters(state, m, params.iterations);
}

// A whole smooth() with the defaults of `psm smooth` (variant robust, risk stop, maximum 40),
// argument 2: 1 with its normal-filtering stage (the default), 0 without. Counters: the
// iterations it ran and the normal iterations it kept; items: vertex-iterations of the PSM part.
void BM_SmoothRobust(benchmark::State& state) {
  const psm::Mesh& m = mesh_for(state.range(0), 0);
  tbb::global_control gc(tbb::global_control::max_allowed_parallelism, std::size_t(state.range(1)));
  psm::SmoothParams params;
  params.variant = psm::Variant::robust;
  params.iterations = psm::kDefaultRobustMaxIterations;
  if (state.range(2) == 0) params.normal_filter_max = 0;
  std::vector<Real> ox(m.num_vertices()), oy(ox.size()), oz(ox.size());
  psm::SmoothStats st;
  for (auto _ : state) {
    st = psm::smooth(psm::view(m), params, ox, oy, oz);
    benchmark::DoNotOptimize(ox.data());
  }
  state.counters["iterations"] = st.iterations_run;
  state.counters["normal_iterations"] = st.normal_iterations;
  set_counters(state, m, st.iterations_run);
}

// Peak resident memory of a whole smooth through the library: read the binary PLY, build the
// mesh, smooth it with the defaults, per vertex (ru_maxrss is the process's high-water mark: run
// this benchmark alone, --benchmark_filter=PeakMemory/<size>, for a meaningful figure). The
// input's own size (its PLY file) is reported next to it.
void BM_PeakMemory(benchmark::State& state) {
  const auto file = psm::bench::scan_mesh_file(state.range(0));
  Index V = 0;
  for (auto _ : state) {
    psm::io::MeshData d = psm::io::read_mesh(file.string());
    psm::Mesh m = psm::build_mesh(std::move(d.x), std::move(d.y), std::move(d.z),
                                  std::move(d.triangles));
    V = m.num_vertices();
    std::vector<Real> ox(V), oy(V), oz(V);
    psm::smooth(psm::view(m), psm::SmoothParams{}, ox, oy, oz);
    benchmark::DoNotOptimize(ox.data());
  }
  rusage ru{};
  getrusage(RUSAGE_SELF, &ru);
  state.counters["V"] = double(V);
  state.counters["peak_bytes_per_vertex"] = double(ru.ru_maxrss) * 1024.0 / V;
  state.counters["input_bytes_per_vertex"] = double(std::filesystem::file_size(file)) / V;
}

// Scanner order (0) at each scan size; shuffled (1) and Morton-reordered (2) at 1M. 1 and 2
// threads.
void sizes(benchmark::internal::Benchmark* b) {
  // 100k: the source scan itself (k = 1, scanner order): its working set fits in L3, the
  // reference for what memory costs the larger inputs.
  for (const long threads : {1L, 2L}) b->Args({100'000, threads, 0});
  for (const long n : psm::bench::kScanSizes)
    for (const long threads : {1L, 2L}) b->Args({n, threads, 0});
  for (const long order : {1L, 2L})
    for (const long threads : {1L, 2L}) b->Args({psm::bench::kScanSizes[0], threads, order});
  b->ArgNames({"V", "threads", "order"})->UseRealTime()->Unit(benchmark::kMillisecond);
}

// smooth() runs 8 iterations: every size in scanner order, and the shuffled 1M (which smooth()
// renumbers itself: Reorder::automatic).
void smooth_sizes(benchmark::internal::Benchmark* b) {
  for (const long n : psm::bench::kScanSizes)
    for (const long threads : {1L, 2L}) b->Args({n, threads, 0});
  for (const long threads : {1L, 2L}) b->Args({psm::bench::kScanSizes[0], threads, 1});
  b->ArgNames({"V", "threads", "order"})->UseRealTime()->Unit(benchmark::kMillisecond);
}

}  // namespace

BENCHMARK_CAPTURE(BM_Pass, frames, kFrames)->Apply(sizes);
BENCHMARK_CAPTURE(BM_Pass, faces, kFaces)->Apply(sizes);
BENCHMARK_CAPTURE(BM_Pass, metric, kMetric)->Apply(sizes);
BENCHMARK_CAPTURE(BM_Pass, update, kUpdate)->Apply(sizes);
BENCHMARK_CAPTURE(BM_Pass, metric_update, kMetricUpdate)->Apply(sizes);
BENCHMARK(BM_Curvature)->Apply(sizes);
BENCHMARK(BM_Iteration)->Apply(sizes);
BENCHMARK(BM_Smooth)->Apply(smooth_sizes);
BENCHMARK(BM_IterationRobust)
    ->Args({psm::bench::kScanSizes[0], 1, 0})
    ->Args({psm::bench::kScanSizes[0], 2, 0})
    ->Args({psm::bench::kScanSizes[0], 1, 1})
    ->Args({psm::bench::kScanSizes[0], 1, 2})
    ->Args({psm::bench::kScanSizes[0], 1, 3})
    ->Args({psm::bench::kScanSizes[0], 1, 4})
    ->Args({psm::bench::kScanSizes[0], 2, 4})
    ->ArgNames({"V", "threads", "ablation"})
    ->UseRealTime()
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_NoiseSigma)
    ->Args({psm::bench::kScanSizes[0], 1})
    ->Args({psm::bench::kScanSizes[0], 2})
    ->ArgNames({"V", "threads"})
    ->UseRealTime()
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_NormalFilterPass)
    ->ArgsProduct({{psm::bench::kScanSizes[0]}, {1, 2}, {0, 1, 2}})
    ->ArgNames({"V", "threads", "part"})
    ->UseRealTime()
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_NormalStage)
    ->Args({psm::bench::kScanSizes[0], 1})
    ->Args({psm::bench::kScanSizes[0], 2})
    ->ArgNames({"V", "threads"})
    ->UseRealTime()
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_SmoothRobust)
    ->Args({psm::bench::kScanSizes[0], 2, 0})
    ->Args({psm::bench::kScanSizes[0], 2, 1})
    ->ArgNames({"V", "threads", "stage"})
    ->Iterations(1)
    ->UseRealTime()
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_PeakMemory)
    ->Arg(psm::bench::kScanSizes[0])
    ->Arg(psm::bench::kScanSizes[1])
    ->Arg(psm::bench::kScanSizes[2])
    ->Iterations(1)
    ->UseRealTime()
    ->Unit(benchmark::kMillisecond);

BENCHMARK_MAIN();
