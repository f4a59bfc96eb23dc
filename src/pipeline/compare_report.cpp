// The outputs of colonray compare: metrics.json, the table, the report folder with its
// HTML page, and the formatting experiment.cpp shares (report_format.h).
#include "src/pipeline/compare.h"
#include "src/pipeline/experiment.h"
#include "src/pipeline/report_format.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <set>
#include <sstream>

#include <nlohmann/json.hpp>

#include "src/core/colormap.h"
#include "src/core/atomic_file.h"
#include "src/core/errors.h"
#include "src/io/image_io.h"
#include "src/io/plot.h"
#include "src/pipeline/pipeline.h"

namespace colonray {

namespace fs = std::filesystem;

// Formatting shared with experiment.cpp (report_format.h) and the compare report's own.
namespace report {

// "marching cubes" -> "marching_cubes", "min/max bricks" -> "min_max_bricks".
std::string snake(std::string_view stage) {
  std::string out;
  for (char c : stage) {
    const bool word = std::isalnum(static_cast<unsigned char>(c));
    if (word) {
      out += c;
    } else if (!out.empty() && out.back() != '_') {
      out += '_';
    }
  }
  while (!out.empty() && out.back() == '_') out.pop_back();
  return out;
}

// The stages each path reports even when it skipped them (decimate at 1), so the
// columns of sweep.csv and the keys of metrics.json are fixed.
const std::vector<std::string_view>& standard_stages(RenderPath path) {
  static const std::vector<std::string_view> mesh = {stage::kVolume, stage::kMarchingCubes, stage::kMeshBuild,
                                                     stage::kDecimate, stage::kBvh};
  static const std::vector<std::string_view> implicit = {stage::kVolume, stage::kBricks};
  return path == RenderPath::kMesh ? mesh : implicit;
}
// Every stage column of sweep.csv, in order.
const std::vector<std::string_view>& all_standard_stages() {
  static const std::vector<std::string_view> all = {stage::kVolume,   stage::kMarchingCubes, stage::kMeshBuild,
                                                    stage::kDecimate, stage::kBvh,           stage::kBricks};
  return all;
}

std::string label_for(const Scene& scene, RenderPath path) {
  if (path == RenderPath::kImplicit) return concat("implicit ", root_mode_name(scene.implicit.mode));
  return "mesh";
}

double voxel_mm_of(const VolumeGeometry& g) { return std::cbrt(g.spacing.x * g.spacing.y * g.spacing.z); }

std::string join(const std::vector<std::string>& parts, std::string_view sep) {
  std::string out;
  for (std::size_t i = 0; i < parts.size(); ++i) {
    if (i) out += sep;
    out += parts[i];
  }
  return out;
}

// A finite number, or null (JSON has no infinity: PSNR of identical images).
nlohmann::json finite_or_null(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); }

nlohmann::json stats_json(const ErrorStats& s) {
  return {{"rms", s.rms}, {"p99", s.p99}, {"max", s.max}, {"mean", s.mean}, {"count", s.count}};
}

nlohmann::json path_json(const PathRun& run) {
  nlohmann::json stages = nlohmann::json::object();
  for (std::string_view s : standard_stages(run.path)) {
    stages[snake(s)] = {{"seconds", run.stage_seconds(s)}, {"reused", false}};
  }
  for (const StageCost& c : run.stages) stages[snake(c.stage)] = {{"seconds", c.seconds}, {"reused", c.reused}};
  return {{"label", run.label},
          {"rays", run.stats.rays},
          {"hits", run.stats.hits},
          {"render_s", run.render_seconds},
          {"trace_s", run.trace_seconds},
          {"shade_s", run.shade_seconds},
          {"build_s", run.build_seconds()},
          {"total_s", run.total_seconds()},
          {"rays_per_s", run.rays_per_second()},
          {"stages", stages}};
}

std::string html_escape(std::string_view text) {
  std::string out;
  for (char c : text) {
    switch (c) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      default: out += c;
    }
  }
  return out;
}

