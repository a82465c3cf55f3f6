# libFuzzer targets (PSM_BUILD_FUZZERS, clang only): one per reader and one for build_mesh +
# smoothing, the seed generator, and a ctest per target replaying its committed regression
# corpus (fuzz/regressions/<target>/). fuzz/run.sh builds and runs them.
#
# Configure with clang and a sanitizer, e.g.
#   CC=clang CXX=clang++ cmake -S . -B build-fuzz -G Ninja -DPSM_BUILD_FUZZERS=ON \
#       -DPSM_SANITIZE=address,undefined -DCMAKE_CXX_FLAGS=-fno-sanitize-recover=all
# psm_engine and psm_io get coverage instrumentation (-fsanitize=fuzzer-no-link) so that
# libFuzzer sees the code under test, not only the harness.
if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  message(FATAL_ERROR "PSM_BUILD_FUZZERS needs clang (libFuzzer); configure with CXX=clang++")
endif()

if(NOT PSM_SANITIZE MATCHES "fuzzer")
  foreach(lib psm_engine psm_io)
    target_compile_options(${lib} PRIVATE -fsanitize=fuzzer-no-link)
  endforeach()
endif()

set(PSM_FUZZ_TARGETS ply obj off stl smooth)
foreach(t ${PSM_FUZZ_TARGETS})
  add_executable(fuzz_${t} fuzz_${t}.cpp)
  psm_target(fuzz_${t})
  target_compile_options(fuzz_${t} PRIVATE -fsanitize=fuzzer)
  target_link_options(fuzz_${t} PRIVATE -fsanitize=fuzzer)
  target_link_libraries(fuzz_${t} PRIVATE psm::engine psm::io TBB::tbb)
  # The committed crashes stay fixed: each file runs once through the target (-runs=0 runs the
  # corpus and no mutations).
  set(dir ${CMAKE_CURRENT_SOURCE_DIR}/regressions/${t})
  if(EXISTS ${dir})
    add_test(NAME fuzz_regressions_${t} COMMAND fuzz_${t} -runs=0 ${dir})
    set_tests_properties(fuzz_regressions_${t} PROPERTIES LABELS "fuzz" TIMEOUT 300)
  endif()
endforeach()

add_executable(psm_fuzz_seeds make_seeds.cpp)
psm_target(psm_fuzz_seeds)
target_include_directories(psm_fuzz_seeds PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(psm_fuzz_seeds PRIVATE psm::engine psm::io)
