#pragma once
// Helpers shared by the test executables: where the real meshes are, and skipping without them.

#include "data_dir.hpp"

#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <string>

namespace psm::test {

/// A fresh, empty scratch folder for one test (removed and re-created), under the build tree
/// (PSM_TEST_SCRATCH_DIR): two checkouts or build trees testing at once do not share it. Each
/// test has a name of its own (ctest -j runs tests at once).
inline std::filesystem::path scratch_dir(const std::string& name) {
#ifdef PSM_TEST_SCRATCH_DIR
  auto p = std::filesystem::path(PSM_TEST_SCRATCH_DIR) / name;
#else
  auto p = std::filesystem::temp_directory_path() / ("psm_test_" + name);
#endif
  std::filesystem::remove_all(p);
  std::filesystem::create_directories(p);
  return p;
}

}  // namespace psm::test

/// Skips the current test, saying why, when ../shared/data is not there.
#define PSM_REQUIRE_DATA()                                                                 \
  do {                                                                                     \
    if (::psm::test::data_dir().empty())                                                   \
      GTEST_SKIP() << "real meshes not found at " PSM_TEST_DATA_DIR                        \
                   << " (set PSM_DATA_DIR); skipping";                                     \
  } while (0)
