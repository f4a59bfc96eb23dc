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
#include "src/core/parallel.h"
#include "src/io/image_io.h"
#include "src/io/plot.h"
#include "src/pipeline/pipeline.h"

namespace colonray {

namespace fs = std::filesystem;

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

CompareSession::CompareSession(SceneLoader load, Timings& timings, std::filesystem::path phantom_cache_dir)
    : load_(std::move(load)), timings_(timings), phantom_cache_dir_(std::move(phantom_cache_dir)) {}

PathRun CompareSession::run(const Scene& base, RenderPath path, const std::vector<std::uint8_t>* pixel_mask) {
  Scene scene = base;
  for (const char* aov : {"depth", "normal", "position", "ao", "shadow", "probe_depth"}) {
    if (std::find(scene.output.aovs.begin(), scene.output.aovs.end(), aov) == scene.output.aovs.end()) {
      scene.output.aovs.emplace_back(aov);
    }
  }
  PathRun out;
  out.path = path;
  out.label = label_for(scene, path);
  Timings local;
  const std::size_t first_run = cache_.runs().size();
  Pipeline pipeline(std::move(scene), cache_, local, phantom_cache_dir_);
  pipeline.set_cancel_flag(cancel_);
  pipeline.set_pixel_mask(pixel_mask);
  // The scene's render.threads (0: all) bounds this render and the stages it builds, so
  // a sweep over it measures each count.
  ThreadLimit threads(pipeline.scene().render.threads);
  const double cpu0 = process_cpu_seconds();
  out.film = threads.run([&] { return pipeline.render(path, &out.stats); });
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
  Pipeline pipeline(scene, cache_, quiet, phantom_cache_dir_);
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

}  // namespace colonray
