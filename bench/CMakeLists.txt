find_package(benchmark REQUIRED)

# The scan-scale inputs (1M, 4M, 16M vertices from igea), cached under the build folder.
add_library(psm_bench_inputs STATIC scan_meshes.cpp)
psm_target(psm_bench_inputs)
target_include_directories(psm_bench_inputs PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(psm_bench_inputs PUBLIC psm_test_support psm::engine psm::io TBB::tbb)
target_compile_definitions(psm_bench_inputs PRIVATE
                           PSM_BENCH_CACHE_DIR="${PROJECT_BINARY_DIR}/bench-cache")

add_executable(psm_scan_meshes make_scan_meshes.cpp)
psm_target(psm_scan_meshes)
target_link_libraries(psm_scan_meshes PRIVATE psm_bench_inputs)

function(psm_benchmark name)
  add_executable(${name} ${ARGN})
  psm_target(${name})
  target_link_libraries(${name} PRIVATE psm_bench_inputs psm::engine psm::io TBB::tbb
                        benchmark::benchmark)
endfunction()

psm_benchmark(bench_mesh bench_mesh.cpp)
psm_benchmark(bench_psm bench_psm.cpp)
psm_benchmark(bench_io bench_io.cpp)
psm_benchmark(bench_metrics bench_metrics.cpp)
psm_benchmark(bench_baselines bench_baselines.cpp)
psm_benchmark(bench_stream bench_stream.cpp)

add_subdirectory(quality)  # the quality experiment (psm_quality, docs/QUALITY.md)

if(PSM_BUILD_TESTS)  # the generator's own test, with the other tests in ctest
  find_package(GTest REQUIRED)
  include(GoogleTest)
  add_executable(psm_bench_inputs_tests scan_meshes_test.cpp)
  psm_target(psm_bench_inputs_tests)
  target_link_libraries(psm_bench_inputs_tests PRIVATE psm_bench_inputs GTest::gtest
                        GTest::gtest_main)
  gtest_discover_tests(psm_bench_inputs_tests DISCOVERY_MODE PRE_TEST)
endif()

# Peers side by side (PSM_BENCH_PEERS, off by default; issue 4): OpenMesh's JacobiLaplaceSmootherT
# and VTK's vtkWindowedSincPolyDataFilter / vtkSmoothPolyDataFilter, found from the Debian packages
# libopenmesh-dev and libvtk9-dev (scripts/setup.sh --peers), run in one binary with psm's own
# Laplacian and PSM on the same in-memory mesh. A peer that is not found is left out (message);
# with none found the binary is not built. Peer headers come in as SYSTEM (imported targets), so
# their warnings stay out of ours.
if(PSM_BENCH_PEERS)
  set(_psm_peers "")
  find_package(OpenMesh QUIET CONFIG)
  if(TARGET OpenMeshCore)
    list(APPEND _psm_peers OpenMesh)
  else()
    find_package(PkgConfig QUIET)
    if(PkgConfig_FOUND)
      pkg_check_modules(PSM_OPENMESH QUIET IMPORTED_TARGET openmesh)
      if(PSM_OPENMESH_FOUND)
        list(APPEND _psm_peers OpenMesh)
      endif()
    endif()
  endif()
  # Only the modules that hold the two filters (and what they need): CommonCore, CommonDataModel,
  # CommonExecutionModel (pulled in by FiltersCore), FiltersCore.
  find_package(VTK 9 QUIET COMPONENTS CommonCore CommonDataModel FiltersCore)
  if(VTK_FOUND)
    list(APPEND _psm_peers VTK)
  endif()

  foreach(_peer OpenMesh VTK)
    if(NOT _peer IN_LIST _psm_peers)
      message(STATUS "PSM_BENCH_PEERS: ${_peer} not found, psm_bench_peers runs without it "
                     "(install it with: sudo scripts/setup.sh --peers)")
    endif()
  endforeach()

  if(_psm_peers)
    message(STATUS "PSM_BENCH_PEERS: psm_bench_peers compares psm with: ${_psm_peers}")
    psm_benchmark(psm_bench_peers bench_peers.cpp)
    if("OpenMesh" IN_LIST _psm_peers)
      if(TARGET OpenMeshCore)
        target_link_libraries(psm_bench_peers PRIVATE OpenMeshCore)
      else()
        target_link_libraries(psm_bench_peers PRIVATE PkgConfig::PSM_OPENMESH)
      endif()
      target_compile_definitions(psm_bench_peers PRIVATE PSM_PEER_OPENMESH=1)
    endif()
    if("VTK" IN_LIST _psm_peers)
      target_link_libraries(psm_bench_peers PRIVATE VTK::CommonCore VTK::CommonDataModel
                                                    VTK::FiltersCore)
      target_compile_definitions(psm_bench_peers PRIVATE PSM_PEER_VTK=1)
      vtk_module_autoinit(TARGETS psm_bench_peers MODULES VTK::CommonCore VTK::CommonDataModel
                                                          VTK::FiltersCore)
    endif()
  else()
    message(WARNING "PSM_BENCH_PEERS is ON but neither OpenMesh nor VTK was found: "
                    "psm_bench_peers is not built (sudo scripts/setup.sh --peers)")
  endif()
endif()
