// libFuzzer target: the STL (ASCII or binary: the size decides) reader through read_mesh_from_memory (checks: fuzz_checks.hpp).
#include "fuzz_checks.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  psm::fuzz::reader_one_input(data, size, psm::io::Format::stl);
  return 0;
}
