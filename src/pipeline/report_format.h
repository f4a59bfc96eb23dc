// Internal to src/pipeline: the formatting compare.cpp and experiment.cpp share, so the
// compare report and the experiment's files name stages and numbers the same way.
#pragma once

#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>

#include "render/image_metrics.h"
#include "src/pipeline/compare.h"

namespace colonray::report {

// "marching cubes" -> "marching_cubes", "min/max bricks" -> "min_max_bricks".
std::string snake(std::string_view stage);
// The stages each path reports even when it skipped them, so columns and keys are fixed.
const std::vector<std::string_view>& standard_stages(RenderPath path);
const std::vector<std::string_view>& all_standard_stages();
// "mesh", "implicit exact", ...
std::string label_for(const Scene& scene, RenderPath path);
// The edge of a cube of one voxel's volume, mm (the unit of the errors "in voxels").
double voxel_mm_of(const VolumeGeometry& g);
std::string join(const std::vector<std::string>& parts, std::string_view sep);
// A finite number, or null (JSON has no infinity).
nlohmann::json finite_or_null(double v);
nlohmann::json stats_json(const ErrorStats& s);
// label, rays, hits, render_s, trace_s, shade_s, build_s, total_s, rays_per_s, stages.
nlohmann::json path_json(const PathRun& run);
std::string html_escape(std::string_view text);
std::string png_data_uri(const std::filesystem::path& path);
// A CSV field (RFC 4180): quoted when it holds a comma, a quote or a line break.
std::string csv_field(const std::string& text);
// Fixed-point and 6-significant-digit text; "inf", "-inf", "nan" for non-finite values.
std::string fixed(double v, int digits);
std::string general(double v);
// The whole file through AtomicOutput; throws IoError.
void write_text(const std::filesystem::path& path, const std::string& text);

}  // namespace colonray::report
