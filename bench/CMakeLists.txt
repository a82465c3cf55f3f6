find_package(benchmark REQUIRED)

function(psm_benchmark name)
  add_executable(${name} ${ARGN})
  psm_target(${name})
  target_link_libraries(${name} PRIVATE psm_test_support psm::engine psm::io TBB::tbb
                        benchmark::benchmark)
endfunction()

psm_benchmark(bench_mesh bench_mesh.cpp)
psm_benchmark(bench_psm bench_psm.cpp)
psm_benchmark(bench_io bench_io.cpp)
psm_benchmark(bench_metrics bench_metrics.cpp)
psm_benchmark(bench_baselines bench_baselines.cpp)

add_subdirectory(quality)  # the quality experiment (psm_quality, docs/QUALITY.md)
