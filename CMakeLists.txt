cmake_minimum_required(VERSION 3.21)
project(psm VERSION 0.1.0 LANGUAGES CXX
        DESCRIPTION "Parallel probabilistic mesh smoothing (El Ouafdi, Ziou, Krim 2008)")

include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

option(PSM_BUILD_TESTS "Build the GoogleTest suite"             ${PROJECT_IS_TOP_LEVEL})
option(PSM_BUILD_BENCH "Build the Google Benchmark suite"       ${PROJECT_IS_TOP_LEVEL})
option(PSM_BUILD_CLI   "Build the psm command-line program"     ${PROJECT_IS_TOP_LEVEL})
option(PSM_INSTALL     "Install the libraries and CMake package" ${PROJECT_IS_TOP_LEVEL})
option(PSM_NATIVE      "Compile the engine with -march=native"   OFF)
option(PSM_WERROR      "Treat warnings as errors"                OFF)
option(PSM_BENCH_PEERS "Benchmark against OpenMesh and VTK when found" OFF)
option(PSM_BUILD_FUZZERS "Build the libFuzzer targets in fuzz/ (clang only)" OFF)
option(PSM_PCH "Precompile third-party headers for the CLI and the tests" ON)
set(PSM_SANITIZE "" CACHE STRING
    "Sanitizers for every psm target: '', 'address,undefined', 'thread' or 'fuzzer' (clang)")

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

list(APPEND CMAKE_MODULE_PATH "${PROJECT_SOURCE_DIR}/cmake")
include(psm_target_options)

find_package(Threads REQUIRED)
find_package(TBB REQUIRED)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(nanoflann REQUIRED)
find_package(PNG REQUIRED)  # psm::render writes PNG through libpng

add_subdirectory(engine)
add_subdirectory(io)
add_subdirectory(render)
if(PSM_BUILD_CLI)
  add_subdirectory(cli)
endif()
if(PSM_BUILD_TESTS OR PSM_BUILD_BENCH)
  # Where the real meshes are (../shared/data beside the project); tests skip with a message when
  # the folder is absent. PSM_DATA_DIR in the environment overrides it at run time.
  set(PSM_TEST_DATA_DIR "${PROJECT_SOURCE_DIR}/../shared/data" CACHE PATH "Real test meshes")
  # Shape generators and test helpers (tests/shapes.hpp ...), shared by tests/ and bench/.
  add_library(psm_test_support INTERFACE)
  target_include_directories(psm_test_support INTERFACE ${PROJECT_SOURCE_DIR}/tests)
  target_link_libraries(psm_test_support INTERFACE psm::engine)
  target_compile_definitions(psm_test_support INTERFACE PSM_TEST_DATA_DIR="${PSM_TEST_DATA_DIR}"
                             PSM_TEST_SCRATCH_DIR="${PROJECT_BINARY_DIR}/test-scratch")
endif()
if(PSM_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(PSM_BUILD_BENCH)
  add_subdirectory(bench)
endif()
if(PSM_BUILD_FUZZERS)
  enable_testing()
  add_subdirectory(fuzz)
endif()

if(PSM_INSTALL)
  install(TARGETS psm_engine psm_io psm_render EXPORT psmTargets
          ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
          LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
          RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
  install(DIRECTORY engine/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/psm/engine
          FILES_MATCHING PATTERN "*.hpp" PATTERN "detail" EXCLUDE)
  install(DIRECTORY io/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/psm/io
          FILES_MATCHING PATTERN "*.hpp" PATTERN "detail" EXCLUDE)
  install(DIRECTORY render/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/psm/render
          FILES_MATCHING PATTERN "*.hpp" PATTERN "detail" EXCLUDE)
  if(PSM_BUILD_CLI)
    install(TARGETS psm RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
  endif()
  install(EXPORT psmTargets NAMESPACE psm:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/psm)
  configure_package_config_file(cmake/psmConfig.cmake.in
      ${PROJECT_BINARY_DIR}/psmConfig.cmake
      INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/psm)
  write_basic_package_version_file(${PROJECT_BINARY_DIR}/psmConfigVersion.cmake
      COMPATIBILITY SameMajorVersion)
  install(FILES ${PROJECT_BINARY_DIR}/psmConfig.cmake ${PROJECT_BINARY_DIR}/psmConfigVersion.cmake
          DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/psm)
endif()
