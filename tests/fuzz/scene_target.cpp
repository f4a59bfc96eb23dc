// Fuzz target for scene files (TOML), with every key check of the scene reader.
#include <string_view>

#include "src/core/errors.h"
#include "src/scene/scene.h"
#include "tests/fuzz/fuzz_input.h"

namespace colonray::fuzz {

int scene(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  try {
    // A folder that does not exist: a scene naming other files cannot reach the disk.
    parse_scene(text, "fuzz.toml", "/nonexistent-colonray-fuzz");
  } catch (const Error&) {
    // SceneError (an InvalidInput) names the key and line: the expected answer.
  }
  return 0;
}

}  // namespace colonray::fuzz
