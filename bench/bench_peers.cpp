// Peers side by side (issue 4; built with -DPSM_BENCH_PEERS=ON): OpenMesh's
// JacobiLaplaceSmootherT and VTK's vtkWindowedSincPolyDataFilter / vtkSmoothPolyDataFilter, run in
// the same process as psm's own uniform Laplacian (laplacian.hpp) and PSM smooth (psm.hpp), on the
// same in-memory mesh, so every psm / peer ratio comes from one run. 10 smoothing iterations
// everywhere; items_per_second = vertex-iterations per second (V * 10 per call).
//
// Mesh: the 1M scan-scale input of bench_psm.cpp (bench/scan_meshes.hpp: igea split 3-fold, a
// little noise, 1,209,089 vertices in scanner order: shuffled = 0) and the same with a fixed
// pseudo-random vertex permutation (shuffled = 1: no locality). It is converted into each
// peer's data structure once, outside every timed loop.
//
// What is timed: one whole smoothing call from a ready in-memory mesh, as its user would make it.
//  - psm: laplacian_smooth / smooth (validation, buffers and all), input -> output buffers.
//  - OpenMesh (BM_OpenMesh): construct JacobiLaplaceSmootherT (requests normals and status, adds
//    its properties), initialize() (face and vertex normals, edge weights), smooth(10); the
//    smoother is destroyed outside the timing. The counter setup_ms is the construct + initialize
//    part (steady_clock around it), which is a large share of the call. BM_OpenMeshSmoothOnly
//    times smooth(10) alone (construct + initialize paused): OpenMesh's most favourable figure.
//    OpenMesh smooths in place, so before every call the noisy positions are copied back into the
//    mesh under PauseTiming (a 12-byte-per-vertex copy, not timed).
//  - VTK: Modified() + Update() of a filter whose input is the noisy vtkPolyData (the filter reads
//    its input and writes a new output, so every call starts from the same positions; no reset).
// Threads: psm runs at 1 and 2 threads (tbb::global_control). OpenMesh is serial (1 thread only).
// VTK 9.1 (Debian) has a TBB SMP backend on the same libtbb as psm: its filters run at 1 and 2
// threads under the same tbb::global_control, to show whether they use a second core.
//
// Sanity, not timed: after the loop, the counter disp_rel_e is the mean displacement of a vertex
// from the noisy input, in units of the input's mean edge length e. A peer that is misconfigured
// into doing nothing shows 0 there, and the run is also marked as an error.
#include "engine/laplacian.hpp"
#include "engine/mesh.hpp"
#include "engine/psm.hpp"
#include "scan_meshes.hpp"
#include "shapes.hpp"

#include <benchmark/benchmark.h>
#include <tbb/global_control.h>

#include <chrono>
#include <cmath>
#include <cstdint>
#include <map>
#include <memory>
#include <numeric>
#include <utility>
#include <vector>

#if PSM_PEER_OPENMESH
#include <OpenMesh/Core/Mesh/TriMesh_ArrayKernelT.hh>
#include <OpenMesh/Tools/Smoother/JacobiLaplaceSmootherT.hh>
#endif
#if PSM_PEER_VTK
#include <vtkCellArray.h>
#include <vtkNew.h>
#include <vtkPoints.h>
#include <vtkPolyData.h>
#include <vtkSmartPointer.h>
#include <vtkSmoothPolyDataFilter.h>
#include <vtkWindowedSincPolyDataFilter.h>
#endif

