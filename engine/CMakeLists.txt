add_library(psm_engine
  buffer.cpp
  mesh.cpp
  curvature.cpp
  psm.cpp
  detail/curvature_kernels.cpp
  detail/median.cpp
  detail/psm_kernels.cpp
  detail/psm_robust_kernels.cpp
  metrics.cpp
  noise.cpp
  noise_level.cpp
  risk.cpp
  normal_filter.cpp
  orientation.cpp
  seams.cpp
  triangle_locator.cpp
  smoother.cpp
  laplacian.cpp
  bilateral.cpp
  neighbors.cpp
  nim.cpp
  mcf.cpp
  reorder.cpp
)
add_library(psm::engine ALIAS psm_engine)
set_target_properties(psm_engine PROPERTIES EXPORT_NAME engine OUTPUT_NAME psm_engine)
psm_target(psm_engine)
target_include_directories(psm_engine PUBLIC
    $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>
    $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>
    # internal includes read "engine/..."; users write <psm/engine/...>
    $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/psm>)
target_link_libraries(psm_engine
    PUBLIC Eigen3::Eigen
    PRIVATE TBB::tbb nanoflann::nanoflann Threads::Threads)
# Determinism: no FMA contraction, so a vector body and its scalar remainder round alike and the
# result does not depend on where thread chunks start (STYLE section 6).
target_compile_options(psm_engine PRIVATE $<$<CXX_COMPILER_ID:GNU,Clang>:-ffp-contract=off>)
if(PSM_NATIVE)
  target_compile_options(psm_engine PRIVATE -march=native)
endif()
# The PSM and curvature kernels: -fno-math-errno lets std::sqrt compile to the instruction (and
# vectorise), -fno-trapping-math lets GCC if-convert float selects. Neither changes a value (no
# -ffast-math; -ffp-contract=off above still applies).
set_source_files_properties(psm.cpp curvature.cpp detail/curvature_kernels.cpp
    detail/psm_kernels.cpp detail/psm_robust_kernels.cpp
    normal_filter.cpp
  orientation.cpp
  seams.cpp
    PROPERTIES COMPILE_OPTIONS "$<$<CXX_COMPILER_ID:GNU,Clang>:-fno-math-errno;-fno-trapping-math>")
