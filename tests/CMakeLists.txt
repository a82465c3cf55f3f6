find_package(GTest REQUIRED)
include(GoogleTest)

# What nearly every test file parses (third-party and standard headers only: cmake/
# psm_target_options.cmake, psm_precompile). Compiled once, with psm_engine_tests, and reused by
# every other test executable, which therefore share its flags (psm_test_settings).
set(PSM_TEST_PCH <gtest/gtest.h> <gmock/gmock.h> <tbb/global_control.h> <tbb/parallel_for.h>
    <tbb/task_arena.h> <algorithm> <array> <chrono> <cmath> <cstdint> <cstdio> <cstdlib>
    <cstring> <filesystem> <fstream> <functional> <limits> <map> <memory> <numeric> <optional>
    <random> <set> <sstream> <string> <thread> <vector>)

# Compile and link settings of every test executable.
function(psm_test_settings name)
  psm_target(${name})
  psm_driver_code(${name})
  # As the engine: the tests' scalar references of the kernels must round as the kernels do.
  target_compile_options(${name} PRIVATE $<$<CXX_COMPILER_ID:GNU,Clang>:-ffp-contract=off>)
  target_link_libraries(${name} PRIVATE psm_test_support psm::engine psm::io TBB::tbb
                        GTest::gtest GTest::gmock GTest::gtest_main)
  if(name STREQUAL "psm_engine_tests")
    psm_precompile(${name} PRIVATE ${PSM_TEST_PCH})
  else()
    psm_precompile(${name} REUSE_FROM psm_engine_tests)
  endif()
endfunction()

function(psm_test_executable name)
  add_executable(${name} ${ARGN})
  psm_test_settings(${name})
  gtest_discover_tests(${name} DISCOVERY_MODE PRE_TEST
                       PROPERTIES ENVIRONMENT "PSM_BINARY=$<TARGET_FILE:psm>")
endfunction()

# Engine: mesh core, curvature, smoother.
psm_test_executable(psm_engine_tests
  buffer_test.cpp
  mesh_test.cpp
  curvature_test.cpp
  psm_test.cpp
  psm_variants_test.cpp
  metrics_test.cpp
  noise_test.cpp
  laplacian_test.cpp
  bilateral_test.cpp
  neighbors_test.cpp
  nim_test.cpp
  mcf_test.cpp
  reorder_test.cpp
  orientation_test.cpp
  risk_test.cpp
  normal_filter_test.cpp
)

# The quality experiment in small (bench/quality: its method table and driver, compiled in).
psm_test_executable(psm_quality_tests
  quality_test.cpp
  ${PROJECT_SOURCE_DIR}/bench/quality/methods.cpp
  ${PROJECT_SOURCE_DIR}/bench/quality/experiment.cpp
  ${PROJECT_SOURCE_DIR}/bench/quality/best.cpp
)

# IO: every reader and writer, real data, invalid files, corruption sweep.
psm_test_executable(psm_io_tests
  io_roundtrip_test.cpp
  io_formats_test.cpp
  io_data_test.cpp
  io_corruption_test.cpp
  io_write_test.cpp
)

# CLI: runs the psm program as a user would.
psm_test_executable(psm_cli_tests
  cli_test.cpp
)
add_dependencies(psm_cli_tests psm)
find_package(nlohmann_json 3 REQUIRED)
target_link_libraries(psm_cli_tests PRIVATE nlohmann_json::nlohmann_json)
# The program under test (ctest also sets PSM_BINARY, which wins when present).
target_compile_definitions(psm_cli_tests PRIVATE PSM_BINARY_PATH="$<TARGET_FILE:psm>")

# Render: rasteriser, cameras, figures, PNG output (decoded with libpng) and `psm render`.
psm_test_executable(psm_render_tests
  render_test.cpp
)
add_dependencies(psm_render_tests psm)
target_link_libraries(psm_render_tests PRIVATE psm::render PNG::PNG)
target_compile_definitions(psm_render_tests PRIVATE PSM_BINARY_PATH="$<TARGET_FILE:psm>")

