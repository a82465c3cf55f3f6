// Makes (or finds) the cached scan-scale inputs and prints what they are:
//   psm_scan_meshes [NOMINAL_VERTICES...]   (default: 1000000 4000000 16000000)
#include "scan_meshes.hpp"

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <vector>

int main(int argc, char** argv) {
  std::vector<long> sizes;
  for (int i = 1; i < argc; ++i) sizes.push_back(std::atol(argv[i]));
  if (sizes.empty()) sizes.assign(std::begin(psm::bench::kScanSizes), std::end(psm::bench::kScanSizes));
  try {
    std::printf("source: %s\ncache: %s\n", psm::bench::scan_source().c_str(),
                psm::bench::cache_dir().c_str());
    for (const long n : sizes) {
      const auto t0 = std::chrono::steady_clock::now();
      const auto file = psm::bench::scan_mesh_file(n);
      const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      const auto& soup = psm::bench::scan_soup(n);
      std::printf("%ld: %s, %u vertices, %u faces (%.1f s)\n", n, file.c_str(), soup.num_vertices(),
                  soup.num_faces(), s);
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "psm_scan_meshes: error: %s\n", e.what());
    return 1;
  }
}
