find_path(FAST_FLOAT_INCLUDE_DIR fast_float/fast_float.h REQUIRED)

add_library(psm_io
  mesh_io.cpp
  attributes.cpp
  polygons.cpp
  file_io.cpp
  memory.cpp
  ply.cpp
  obj.cpp
  off.cpp
  stl.cpp
)
add_library(psm::io ALIAS psm_io)
set_target_properties(psm_io PROPERTIES EXPORT_NAME io OUTPUT_NAME psm_io)
psm_target(psm_io)
target_include_directories(psm_io PUBLIC
    $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>
    $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>
    # internal includes read "engine/..."; users write <psm/engine/...>
    $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/psm>)
target_include_directories(psm_io SYSTEM PRIVATE ${FAST_FLOAT_INCLUDE_DIR})
target_link_libraries(psm_io PUBLIC psm_engine)
