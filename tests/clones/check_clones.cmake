# Every kernel compiled with PSM_VECTOR_CLONES (engine/detail/branchless.hpp) must have its
# per-CPU dispatcher in the built library. Clang 14 silently compiled kernels whose header
# declaration lacked the attribute as one AVX-512 version without dispatch (illegal instruction
# on other CPUs); this check sees that on any machine.
# Usage: cmake -DNM=nm -DLIB=libpsm_engine.a -P check_clones.cmake
execute_process(COMMAND ${NM} ${LIB} OUTPUT_VARIABLE syms RESULT_VARIABLE rc)
if(rc)
  message(FATAL_ERROR "nm failed on ${LIB}")
endif()
foreach(k frames_range faces_range curvature_range metric_range update_range robust_update_range
          robust_curvature_range filter_normals_kernel)
  string(REGEX MATCH "[^\n]*${k}[^\n]*resolver" hit "${syms}")
  if(NOT hit)
    message(FATAL_ERROR "${k}: no dispatcher (resolver) in ${LIB}: the kernel was compiled for "
                        "one target only")
  endif()
endforeach()
message(STATUS "all 8 cloned kernels have a dispatcher")
