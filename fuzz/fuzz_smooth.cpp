// libFuzzer target: build_mesh, one PSM iteration and one uniform Laplacian iteration on a small
// vertex/face list decoded from the bytes (format and checks: fuzz_checks.hpp decode_mesh,
// smooth_one_input). One TBB thread: runs are reproducible and fast on small meshes.
#include "fuzz_checks.hpp"

#include <tbb/global_control.h>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static tbb::global_control one_thread(tbb::global_control::max_allowed_parallelism, 1);
  psm::fuzz::smooth_one_input(data, size);
  return 0;
}
