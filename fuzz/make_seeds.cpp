// psm_fuzz_seeds OUTDIR: writes the seed corpora of the fuzz targets (seeds.hpp) into
// OUTDIR/<target>/. fuzz/run.sh adds the files of ../shared/data/invalid at run time; nothing
// here is committed.
#include "seeds.hpp"

#include <cstdio>
#include <filesystem>
#include <fstream>

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: %s OUTDIR\n", argv[0]);
    return 1;
  }
  namespace fs = std::filesystem;
  const fs::path out = argv[1];
  psm::fuzz::make_seeds(
      [&](const std::string& target, const std::string& name, const std::vector<std::uint8_t>& b) {
        fs::create_directories(out / target);
        std::ofstream f(out / target / name, std::ios::binary);
        f.write(reinterpret_cast<const char*>(b.data()), std::streamsize(b.size()));
      });
  std::printf("psm_fuzz_seeds: wrote seeds to %s\n", out.c_str());
  return 0;
}
