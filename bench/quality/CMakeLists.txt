# The quality experiment (docs/QUALITY.md): psm_quality writes error curves as CSV; plot.py and
# report.py turn them into PNGs and docs/QUALITY.md; run.sh does all of it.
find_package(CLI11 REQUIRED)

# The method table and the per-curve driver, shared with tests/quality_test.cpp.
add_library(psm_quality_lib STATIC methods.cpp experiment.cpp best.cpp)
psm_target(psm_quality_lib)
target_link_libraries(psm_quality_lib PUBLIC psm::engine psm::io)

add_executable(psm_quality quality.cpp)
psm_target(psm_quality)
target_link_libraries(psm_quality PRIVATE psm_quality_lib psm_test_support TBB::tbb CLI11::CLI11)
