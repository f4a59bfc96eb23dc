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

#include "render/colormap.h"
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

// ---- PathRun, measure, parse_sweep ---------------------------------------------------

double PathRun::stage_seconds(std::string_view stage) const {
  double s = 0.0;
  for (const StageCost& c : stages) {
    if (c.stage == stage) s += c.seconds;
  }
  return s;
}

double PathRun::build_seconds() const {
  double s = 0.0;
  for (const StageCost& c : stages) s += c.seconds;
  return s;
}

double PathRun::rays_per_second() const {
  return render_seconds > 0.0 ? static_cast<double>(stats.rays) / render_seconds : 0.0;
}

CompareMetrics measure(const PathRun& candidate, const PathRun& reference, double voxel_mm) {
  CompareMetrics m;
  m.voxel_mm = voxel_mm;
  m.geometry = compare_geometry(candidate.film, reference.film, voxel_mm);
  m.image = compare_images(candidate.film, reference.film);
  return m;
}

SweepSpec parse_sweep(const std::string& argument) {
  const std::string where = concat("--sweep ", argument);
  const std::size_t eq = argument.find('=');
  if (eq == std::string::npos || eq == 0) {
    throw InvalidInput(concat(where, ": expected KEY=V1,V2,... (a scene key such as surface.step=1,2,4)"));
  }
  SweepSpec spec;
  spec.key = argument.substr(0, eq);
  const std::size_t dot = spec.key.find('.');
  if (dot == std::string::npos || dot == 0 || dot + 1 == spec.key.size() ||
      spec.key.find_first_of(" \t,") != std::string::npos) {
    throw InvalidInput(concat(where, ": the key '", spec.key, "' is not a scene key of the form section.key"));
  }
  // Values are split on commas outside brackets and quotes, so TOML arrays and strings
  // sweep too (camera.position=[0,0,0],[1,0,0]).
  const std::string list = argument.substr(eq + 1);
  std::vector<std::string> parts(1);
  int depth = 0;
  char quote = 0;
  for (char c : list) {
    if (quote) {
      if (c == quote) quote = 0;
    } else if (c == '"' || c == '\'') {
      quote = c;
    } else if (c == '[') {
      ++depth;
    } else if (c == ']') {
      --depth;
    } else if (c == ',' && depth == 0) {
      parts.emplace_back();
      continue;
    }
    parts.back() += c;
  }
  if (depth != 0 || quote) throw InvalidInput(concat(where, ": unbalanced brackets or quotes in the values"));
  for (std::string& value : parts) {
    const auto first = value.find_first_not_of(" \t");
    value = first == std::string::npos ? std::string() : value.substr(first, value.find_last_not_of(" \t") - first + 1);
    if (value.empty()) {
      throw InvalidInput(concat(where, ": value ", spec.values.size() + 1, " is empty; expected KEY=V1,V2,..."));
    }
    spec.values.push_back(value);
  }
  return spec;
}

// ---- CompareSession ------------------------------------------------------------------

CompareSession::CompareSession(SceneLoader load, Timings& timings) : load_(std::move(load)), timings_(timings) {}

PathRun CompareSession::run(const Scene& base, RenderPath path) {
  Scene scene = base;
  for (const char* aov : {"depth", "normal", "position", "ao", "shadow"}) {
    if (std::find(scene.output.aovs.begin(), scene.output.aovs.end(), aov) == scene.output.aovs.end()) {
      scene.output.aovs.emplace_back(aov);
    }
  }
  PathRun out;
  out.path = path;
  out.label = label_for(scene, path);
  Timings local;
  const std::size_t first_run = cache_.runs().size();
  Pipeline pipeline(std::move(scene), cache_, local);
  pipeline.set_cancel_flag(cancel_);
  const double cpu0 = process_cpu_seconds();
  out.film = pipeline.render(path, &out.stats);
  out.render_cpu_seconds = process_cpu_seconds() - cpu0;

  const std::vector<StageCache::Run> runs = cache_.runs();
  std::map<std::string, double> computed;  // key -> exclusive seconds when it was computed
  for (const StageCache::Run& r : runs) {
    if (!r.reused) computed[r.key] = r.seconds;
  }
  // A stage found in the cache hides the stages it was built from (its compute did not
  // run), so each computed stage remembers what this render had pulled before it: its
  // inputs (children finish, and are recorded, before their parent).
  std::set<std::string> seen;
  std::vector<std::pair<std::string, StageCost>> pulled;
  for (std::size_t i = first_run; i < runs.size(); ++i) {
    const StageCache::Run& r = runs[i];
    if (!seen.insert(r.key).second) continue;  // asked for twice in one render
    if (r.reused) {
      for (const auto& [key, cost] : inputs_[r.key]) {
        if (seen.insert(key).second) pulled.push_back({key, StageCost{cost.stage, cost.seconds, true}});
      }
    } else {
      inputs_[r.key] = pulled;
    }
    pulled.push_back({r.key, StageCost{r.stage, r.reused ? computed[r.key] : r.seconds, r.reused}});
  }
  for (const auto& entry : pulled) out.stages.push_back(entry.second);
  for (const Timings::Entry& e : local.entries()) {
    if (e.stage == stage::kRender) out.render_seconds = e.seconds;
    timings_.add(e.stage, e.seconds, e.note);
  }
  const double cpu = out.stats.trace_seconds + out.stats.shade_seconds;
  out.trace_seconds = cpu > 0.0 ? out.render_seconds * out.stats.trace_seconds / cpu : 0.0;
  out.shade_seconds = out.render_seconds - out.trace_seconds;
  return out;
}

double CompareSession::voxel_mm(const Scene& scene) {
  Timings quiet;
  Pipeline pipeline(scene, cache_, quiet);
  return voxel_mm_of(pipeline.volume()->geometry());
}

CompareResult CompareSession::compare() {
  const Scene scene = load_({});
  CompareResult result;
  result.scene_name = scene.name;
  result.mesh = run(scene, RenderPath::kMesh);
  result.implicit = run(scene, RenderPath::kImplicit);
  result.metrics = measure(result.mesh, result.implicit, voxel_mm(scene));
  return result;
}

void CompareSession::validate(const SweepSpec& spec) const {
  for (const std::string& value : spec.values) {
    (void)load_({concat(spec.key, "=", value)});
  }
}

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
  write_color_image(dir / "mesh.png", r.mesh.film);
  write_color_image(dir / "implicit.png", r.implicit.film);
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
