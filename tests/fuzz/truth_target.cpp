// Fuzz target for ground-truth (evaluate) JSON files.
#include "features/evaluation.h"
#include "src/core/errors.h"
#include "tests/fuzz/fuzz_input.h"
#include "src/io/evaluation_json.h"

namespace colonray::fuzz {

int truth(const std::uint8_t* data, std::size_t size) {
  static InputFile file("truth.json");
  try {
    read_evaluation_truth_json(file.write(data, size));
  } catch (const Error&) {
  }
  return 0;
}

}  // namespace colonray::fuzz
