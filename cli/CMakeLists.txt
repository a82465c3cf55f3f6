find_package(CLI11 REQUIRED)
find_package(nlohmann_json 3 REQUIRED)

add_executable(psm
  main.cpp
  common.cpp
  cmd_info.cpp
  cmd_convert.cpp
  cmd_demo.cpp
  cmd_eval.cpp
  cmd_noise.cpp
  cmd_smooth.cpp
  cmd_render.cpp
)
psm_target(psm)
psm_driver_code(psm)
psm_precompile(psm PRIVATE <CLI/CLI.hpp> <nlohmann/json.hpp> <tbb/global_control.h> <algorithm>
               <cmath> <filesystem> <iostream> <memory> <optional> <string> <vector>)
target_include_directories(psm PRIVATE ${PROJECT_SOURCE_DIR})
set_source_files_properties(main.cpp PROPERTIES
                            COMPILE_DEFINITIONS PSM_VERSION="${PROJECT_VERSION}")
target_link_libraries(psm PRIVATE psm::engine psm::io psm::render TBB::tbb CLI11::CLI11
                      nlohmann_json::nlohmann_json)