namespace {

using psm::Index;
using psm::Real;
namespace shapes = psm::shapes;

constexpr int kIterations = 10;  // smoothing iterations per call, for psm and every peer

// ---- the mesh: the 1M scan-scale input of bench_psm.cpp --------------------------------------

// The scan-scale input of about n vertices (bench/scan_meshes.hpp: igea split 3-fold, scanner
// order; shuffled = 1 permutes its vertex indices by a fixed pseudo-random permutation, the same
// as bench_psm.cpp's order 1).
psm::Mesh make_input(long n, bool shuffled) {
  shapes::Soup s = psm::bench::scan_soup(n);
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

struct Input {
  psm::Mesh mesh;
  double mean_edge = 0;
};

const Input& input_for(long n, bool shuffled) {
  static std::map<std::pair<long, bool>, std::unique_ptr<Input>> cache;
  auto& slot = cache[{n, shuffled}];
  if (!slot) {
    slot = std::make_unique<Input>();
    slot->mesh = make_input(n, shuffled);
    slot->mean_edge = psm::mean_edge_length(psm::view(slot->mesh));
  }
  return *slot;
}

// Mean |p_i - input_i| / e over the vertices; get(i, p) writes the result's vertex i to p.
template <class Get>
double mean_displacement(const Input& in, Get&& get) {
  const psm::Mesh& m = in.mesh;
  double sum = 0, p[3];
  for (Index i = 0; i < m.num_vertices(); ++i) {
    get(i, p);
    sum += std::sqrt((p[0] - m.x[i]) * (p[0] - m.x[i]) + (p[1] - m.y[i]) * (p[1] - m.y[i]) +
                     (p[2] - m.z[i]) * (p[2] - m.z[i]));
  }
  return sum / m.num_vertices() / in.mean_edge;
}

// Counters shared by every benchmark here; marks the run as an error when nothing moved.
void finish(benchmark::State& state, const Input& in, double disp_rel_e) {
  state.SetItemsProcessed(state.iterations() * int64_t(in.mesh.num_vertices()) * kIterations);
  state.counters["V"] = double(in.mesh.num_vertices());
  state.counters["disp_rel_e"] = disp_rel_e;
  if (!(disp_rel_e > 0) || !std::isfinite(disp_rel_e))
    state.SkipWithError("smoother did not move the vertices (misconfigured?)");
}

// Arguments: (V, shuffled, threads).
const Input& input_of(const benchmark::State& state) {
  return input_for(state.range(0), state.range(1) != 0);
}

// ---- psm -----------------------------------------------------------------------------------

template <class Fn>
void run_psm(benchmark::State& state, Fn&& fn) {
  const Input& in = input_of(state);
  const psm::Mesh& m = in.mesh;
  tbb::global_control gc(tbb::global_control::max_allowed_parallelism, std::size_t(state.range(2)));
  std::vector<Real> ox(m.num_vertices()), oy(ox.size()), oz(ox.size());
  for (auto _ : state) {
    fn(psm::view(m), psm::Span<Real>(ox), psm::Span<Real>(oy), psm::Span<Real>(oz));
    benchmark::DoNotOptimize(ox.data());
    benchmark::ClobberMemory();
  }
  finish(state, in, mean_displacement(in, [&](Index i, double* p) {
           p[0] = ox[i], p[1] = oy[i], p[2] = oz[i];
         }));
}

void BM_PsmLaplacian(benchmark::State& state) {
  psm::LaplacianParams params;  // uniform umbrella, lambda 0.5 (as OpenMesh's C0 step)
  params.iterations = kIterations;
  run_psm(state, [&](auto v, auto x, auto y, auto z) { psm::laplacian_smooth(v, params, x, y, z); });
}

void BM_PsmSmooth(benchmark::State& state) {
  psm::SmoothParams params;  // defaults, 10 iterations
  params.iterations = kIterations;
  run_psm(state, [&](auto v, auto x, auto y, auto z) { psm::smooth(v, params, x, y, z); });
}

// ---- OpenMesh ------------------------------------------------------------------------------

#if PSM_PEER_OPENMESH
using OmMesh = OpenMesh::TriMesh_ArrayKernelT<>;  // float points, like psm
using OmSmoother = OpenMesh::Smoother::JacobiLaplaceSmootherT<OmMesh>;

OmMesh& openmesh_for(long n, bool shuffled) {
  static std::map<std::pair<long, bool>, std::unique_ptr<OmMesh>> cache;
  auto& slot = cache[{n, shuffled}];
  if (!slot) {
    const psm::Mesh& m = input_for(n, shuffled).mesh;
    slot = std::make_unique<OmMesh>();
    OmMesh& om = *slot;
    om.reserve(m.num_vertices(), size_t(m.num_vertices()) + m.num_faces(), m.num_faces());
    for (Index i = 0; i < m.num_vertices(); ++i) om.add_vertex(OmMesh::Point(m.x[i], m.y[i], m.z[i]));
    for (Index f = 0; f < m.num_faces(); ++f)
      om.add_face(OmMesh::VertexHandle(int(m.triangles[3 * f])),
                  OmMesh::VertexHandle(int(m.triangles[3 * f + 1])),
                  OmMesh::VertexHandle(int(m.triangles[3 * f + 2])));
  }
  return *slot;
}

// What OpenMesh offers (LaplaceSmootherT::initialize picks the weights from the component):
// Tangential_and_Normal -> uniform weights, Normal -> cotangent weights (no tangential
// projection, no error bound: a full weighted Laplacian step); continuity C0 = Laplacian step
// (lambda 0.5), C1 = bi-Laplacian step (OpenMesh's "continuity" variant; C2 is not implemented:
// compute_new_positions does nothing for it).
struct OmVariant {
  OmSmoother::Component component;
  OmSmoother::Continuity continuity;
};

// whole_call: construct + initialize + smooth(10) timed (what a user pays, and what psm's rows
// time); otherwise only smooth(10) (construct + initialize under PauseTiming: OpenMesh's best case).
void run_openmesh(benchmark::State& state, OmVariant variant, bool whole_call) {
  const Input& in = input_of(state);
  OmMesh& om = openmesh_for(state.range(0), state.range(1) != 0);
  const Index V = in.mesh.num_vertices();
  OmMesh::Point* points = &om.point(OmMesh::VertexHandle(0));  // the contiguous v:points property
  const std::vector<OmMesh::Point> noisy(points, points + V);
  double setup_seconds = 0;
  for (auto _ : state) {
    state.PauseTiming();
    std::copy(noisy.begin(), noisy.end(), points);  // every call starts from the noisy positions
    if (whole_call) state.ResumeTiming();
    const auto t0 = std::chrono::steady_clock::now();
    auto smoother = std::make_unique<OmSmoother>(om);
    smoother->initialize(variant.component, variant.continuity);
    setup_seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (!whole_call) state.ResumeTiming();
    smoother->smooth(kIterations);
    benchmark::ClobberMemory();
    state.PauseTiming();
    smoother.reset();  // releases the normals and properties it added: not timed
    state.ResumeTiming();
  }
  state.counters["setup_ms"] = 1e3 * setup_seconds / double(state.iterations());
  finish(state, in, mean_displacement(in, [&](Index i, double* p) {
           p[0] = points[i][0], p[1] = points[i][1], p[2] = points[i][2];
         }));
  std::copy(noisy.begin(), noisy.end(), points);  // leave the cached mesh noisy
}

void BM_OpenMesh(benchmark::State& state, OmVariant variant) { run_openmesh(state, variant, true); }
void BM_OpenMeshSmoothOnly(benchmark::State& state, OmVariant variant) {
  run_openmesh(state, variant, false);
}
#endif

// ---- VTK -----------------------------------------------------------------------------------

#if PSM_PEER_VTK
vtkPolyData* vtk_for(long n, bool shuffled) {
  static std::map<std::pair<long, bool>, vtkSmartPointer<vtkPolyData>> cache;
  auto& slot = cache[{n, shuffled}];
  if (!slot) {
    const psm::Mesh& m = input_for(n, shuffled).mesh;
    vtkNew<vtkPoints> points;
    points->SetDataTypeToFloat();  // like psm
    points->SetNumberOfPoints(vtkIdType(m.num_vertices()));
    for (Index i = 0; i < m.num_vertices(); ++i)
      points->SetPoint(vtkIdType(i), double(m.x[i]), double(m.y[i]), double(m.z[i]));
    vtkNew<vtkCellArray> triangles;
    triangles->AllocateExact(vtkIdType(m.num_faces()), vtkIdType(m.triangles.size()));
    for (Index f = 0; f < m.num_faces(); ++f) {
      const vtkIdType c[3] = {vtkIdType(m.triangles[3 * f]), vtkIdType(m.triangles[3 * f + 1]),
                              vtkIdType(m.triangles[3 * f + 2])};
      triangles->InsertNextCell(3, c);
    }
    slot = vtkSmartPointer<vtkPolyData>::New();
    slot->SetPoints(points);
    slot->SetPolys(triangles);
  }
  return slot;
}

template <class Filter, class Configure>
void run_vtk(benchmark::State& state, Configure&& configure) {
  const Input& in = input_of(state);
  vtkPolyData* input = vtk_for(state.range(0), state.range(1) != 0);
  const auto threads = state.range(2);
  // VTK's SMP backend is TBB on the same libtbb.so.12 as psm, so this caps it too (vtkSMPTools.h
  // of VTK 9.1 does not compile as C++20, hence no vtkSMPTools::Initialize).
  tbb::global_control gc(tbb::global_control::max_allowed_parallelism, std::size_t(threads));
  vtkNew<Filter> filter;
  filter->SetInputData(input);
  filter->SetNumberOfIterations(kIterations);
  configure(filter.Get());
  for (auto _ : state) {
    filter->Modified();  // re-executes from the (unchanged) noisy input
    filter->Update();
    benchmark::ClobberMemory();
  }
  vtkPoints* out = filter->GetOutput()->GetPoints();
  if (out == nullptr || out->GetNumberOfPoints() != vtkIdType(in.mesh.num_vertices())) {
    finish(state, in, 0);
    return;
  }
  finish(state, in, mean_displacement(in, [&](Index i, double* p) { out->GetPoint(i, p); }));
}

// Defaults (pass band 0.1, no feature-edge smoothing, no coordinate normalisation), 10 iterations
// (the degree of its Chebyshev filter).
void BM_VtkWindowedSinc(benchmark::State& state) {
  run_vtk<vtkWindowedSincPolyDataFilter>(state, [](vtkWindowedSincPolyDataFilter*) {});
}

// Uniform Laplacian with relaxation factor 0.5 (psm's and OpenMesh's step; VTK's default 0.01
// only changes how far vertices move, not the cost), convergence 0 (never stops early).
void BM_VtkSmooth(benchmark::State& state) {
  run_vtk<vtkSmoothPolyDataFilter>(state, [](vtkSmoothPolyDataFilter* f) {
    f->SetRelaxationFactor(0.5);
    f->SetConvergence(0.0);
  });
}
#endif

// ---- registration --------------------------------------------------------------------------

constexpr long kV = psm::bench::kScanSizes[0];  // the 1M scan-scale input

void args(benchmark::internal::Benchmark* b, std::initializer_list<long> threads) {
  for (const long shuffled : {0L, 1L})
    for (const long t : threads) b->Args({kV, shuffled, t});
  b->ArgNames({"V", "shuffled", "threads"})->UseRealTime()->Unit(benchmark::kMillisecond);
}
void threaded(benchmark::internal::Benchmark* b) { args(b, {1, 2}); }
[[maybe_unused]] void serial(benchmark::internal::Benchmark* b) { args(b, {1}); }

}  // namespace

BENCHMARK(BM_PsmLaplacian)->Apply(threaded);
BENCHMARK(BM_PsmSmooth)->Apply(threaded);
#if PSM_PEER_OPENMESH
constexpr OmVariant kOmUniform{OmSmoother::Tangential_and_Normal, OmSmoother::C0};
constexpr OmVariant kOmCotangent{OmSmoother::Normal, OmSmoother::C0};
constexpr OmVariant kOmUniformC1{OmSmoother::Tangential_and_Normal, OmSmoother::C1};
constexpr OmVariant kOmCotangentC1{OmSmoother::Normal, OmSmoother::C1};
BENCHMARK_CAPTURE(BM_OpenMesh, uniform, kOmUniform)->Apply(serial);
BENCHMARK_CAPTURE(BM_OpenMesh, cotangent, kOmCotangent)->Apply(serial);
BENCHMARK_CAPTURE(BM_OpenMesh, uniform_C1, kOmUniformC1)->Apply(serial);
BENCHMARK_CAPTURE(BM_OpenMesh, cotangent_C1, kOmCotangentC1)->Apply(serial);
BENCHMARK_CAPTURE(BM_OpenMeshSmoothOnly, uniform, kOmUniform)->Apply(serial);
BENCHMARK_CAPTURE(BM_OpenMeshSmoothOnly, cotangent, kOmCotangent)->Apply(serial);
#endif
#if PSM_PEER_VTK
BENCHMARK(BM_VtkWindowedSinc)->Apply(threaded);
BENCHMARK(BM_VtkSmooth)->Apply(threaded);
#endif

BENCHMARK_MAIN();
