// The key figures of a finished task, read from its outputs for results.csv: per command a
// fixed set of named numbers. Names ending in "_s" are run times (they differ between runs;
// every other figure is deterministic for a given task).
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace colonray::study {

// The figure names of a command, in column order (render, compare, candidates, ...).
const std::vector<std::string>& figure_names(const std::string& run);

// Reads the figures of a `run` task from its folder `out` (missing outputs give no figure).
// Throws IoError or InvalidInput if an output is malformed.
nlohmann::json read_figures(const std::string& run, const std::filesystem::path& out);

}  // namespace colonray::study