# Robustness (issue 5): bad geometry, extreme parameters and the committed fuzz regressions
# (library); determinism as a property test (1, 2, 8 threads); the psm program on bad geometry,
# huge headers, kill -9 during a write, full disks and unwritable folders. One label per
# executable: robustness, determinism, robustness_cli.
function(psm_robustness_tests name label)
  add_executable(${name} ${ARGN})
  psm_test_settings(${name})
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/fuzz)
  target_compile_definitions(${name} PRIVATE
      PSM_FUZZ_REGRESSIONS="${PROJECT_SOURCE_DIR}/fuzz/regressions"
      PSM_BINARY_PATH="$<TARGET_FILE:psm>")
  gtest_discover_tests(${name} DISCOVERY_MODE PRE_TEST
                       PROPERTIES ENVIRONMENT "PSM_BINARY=$<TARGET_FILE:psm>"
                                  LABELS ${label} TIMEOUT 600)
endfunction()
psm_robustness_tests(psm_robustness_tests robustness
  robustness_test.cpp
  fuzz_regression_test.cpp
)
psm_robustness_tests(psm_determinism_tests determinism
  determinism_property_test.cpp
)
psm_robustness_tests(psm_robustness_cli_tests robustness_cli
  robustness_cli_test.cpp
)
add_dependencies(psm_robustness_cli_tests psm)

# The exported CMake package: install into a scratch prefix, then configure and build a small
# consumer project against it, and the README's library example, so neither can silently break.
add_test(NAME install_consumer
         COMMAND ${CMAKE_COMMAND}
                 -DBUILD_DIR=${PROJECT_BINARY_DIR}
                 -DSOURCE_DIR=${CMAKE_CURRENT_SOURCE_DIR}/install
                 -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/install_consumer
                 -DREADME=${PROJECT_SOURCE_DIR}/README.md
                 -DGENERATOR=${CMAKE_GENERATOR}
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/install/run_consumer.cmake)
set_tests_properties(install_consumer PROPERTIES LABELS "install" TIMEOUT 600)

# The kernels' per-CPU clones are really dispatched (x86-64 GCC/Clang builds with clones).
if(CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64" AND CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang"
   AND NOT CMAKE_CXX_FLAGS MATCHES "PSM_NO_CLONES" AND NOT PSM_SANITIZE MATCHES "thread"
   AND CMAKE_NM)  # (no clones under TSan: engine/detail/branchless.hpp)
  add_test(NAME vector_clones_dispatched
           COMMAND ${CMAKE_COMMAND} -DNM=${CMAKE_NM} -DLIB=$<TARGET_FILE:psm_engine>
                   -P ${CMAKE_CURRENT_SOURCE_DIR}/clones/check_clones.cmake)
  set_tests_properties(vector_clones_dispatched PROPERTIES LABELS "engine")
  # ... and compute the same bits: natively (AVX-512 clones where the CPU has it) and under
  # Valgrind (AVX2). Not in sanitizer builds, which Valgrind cannot run, nor with -march=native
  # (PSM_NATIVE), which puts the host's AVX-512 into every clone.
  if(NOT PSM_SANITIZE AND NOT PSM_NATIVE AND NOT CMAKE_CXX_FLAGS MATCHES "-march")
    find_program(PSM_VALGRIND valgrind)
    add_test(NAME vector_clones_same_bits
             COMMAND ${CMAKE_COMMAND} -DPSM=$<TARGET_FILE:psm> -DVALGRIND=${PSM_VALGRIND}
                     -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/clones_same_bits
                     -P ${CMAKE_CURRENT_SOURCE_DIR}/clones/same_bits_across_clones.cmake)
    set_tests_properties(vector_clones_same_bits PROPERTIES LABELS "engine" TIMEOUT 600
                         SKIP_REGULAR_EXPRESSION "SKIPPED:")
  endif()
endif()
