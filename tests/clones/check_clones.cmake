# Every kernel compiled with PSM_VECTOR_CLONES (engine/detail/branchless.hpp) must have its
# per-CPU dispatcher in the built library. Clang 14 silently compiled kernels whose header
# declaration lacked the attribute as one AVX-512 version without dispatch (illegal instruction
# on other CPUs); this check sees that on any machine.
# Usage: cmake -DNM=nm -DLIB=libpsm_engine.a -P check_clones.cmake
execute_process(COMMAND ${NM} ${LIB} OUTPUT_VARIABLE syms RESULT_VARIABLE rc)
if(rc)
  message(FATAL_ERROR "nm failed on ${LIB}")
endif()
foreach(k frames_range_kernel faces_range_kernel curvature_range_kernel metric_range_kernel
          update_range_kernel robust_update_range_kernel robust_curvature_range_kernel
          filter_normals_kernel back_step_range_kernel fit_faces_kernel)
  # Mangled in the anonymous namespace: _GLOBAL__N_1, the length, the name
  # ("_GLOBAL__N_119update_range_kernel"), so that one kernel's name inside another's
  # ("robust_update_range_kernel") does not count for it.
  string(LENGTH "${k}" n)
  string(REGEX MATCH "[^\n]*_GLOBAL__N_1${n}${k}[^\n]*resolver" hit "${syms}")
  if(NOT hit)
    message(FATAL_ERROR "${k}: no dispatcher (resolver) in ${LIB}: the kernel was compiled for "
                        "one target only")
  endif()
endforeach()
message(STATUS "all 10 cloned kernels have a dispatcher")
