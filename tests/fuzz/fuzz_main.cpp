// The libFuzzer entry point of one target; COLONRAY_FUZZ_TARGET names its function in
// fuzz_input.h (set by tests/fuzz/CMakeLists.txt per executable).
#include "tests/fuzz/fuzz_input.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  return colonray::fuzz::COLONRAY_FUZZ_TARGET(data, size);
}
