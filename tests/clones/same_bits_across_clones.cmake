# Every clone of the kernels computes the same bits (engine/detail/branchless.hpp): the psm CLI
# run natively and under Valgrind writes the same bytes. Valgrind's virtual CPU has no AVX-512,
# so under it the resolvers pick the AVX2 clones; natively, on a CPU with AVX-512, the
# x86-64-v4 ones (16 lanes in the update, 16-wide transposes). The outputs of the variants that
# reach every cloned kernel are compared: robust (frames, faces, robust curvature, robust update,
# back step, normal filter and fit), paper (metric, update), and the curvature image of
# `psm render` (curvature_range).
# Skips (prints SKIPPED) without valgrind or without AVX-512, where both runs take one clone.
# Usage: cmake -DPSM=psm -DVALGRIND=valgrind -DWORK_DIR=dir -P same_bits_across_clones.cmake
if(NOT VALGRIND OR NOT EXISTS "${VALGRIND}")
  message("SKIPPED: valgrind not found (install it to compare the clones)")
  return()
endif()
file(READ /proc/cpuinfo cpuinfo LIMIT 200000)
if(NOT cpuinfo MATCHES "avx512f")
  message("SKIPPED: this CPU has no AVX-512F: natively and under valgrind the same clone runs")
  return()
endif()
file(REMOVE_RECURSE "${WORK_DIR}")
file(MAKE_DIRECTORY "${WORK_DIR}")

function(run)
  execute_process(COMMAND ${ARGN} WORKING_DIRECTORY "${WORK_DIR}" RESULT_VARIABLE rc
                  OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(rc)
    message(FATAL_ERROR "failed (${rc}): ${ARGN}\n${out}${err}")
  endif()
endfunction()
set(vg ${VALGRIND} -q --tool=none --error-exitcode=3)

# Natively made inputs: the demo's box (its robust result) with noise again.
run(${PSM} demo --resolution 20 -o box.ply)
run(${PSM} noise box.ply -o noisy.ply --sigma 0.3 --seed 7)

set(n 0)
foreach(cfg robust paper paperk nf)
  if(cfg STREQUAL "robust")
    set(flags "")
  elseif(cfg STREQUAL "paper")
    set(flags --variant paper)
  elseif(cfg STREQUAL "paperk")
    set(flags --variant paper --kernel paper --conductance continuous --boundary free)
  else()
    set(flags --method normal-filter)
  endif()
  run(${PSM} smooth noisy.ply -o native_${cfg}.ply -q ${flags})
  run(${vg} ${PSM} smooth noisy.ply -o valgrind_${cfg}.ply -q ${flags})
  execute_process(COMMAND ${CMAKE_COMMAND} -E compare_files native_${cfg}.ply valgrind_${cfg}.ply
                  WORKING_DIRECTORY "${WORK_DIR}" RESULT_VARIABLE differ)
  if(differ)
    message(FATAL_ERROR "psm smooth (${cfg}: ${flags}): the AVX-512 and AVX2 clones wrote "
                        "different bytes "
                        "(${WORK_DIR}/native_${cfg}.ply, valgrind_${cfg}.ply)")
  endif()
  math(EXPR n "${n} + 1")
endforeach()

# The curvature estimate itself (compute_curvature: curvature_range), as `psm render` colours it.
run(${PSM} render box.ply -o native_curvature.png --color curvature)
run(${vg} ${PSM} render box.ply -o valgrind_curvature.png --color curvature)
execute_process(COMMAND ${CMAKE_COMMAND} -E compare_files native_curvature.png
                        valgrind_curvature.png
                WORKING_DIRECTORY "${WORK_DIR}" RESULT_VARIABLE differ)
if(differ)
  message(FATAL_ERROR "psm render --color curvature: the clones drew different images")
endif()
message(STATUS "${n} smooths and a curvature image: the same bytes from the AVX-512 and AVX2 "
               "clones")