std::string base64(const std::string& bytes) {
  static constexpr char kAlphabet[] = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  out.reserve((bytes.size() + 2) / 3 * 4);
  std::size_t i = 0;
  for (; i + 2 < bytes.size(); i += 3) {
    const auto b0 = static_cast<unsigned char>(bytes[i]), b1 = static_cast<unsigned char>(bytes[i + 1]),
               b2 = static_cast<unsigned char>(bytes[i + 2]);
    out += kAlphabet[b0 >> 2];
    out += kAlphabet[((b0 & 3) << 4) | (b1 >> 4)];
    out += kAlphabet[((b1 & 15) << 2) | (b2 >> 6)];
    out += kAlphabet[b2 & 63];
  }
  if (i < bytes.size()) {
    const auto b0 = static_cast<unsigned char>(bytes[i]);
    const auto b1 = i + 1 < bytes.size() ? static_cast<unsigned char>(bytes[i + 1]) : 0;
    out += kAlphabet[b0 >> 2];
    out += kAlphabet[((b0 & 3) << 4) | (b1 >> 4)];
    out += i + 1 < bytes.size() ? kAlphabet[(b1 & 15) << 2] : '=';
    out += '=';
  }
  return out;
}

std::string read_bytes(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw IoError(concat(path.string(), ": cannot read back the image for the report"));
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

std::string png_data_uri(const fs::path& path) { return "data:image/png;base64," + base64(read_bytes(path)); }

// The heat-map colours (sRGB stops of matplotlib's "inferno", 5 samples), shared by the
// image and the HTML legend.
const std::vector<ColorStop>& heat_stops() {
  static const std::vector<ColorStop> stops = {{0.0, {0.0f, 0.0f, 0.016f}},
                                               {0.25, {0.341f, 0.063f, 0.431f}},
                                               {0.5, {0.733f, 0.216f, 0.329f}},
                                               {0.75, {0.976f, 0.557f, 0.035f}},
                                               {1.0, {0.988f, 1.0f, 0.643f}}};
  return stops;
}
constexpr glm::vec3 kOnlyOneHits{1.0f, 0.0f, 1.0f};  // magenta
constexpr glm::vec3 kNeitherHits{0.03f, 0.03f, 0.03f};

// A CSV field (RFC 4180): quoted when it holds a comma, a quote or a line break.
std::string csv_field(const std::string& text) {
  if (text.find_first_of(",\"\n") == std::string::npos) return text;
  std::string out = "\"";
  for (char c : text) {
    if (c == '"') out += '"';
    out += c;
  }
  return out + "\"";
}

std::string css_rgb(const glm::vec3& srgb) {
  return concat("rgb(", std::lround(255.0f * srgb.x), ",", std::lround(255.0f * srgb.y), ",",
                std::lround(255.0f * srgb.z), ")");
}

std::string fixed(double v, int digits) {
  if (!std::isfinite(v)) return v > 0 ? "inf" : (v < 0 ? "-inf" : "nan");
  std::ostringstream s;
  s << std::fixed << std::setprecision(digits) << v;
  return s.str();
}
std::string general(double v) {
  if (!std::isfinite(v)) return v > 0 ? "inf" : (v < 0 ? "-inf" : "nan");
  std::ostringstream s;
  s << std::setprecision(6) << v;
  return s.str();
}

// Metric rows shared by the stdout table and the HTML table: name, value.
std::vector<std::pair<std::string, std::string>> metric_rows(const CompareMetrics& m, const std::string& a,
                                                             const std::string& b) {
  const GeometryErrorMetrics& g = m.geometry;
  auto triple = [](const ErrorStats& s, int d) {
    return concat("rms ", fixed(s.rms, d), "  p99 ", fixed(s.p99, d), "  max ", fixed(s.max, d));
  };
  return {
      {"hit mismatch", concat(fixed(100.0 * g.mismatch_fraction, 3), " % (only ", a, " ", g.only_a, ", only ", b, " ",
                              g.only_b, ", both ", g.both_hit, " of ", g.pixels, ")")},
      {"depth error, mm", triple(g.depth_mm, 4)},
      {"depth error, voxels", concat(triple(g.depth_vox, 4), "  (voxel ", fixed(m.voxel_mm, 3), " mm)")},
      {"normal error, degrees", triple(g.normal_deg, 3)},
      {"image", concat("RMSE ", fixed(m.image.rmse, 5), "  PSNR ", fixed(m.image.psnr_db, 2), " dB  SSIM ",
                       fixed(m.image.ssim, 5))},
  };
}

// Stage rows: stage, mesh seconds, implicit seconds ("-" when the path has no such stage).
std::vector<std::vector<std::string>> stage_rows(const PathRun& mesh, const PathRun& implicit) {
  std::vector<std::string> names;
  auto add = [&](std::string_view s) {
    if (std::find(names.begin(), names.end(), s) == names.end()) names.emplace_back(s);
  };
  for (std::string_view s : all_standard_stages()) add(s);
  for (const StageCost& c : mesh.stages) add(c.stage);
  for (const StageCost& c : implicit.stages) add(c.stage);
  auto cell = [](const PathRun& r, const std::string& s) -> std::string {
    const auto& std_stages = standard_stages(r.path);
    const bool standard = std::find(std_stages.begin(), std_stages.end(), s) != std_stages.end();
    for (const StageCost& c : r.stages) {
      if (c.stage == s) return concat(fixed(c.seconds, 3), c.reused ? " (cached)" : "");
    }
    return standard ? fixed(0.0, 3) : std::string("-");
  };
  std::vector<std::vector<std::string>> rows;
  for (const std::string& s : names) rows.push_back({s, cell(mesh, s), cell(implicit, s)});
  rows.push_back({"trace", fixed(mesh.trace_seconds, 3), fixed(implicit.trace_seconds, 3)});
  rows.push_back({"shade", fixed(mesh.shade_seconds, 3), fixed(implicit.shade_seconds, 3)});
  rows.push_back({"total", fixed(mesh.total_seconds(), 3), fixed(implicit.total_seconds(), 3)});
  rows.push_back({"primary rays / s", general(mesh.rays_per_second()), general(implicit.rays_per_second())});
  return rows;
}

void write_text(const fs::path& path, const std::string& text) {
  AtomicOutput out(path);
  {
    std::ofstream file(out.temp_path(), std::ios::binary);
    file << text;
    file.close();
    if (!file) throw IoError(concat(path.string(), ": write failed"));
  }
  out.commit();
}

// Per-pixel |depth difference| through the heat map; magenta where exactly one path
// hits, near-black where neither does. Returns the top of the colour scale (mm).
double write_heat_map(const fs::path& path, const CompareResult& r) {
  const Film& a = r.mesh.film;
  const Film& b = r.implicit.film;
  const std::vector<float> diff = depth_difference(a, b);
  const double hi = std::max(r.metrics.geometry.depth_mm.p99, 1e-3);
  const Colormap map("depth difference", heat_stops(), 0.0, hi);
  const std::vector<float>& da = a.channel(a.find_channel("depth")).data;
  const std::vector<float>& db = b.channel(b.find_channel("depth")).data;
  std::vector<glm::vec3> rgb(diff.size());
  for (std::size_t i = 0; i < diff.size(); ++i) {
    const bool ha = std::isfinite(da[i]), hb = std::isfinite(db[i]);
    if (!ha && !hb) {
      rgb[i] = glm::vec3(srgb_to_linear(kNeitherHits.x));
    } else if (ha != hb) {
      rgb[i] = kOnlyOneHits;
    } else {
      rgb[i] = map.linear_rgb(diff[i]);
    }
  }
  write_color_image(path, a.width(), a.height(), rgb);
  return hi;
}

}  // namespace report

