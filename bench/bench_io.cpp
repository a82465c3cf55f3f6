// Mesh I/O throughput on a generated scan-sized mesh (torus, 1024 x 1024 = 1M vertices, 2M
// triangles) written once to a temporary folder: reading binary PLY (from the page cache after
// the first pass), writing binary PLY, and reading ASCII PLY, OBJ and binary STL. Bytes are the
// file's size, so bytes_per_second reads as file throughput. Binary PLY read and write also run
// on the scan-scale inputs (bench/scan_meshes.hpp: about 1M, 4M and 16M vertices).
#include "io/mesh_io.hpp"
#include "scan_meshes.hpp"
#include "shapes.hpp"

#include <benchmark/benchmark.h>

#include <filesystem>
#include <string>

namespace {

namespace fs = std::filesystem;

struct Files {
  fs::path dir;
  psm::shapes::Soup soup;
  std::string ply_binary, ply_ascii, obj, stl;

  Files() : dir(fs::temp_directory_path() / "psm_bench_io") {
    fs::create_directories(dir);
    soup = psm::shapes::torus(2.0, 0.7, 1024, 1024);
    psm::shapes::jitter(soup, 1e-3, 5);  // scan-like mantissas for the text formats
    ply_binary = write("mesh.ply", {});
    ply_ascii = write("mesh_ascii.ply", {true, {}});
    obj = write("mesh.obj", {});
    stl = write("mesh.stl", {});
  }
  ~Files() { fs::remove_all(dir); }

  std::string write(const char* name, const psm::io::WriteOptions& opt) {
    const std::string path = (dir / name).string();
    psm::io::write_mesh(path, soup.x, soup.y, soup.z, soup.tri, {}, opt);
    return path;
  }
};

Files& files() {
  static Files f;
  return f;
}

void read_file(benchmark::State& state, const std::string& path) {
  const auto bytes = std::int64_t(fs::file_size(path));
  for (auto _ : state) {
    psm::io::MeshData m = psm::io::read_mesh(path);
    benchmark::DoNotOptimize(m.x.data());
    if (m.triangles.size() != files().soup.tri.size()) state.SkipWithError("wrong face count");
  }
  state.SetBytesProcessed(state.iterations() * bytes);
}

void BM_ReadPlyBinary(benchmark::State& state) { read_file(state, files().ply_binary); }
void BM_ReadPlyAscii(benchmark::State& state) { read_file(state, files().ply_ascii); }
void BM_ReadObj(benchmark::State& state) { read_file(state, files().obj); }
void BM_ReadStlBinary(benchmark::State& state) { read_file(state, files().stl); }

void BM_WritePlyBinary(benchmark::State& state) {
  Files& f = files();
  const std::string path = (f.dir / "out.ply").string();
  for (auto _ : state) psm::io::write_mesh(path, f.soup.x, f.soup.y, f.soup.z, f.soup.tri);
  state.SetBytesProcessed(state.iterations() * std::int64_t(fs::file_size(path)));
}

// Binary PLY at scan scale: the cached input file itself (from the page cache after the first
// pass), and writing it back to the cache folder.
void BM_ReadPlyBinaryScan(benchmark::State& state) {
  const std::string path = psm::bench::scan_mesh_file(state.range(0)).string();
  const auto bytes = std::int64_t(fs::file_size(path));
  std::int64_t V = 0;
  for (auto _ : state) {
    psm::io::MeshData m = psm::io::read_mesh(path);
    V = std::int64_t(m.x.size());
    benchmark::DoNotOptimize(m.x.data());
  }
  state.SetBytesProcessed(state.iterations() * bytes);
  state.SetItemsProcessed(state.iterations() * V);
}

void BM_WritePlyBinaryScan(benchmark::State& state) {
  const psm::shapes::Soup& s = psm::bench::scan_soup(state.range(0));
  const std::string path = (psm::bench::cache_dir() / "bench_io_write.ply").string();
  for (auto _ : state) psm::io::write_mesh(path, s.x, s.y, s.z, s.tri);
  state.SetBytesProcessed(state.iterations() * std::int64_t(fs::file_size(path)));
  state.SetItemsProcessed(state.iterations() * std::int64_t(s.num_vertices()));
  fs::remove(path);
}

void scan_sizes(benchmark::internal::Benchmark* b) {
  for (const long n : psm::bench::kScanSizes) b->Arg(n);
  b->ArgName("V")->UseRealTime()->Unit(benchmark::kMillisecond);
}
BENCHMARK(BM_ReadPlyBinaryScan)->Apply(scan_sizes);
BENCHMARK(BM_WritePlyBinaryScan)->Apply(scan_sizes);

BENCHMARK(BM_ReadPlyBinary)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_WritePlyBinary)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_ReadPlyAscii)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_ReadObj)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_ReadStlBinary)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
