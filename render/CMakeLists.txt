add_library(psm_render
  image.cpp
  camera.cpp
  colormap.cpp
  font.cpp
  raster.cpp
  fields.cpp
  legend.cpp
  strip.cpp
  figure.cpp
  png.cpp
)
add_library(psm::render ALIAS psm_render)
set_target_properties(psm_render PROPERTIES EXPORT_NAME render OUTPUT_NAME psm_render)
psm_target(psm_render)
target_include_directories(psm_render PUBLIC
    $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>
    $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>
    # internal includes read "render/..."; users write <psm/render/...>
    $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/psm>)
target_link_libraries(psm_render PUBLIC psm_engine PRIVATE psm_io TBB::tbb PNG::PNG)
# Determinism: no FMA contraction, so a pixel's value does not depend on which loop body
# (vector or scalar remainder) computed it (STYLE section 6; same as the engine).
target_compile_options(psm_render PRIVATE $<$<CXX_COMPILER_ID:GNU,Clang>:-ffp-contract=off>)