using namespace report;

// ---- outputs -------------------------------------------------------------------------

std::string compare_metrics_json(const CompareResult& r, const ExperimentResult* experiment) {
  const GeometryErrorMetrics& g = r.metrics.geometry;
  const double speedup_render =
      r.mesh.render_seconds > 0.0 ? r.implicit.render_seconds / r.mesh.render_seconds : 0.0;
  const double speedup_total = r.mesh.total_seconds() > 0.0 ? r.implicit.total_seconds() / r.mesh.total_seconds() : 0.0;
  nlohmann::json j = {
      {"scene", r.scene_name},
      {"width", r.mesh.film.width()},
      {"height", r.mesh.film.height()},
      {"pixels", g.pixels},
      {"voxel_mm", r.metrics.voxel_mm},
      {"candidate", r.mesh.label},
      {"reference", r.implicit.label},
      {"hits", {{"both", g.both_hit}, {"only_mesh", g.only_a}, {"only_implicit", g.only_b},
                {"mismatch_fraction", g.mismatch_fraction}}},
      {"depth_error_mm", stats_json(g.depth_mm)},
      {"depth_error_vox", stats_json(g.depth_vox)},
      {"normal_error_deg", stats_json(g.normal_deg)},
      {"image", {{"rmse", r.metrics.image.rmse}, {"psnr_db", finite_or_null(r.metrics.image.psnr_db)},
                 {"ssim", r.metrics.image.ssim}}},
      {"paths", {{"mesh", path_json(r.mesh)}, {"implicit", path_json(r.implicit)}}},
      {"speedup", {{"render", speedup_render}, {"total", speedup_total}}},
  };
  if (experiment) j["sweep"] = experiment_json(*experiment);
  return j.dump(2) + "\n";
}

