// Reading one JSON document from a file, with colonray's errors: shared by the readers
// of the candidates, centerline and evaluation-truth files.
#pragma once

#include <filesystem>
#include <fstream>
#include <string_view>

#include <nlohmann/json.hpp>

#include "src/core/errors.h"

namespace colonray {

// The JSON document of `path`. Throws IoError "<path>: cannot open the <what> file", or
// InvalidInput "<path>: not valid JSON: ..." for a syntax error or a number out of range
// ("1e999": nlohmann's out_of_range, not parse_error).
inline nlohmann::json read_json_file(const std::filesystem::path& path, std::string_view what) {
  std::ifstream file(path, std::ios::binary);
  if (!file) throw IoError(concat(path.string(), ": cannot open the ", what, " file"));
  try {
    return nlohmann::json::parse(file);
  } catch (const nlohmann::json::exception& e) {
    throw InvalidInput(concat(path.string(), ": not valid JSON: ", e.what()));
  }
}

}  // namespace colonray
