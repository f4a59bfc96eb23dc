// Fuzz target for centerline JSON files.
#include "features/centerline.h"
#include "src/core/errors.h"
#include "tests/fuzz/fuzz_input.h"
#include "src/io/centerline_json.h"

namespace colonray::fuzz {

int centerline(const std::uint8_t* data, std::size_t size) {
  static InputFile file("centerline.json");
  try {
    read_centerline_json(file.write(data, size));
  } catch (const Error&) {
  }
  return 0;
}

}  // namespace colonray::fuzz
