#pragma once
// Where the real meshes are (../shared/data or $PSM_DATA_DIR), for tests and benchmarks alike.

#include <cstdlib>
#include <filesystem>

namespace psm::test {

/// ../shared/data (or $PSM_DATA_DIR); empty when the folder does not exist.
inline std::filesystem::path data_dir() {
  const char* env = std::getenv("PSM_DATA_DIR");
  std::filesystem::path p = env ? env : PSM_TEST_DATA_DIR;
  std::error_code ec;
  return std::filesystem::is_directory(p, ec) ? p : std::filesystem::path();
}

}  // namespace psm::test