std::string compare_table(const CompareResult& r) {
  std::ostringstream out;
  out << "compare " << r.scene_name << ": " << r.mesh.film.width() << " x " << r.mesh.film.height() << ", "
      << r.mesh.label << " against " << r.implicit.label << '\n';
  for (const auto& [name, value] : metric_rows(r.metrics, "mesh", "implicit")) {
    out << "  " << std::left << std::setw(24) << name << value << '\n';
  }
  out << "  " << std::left << std::setw(24) << "stage, s" << std::setw(18) << r.mesh.label << r.implicit.label << '\n';
  for (const auto& row : stage_rows(r.mesh, r.implicit)) {
    out << "    " << std::left << std::setw(22) << row[0] << std::setw(18) << row[1] << row[2] << '\n';
  }
  if (r.mesh.render_seconds > 0.0) {
    out << "  mesh path speed-up (trace + shade): " << fixed(r.implicit.render_seconds / r.mesh.render_seconds, 2)
        << "x\n";
  }
  return out.str();
}

void write_compare_report(const fs::path& dir, const CompareResult& r, const ExperimentResult* sweep) {
  write_text(dir / "metrics.json", compare_metrics_json(r, sweep));
  if (sweep) {
    write_text(dir / "sweep.csv", experiment_csv(*sweep));
    write_experiment_plot(dir / "sweep.png", *sweep);
  }
  write_color_image(dir / "mesh.png", r.mesh.film.color_view());
  write_color_image(dir / "implicit.png", r.implicit.film.color_view());
  const double heat_hi = write_heat_map(dir / "difference.png", r);

  std::ostringstream h;
  h << "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\n<title>colonray compare: "
    << html_escape(r.scene_name) << "</title>\n<style>\n"
    << "body{font-family:sans-serif;margin:1.5em;color:#222}figure{display:inline-block;margin:0 1em 1em 0}"
    << "img{image-rendering:pixelated;max-width:46vw;border:1px solid #888}figcaption{text-align:center}"
    << "table{border-collapse:collapse;margin:0.5em 0}td,th{border:1px solid #bbb;padding:2px 8px;text-align:left}"
    << ".legend{width:320px;height:16px;border:1px solid #888}.ticks{width:320px;display:flex;"
    << "justify-content:space-between;font-size:0.85em}.swatch{display:inline-block;width:14px;height:14px;"
    << "border:1px solid #888;vertical-align:middle;margin:0 4px 0 12px}\n</style></head><body>\n";
  h << "<h1>colonray compare</h1>\n<p>Scene <code>" << html_escape(r.scene_name) << "</code>, "
    << r.mesh.film.width() << " &times; " << r.mesh.film.height() << " pixels; candidate <b>"
    << html_escape(r.mesh.label) << "</b>, reference <b>" << html_escape(r.implicit.label) << "</b>.</p>\n";
  h << "<figure><img alt=\"mesh path\" src=\"" << png_data_uri(dir / "mesh.png")
    << "\"><figcaption>mesh path</figcaption></figure>\n";
  h << "<figure><img alt=\"implicit path\" src=\"" << png_data_uri(dir / "implicit.png") << "\"><figcaption>"
    << html_escape(r.implicit.label) << "</figcaption></figure>\n";
  h << "<h2>Depth difference</h2>\n<figure><img alt=\"depth difference\" src=\"" << png_data_uri(dir / "difference.png")
    << "\"><figcaption>|depth<sub>mesh</sub> &minus; depth<sub>implicit</sub>|</figcaption></figure>\n";
  h << "<div class=\"legend\" style=\"background:linear-gradient(to right";
  for (const ColorStop& s : heat_stops()) h << "," << css_rgb(s.srgb) << " " << fixed(100.0 * s.position, 0) << "%";
  h << ")\"></div>\n<div class=\"ticks\"><span>0 mm</span><span>" << fixed(heat_hi / 2.0, 4) << "</span><span>&ge; "
    << fixed(heat_hi, 4) << " mm (p99)</span></div>\n<p><span class=\"swatch\" style=\"background:"
    << css_rgb(kOnlyOneHits) << "\"></span>only one path hits<span class=\"swatch\" style=\"background:"
    << css_rgb(kNeitherHits) << "\"></span>neither hits</p>\n";
  h << "<h2>Metrics</h2>\n<table>\n";
  for (const auto& [name, value] : metric_rows(r.metrics, "mesh", "implicit")) {
    h << "<tr><th>" << html_escape(name) << "</th><td>" << html_escape(value) << "</td></tr>\n";
  }
  h << "</table>\n<h2>Stage times, s</h2>\n<table>\n<tr><th>stage</th><th>" << html_escape(r.mesh.label)
    << "</th><th>" << html_escape(r.implicit.label) << "</th></tr>\n";
  for (const auto& row : stage_rows(r.mesh, r.implicit)) {
    h << "<tr><td>" << html_escape(row[0]) << "</td><td>" << html_escape(row[1]) << "</td><td>"
      << html_escape(row[2]) << "</td></tr>\n";
  }
  h << "</table>\n";
  if (sweep) {
    std::vector<std::string> keys;
    for (const SweepSpec& s : sweep->sweeps) keys.push_back(concat("<code>", html_escape(s.key), "</code>"));
    h << "<h2>Experiment: " << join(keys, " &times; ") << "</h2>\n<p>Error of the " << html_escape(sweep->channel)
      << " channel against the converged " << to_string(sweep->reference_path)
      << " reference (docs/experiments.md); Pareto rows marked *.</p>\n<img alt=\"sweep plot\" src=\""
      << png_data_uri(dir / "sweep.png") << "\">\n<pre>" << html_escape(experiment_table(*sweep)) << "</pre>\n";
  }
  h << "<p>Metric definitions: docs/compare.md and docs/experiments.md of colonray.</p>\n</body></html>\n";
  write_text(dir / "report.html", h.str());
}

}  // namespace colonray
