// The JSON file format of lesion candidates (features/candidates.h), docs/lesions.md.
#pragma once

#include <filesystem>
#include <vector>

#include <nlohmann/json.hpp>

#include "features/candidates.h"

namespace colonray {

// {"candidates": [{"kind", "cluster", "center": [x, y, z], "size_voxels", "size_mm3", "peak_hu",
// "score", "features": {...}}, ...]}; unknown heights are null. See docs/lesions.md.
nlohmann::json candidates_to_json(const std::vector<Candidate>& candidates);
// The inverse; "features" and "cluster" are optional. Throws InvalidInput naming the key
// path ("candidates[3].center") for a missing key, a wrong type, an unknown kind, a
// non-finite number, a negative size or a score outside [0, 1].
std::vector<Candidate> candidates_from_json(const nlohmann::json& json);

// File forms (written atomically; IoError if a file cannot be read or written,
// InvalidInput, naming the file, if it is not JSON or its content is malformed).
void write_candidates_json(const std::vector<Candidate>& candidates, const std::filesystem::path& path);
std::vector<Candidate> read_candidates_json(const std::filesystem::path& path);

}  // namespace colonray
