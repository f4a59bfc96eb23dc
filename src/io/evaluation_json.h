// The JSON formats of the evaluation (features/evaluation.h): the truth it reads and the
// result it writes, docs/lesions.md.
#pragma once

#include <filesystem>

#include <nlohmann/json.hpp>

#include "features/evaluation.h"

namespace colonray {

// Reads "lesions" (required: id and kind non-empty strings, center 3 finite numbers,
// contrast optional boolean, default false) and "distractors" (optional, same keys
// without contrast); other keys are ignored. Throws InvalidInput naming the key path
// ("lesions[2].center") for anything missing, mistyped or not finite.
EvaluationTruth evaluation_truth_from_json(const nlohmann::json& json);
// The same from a file: IoError if it cannot be read, InvalidInput naming the file if it
// is not JSON or its content is malformed.
EvaluationTruth read_evaluation_truth_json(const std::filesystem::path& path);

// {"match_radius_mm", "scans", "detectors": [{"kind", "candidates", "true_positives",
// "false_positives", "false_positives_per_scan", "false_positives_by_distractor": {...},
// "sensitivity": {"contrast_flat": {"lesions", "found", "sensitivity", "missed"},
// "all": {...}, "per_kind": {"flat": {...}, ...}}}]}; a sensitivity without lesions is
// null. See docs/lesions.md.
nlohmann::json evaluation_to_json(const EvaluationResult& result);

}  // namespace colonray
