// Benchmarks of the PSM engine: each pass of one iteration (and metric + update fused per chunk,
// as psm_step runs them), the curvature estimate, a whole iteration (psm_step) and smooth() with
// the default 8 iterations, on jittered tori of 100k, 1M
// and 4M vertices in generator order (grid locality), and at 1M with a shuffled vertex order (no
// locality: every gather misses), with 1 and 2 threads.
// items_per_second = vertex-iterations per second. Peak memory: BM_PeakMemory reports ru_maxrss
// per vertex; run it alone (--benchmark_filter=PeakMemory/<size>) so the figure is its own.
#include "engine/curvature.hpp"
#include "engine/detail/curvature_kernels.hpp"
#include "engine/detail/psm_kernels.hpp"
#include "engine/psm.hpp"
#include "shapes.hpp"

#include <benchmark/benchmark.h>
#include <sys/resource.h>
#include <tbb/blocked_range.h>
#include <tbb/global_control.h>
#include <tbb/parallel_for.h>
#include <tbb/partitioner.h>

#include <cmath>
#include <map>
#include <memory>
#include <numeric>
#include <utility>
#include <vector>

namespace {

using psm::Index;
using psm::Real;
namespace shapes = psm::shapes;

// Torus with about n vertices (aspect 5:2 like R : r), jittered by 5% of an edge; `shuffled`
// permutes the vertex indices by a fixed pseudo-random permutation.
psm::Mesh make_torus(long n, bool shuffled) {
  const int nv = int(std::lround(std::sqrt(double(n) * 2 / 5))), nu = int(n / nv);
  shapes::Soup s = shapes::torus(1.0, 0.4, nu, nv);
  shapes::jitter(s, 0.05 * 2 * 3.14159 * 0.4 / nv, 7);
  if (shuffled) {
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
    s = std::move(t);
  }
  return shapes::mesh(std::move(s));
}

const psm::Mesh& mesh_for(long n, bool shuffled) {
  static std::map<std::pair<long, bool>, std::unique_ptr<psm::Mesh>> cache;
  auto& slot = cache[{n, shuffled}];  // all six meshes stay (about 2 GB): built once each
  if (!slot) slot = std::make_unique<psm::Mesh>(make_torus(n, shuffled));
  return *slot;
}

void set_counters(benchmark::State& state, const psm::Mesh& m, int iterations_per_op) {
  state.SetItemsProcessed(state.iterations() * int64_t(m.num_vertices()) * iterations_per_op);
  state.counters["V"] = double(m.num_vertices());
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
  std::vector<Real> ox, oy, oz;
  tbb::affinity_partitioner ap[4];

  explicit PassFixture(const psm::Mesh& mesh)
      : m(mesh), v(psm::view(mesh)), fb(mesh.num_vertices()),
        faces(mesh.num_faces()), metric(mesh.num_vertices()), alpha(mesh.vv.size()),
        ox(mesh.num_vertices()), oy(ox.size()), oz(ox.size()) {
    c = psm::detail::step_consts(
        psm::resolve_step_params(psm::SmoothParams{}, psm::mean_edge_length(v)));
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
    each(m.num_vertices(), ap[0],
         [&](Index b, Index e) { psm::detail::frames_range(v, p(), c.s, b, e, o); });
  }
  void face_pass() {
    const psm::detail::Frames f = fr();
    each(m.num_faces(), ap[1], [&](Index b, Index e) {
      psm::detail::faces_range(v, f, c.s, b, e, faces.data());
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
      psm::detail::update_range(v, c, metric.data(), alpha.data(), p(), b, e, ox.data(),
                                oy.data(), oz.data());
    });
  }
  void update() {
    each(m.num_vertices(), ap[3], [&](Index b, Index e) {
      psm::detail::update_range(v, c, metric.data(), alpha.data(), p(), b, e, ox.data(),
                                oy.data(), oz.data());
    });
  }
};

enum Pass { kFrames, kFaces, kMetric, kUpdate, kMetricUpdate };

void BM_Pass(benchmark::State& state, Pass pass) {
  const psm::Mesh& m = mesh_for(state.range(0), state.range(2) != 0);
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
}

void BM_Curvature(benchmark::State& state) {
  const psm::Mesh& m = mesh_for(state.range(0), state.range(2) != 0);
  tbb::global_control gc(tbb::global_control::max_allowed_parallelism, std::size_t(state.range(1)));
  psm::CurvatureFields out;
  psm::compute_curvature(psm::view(m), m.x, m.y, m.z, out);
  for (auto _ : state) {
    psm::compute_curvature(psm::view(m), m.x, m.y, m.z, out);
    benchmark::DoNotOptimize(out.k1.data());
  }
  set_counters(state, m, 1);
}

void BM_Iteration(benchmark::State& state) {
  const psm::Mesh& m = mesh_for(state.range(0), state.range(2) != 0);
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

void BM_Smooth(benchmark::State& state) {
  const psm::Mesh& m = mesh_for(state.range(0), state.range(2) != 0);
  tbb::global_control gc(tbb::global_control::max_allowed_parallelism, std::size_t(state.range(1)));
  const psm::SmoothParams params;
  std::vector<Real> ox(m.num_vertices()), oy(ox.size()), oz(ox.size());
  for (auto _ : state) {
    psm::smooth(psm::view(m), params, ox, oy, oz);
    benchmark::DoNotOptimize(ox.data());
  }
  set_counters(state, m, params.iterations);
}

// Peak resident memory of building the mesh and smoothing it once, per vertex (ru_maxrss is the
// process's high-water mark: run this benchmark alone for a meaningful figure).
void BM_PeakMemory(benchmark::State& state) {
  const psm::Mesh& m = mesh_for(state.range(0), false);
  std::vector<Real> ox(m.num_vertices()), oy(ox.size()), oz(ox.size());
  for (auto _ : state) psm::smooth(psm::view(m), psm::SmoothParams{}, ox, oy, oz);
  rusage ru{};
  getrusage(RUSAGE_SELF, &ru);
  state.counters["peak_bytes_per_vertex"] = double(ru.ru_maxrss) * 1024.0 / m.num_vertices();
  state.counters["mesh_bytes_per_vertex"] =
      double((m.x.size() * 3) * sizeof(Real) +
             (m.triangles.size() + m.vv_offsets.size() + m.vv.size() + m.edge_faces.size() +
              m.vf_offsets.size() + m.vf.size() + m.vf_slots.size()) *
                 sizeof(Index) +
             m.vertex_flags.size()) /
      m.num_vertices();
}

// Generator order at 100k, 1M and 4M vertices; shuffled order at 1M. 1 and 2 threads.
void sizes(benchmark::internal::Benchmark* b) {
  for (const long n : {100'000L, 1'000'000L, 4'000'000L})
    for (const long threads : {1L, 2L}) b->Args({n, threads, 0});
  for (const long threads : {1L, 2L}) b->Args({1'000'000L, threads, 1});
  b->ArgNames({"V", "threads", "shuffled"})->UseRealTime()->Unit(benchmark::kMillisecond);
}

// smooth() runs 8 iterations: 100k and 1M only.
void smooth_sizes(benchmark::internal::Benchmark* b) {
  for (const long n : {100'000L, 1'000'000L})
    for (const long threads : {1L, 2L}) b->Args({n, threads, 0});
  b->ArgNames({"V", "threads", "shuffled"})->UseRealTime()->Unit(benchmark::kMillisecond);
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
BENCHMARK(BM_PeakMemory)
    ->Arg(1'000'000)
    ->Arg(4'000'000)
    ->Iterations(1)
    ->UseRealTime()
    ->Unit(benchmark::kMillisecond);

BENCHMARK_MAIN();
