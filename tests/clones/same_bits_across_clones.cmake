# Every clone of the kernels computes the same bits (engine/detail/branchless.hpp): the psm CLI
# run natively and under Valgrind writes the same bytes. Valgrind's virtual CPU (3.19, Debian 12)
# has no AVX-512, so under it the resolvers pick the AVX2 clones; natively, on a CPU with the
# x86-64-v4 features, the x86-64-v4 ones (16 lanes in the update, 16-wide transposes). (A
# Valgrind that emulated AVX-512 would make both runs take one clone and this test vacuous.)
# Compared: smooths with robust (frames, faces, robust curvature, robust update, back step,
# normal filter and fit), paper (metric, update), paper with its kernel and the continuous
# conductance, normal-filter alone, the first two also on a mesh with long stars and rings, and
# the curvature image of `psm render` (curvature_range).
# Skips (prints SKIPPED) without valgrind or x86-64-v4, where both runs take one clone.
# Usage: cmake -DPSM=psm -DVALGRIND=valgrind -DWORK_DIR=dir -P same_bits_across_clones.cmake
if(NOT VALGRIND OR NOT EXISTS "${VALGRIND}")
  message("SKIPPED: valgrind not found (install it and reconfigure to compare the clones)")
  return()
endif()
if(NOT EXISTS /proc/cpuinfo)
  message("SKIPPED: no /proc/cpuinfo to tell whether the CPU has AVX-512")
  return()
endif()
file(READ /proc/cpuinfo cpuinfo LIMIT 200000)
foreach(f avx512f avx512bw avx512cd avx512dq avx512vl)  # the x86-64-v4 clone's AVX-512 part
  if(NOT cpuinfo MATCHES " ${f}( |\n)")
    message("SKIPPED: this CPU has no ${f}: natively and under valgrind the same clone runs")
    return()
  endif()
endforeach()
file(REMOVE_RECURSE "${WORK_DIR}")
file(MAKE_DIRECTORY "${WORK_DIR}")

function(run)
  execute_process(COMMAND ${ARGN} WORKING_DIRECTORY "${WORK_DIR}" RESULT_VARIABLE rc
                  OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(rc)
    list(JOIN ARGN " " cmd)
    message(FATAL_ERROR "failed (${rc}): ${cmd}\n${out}${err}")
  endif()
endfunction()
set(vg ${VALGRIND} -q --tool=none)  # (a crash or an illegal instruction fails run())

# Natively made inputs: the demo's box (its result by the paper's method) with noise again, and a
# bipyramid over a square outline of 600 vertices with noise: its two apexes have stars of 600
# corners and rings of 600 slots, past the frames pass's block of 512 corners and the update's 16
# lanes and 512-slot pieces (their paths for long stars and rings).
run(${PSM} demo --resolution 20 -o box.ply)
run(${PSM} noise box.ply -o noisy.ply --sigma 0.3 --seed 7)
set(off "OFF\n602 1200 0\n")
foreach(t RANGE 0 599)  # the outline, counter-clockwise in the plane z = 0
  math(EXPR side "${t} / 150")
  math(EXPR k "${t} % 150")
  math(EXPR back "150 - ${k}")
  set(xy "${k} 0;150 ${k};${back} 150;0 ${back}")
  list(GET xy ${side} p)
  string(APPEND off "${p} 0\n")
endforeach()
string(APPEND off "75 75 60\n75 75 -60\n")  # apexes 600 and 601
foreach(t RANGE 0 599)
  math(EXPR u "(${t} + 1) % 600")
  string(APPEND off "3 600 ${t} ${u}\n3 601 ${u} ${t}\n")
endforeach()
file(WRITE "${WORK_DIR}/bipyramid.off" "${off}")
run(${PSM} noise bipyramid.off -o noisy_fan.ply --sigma 0.02 --seed 7)

set(n 0)
set(flags_robust "")
set(flags_paper --variant paper)
set(flags_paperk --variant paper --kernel paper --conductance continuous)  # (closed: no boundary)
set(flags_nf --method normal-filter)
foreach(cfg robust paper paperk nf fan_robust fan_paper)  # fan_: the same on the bipyramid
  string(REGEX REPLACE "^fan_" "" kind "${cfg}")
  set(flags ${flags_${kind}})
  set(in noisy.ply)
  if(cfg MATCHES "^fan_")
    set(in noisy_fan.ply)
  endif()
  run(${PSM} smooth ${in} -o native_${cfg}.ply -q ${flags})
  run(${vg} ${PSM} smooth ${in} -o valgrind_${cfg}.ply -q ${flags})
  execute_process(COMMAND ${CMAKE_COMMAND} -E compare_files native_${cfg}.ply valgrind_${cfg}.ply
                  WORKING_DIRECTORY "${WORK_DIR}" RESULT_VARIABLE differ)
  if(differ)
    list(JOIN flags " " shown)
    message(FATAL_ERROR "psm smooth (${cfg}: ${shown}): the AVX-512 and AVX2 clones wrote "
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
