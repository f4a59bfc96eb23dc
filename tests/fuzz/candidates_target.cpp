// Fuzz target for candidates JSON files.
#include "features/candidates.h"
#include "src/core/errors.h"
#include "tests/fuzz/fuzz_input.h"
#include "src/io/candidates_json.h"

namespace colonray::fuzz {

int candidates(const std::uint8_t* data, std::size_t size) {
  static InputFile file("candidates.json");
  try {
    read_candidates_json(file.write(data, size));
  } catch (const Error&) {
  }
  return 0;
}

}  // namespace colonray::fuzz
