// `colonray compare`: one scene through both ray paths, the implicit caster as the
// reference, and sweeps of one scene key (DESIGN.md, "What compare reports";
// docs/compare.md documents every number and file).
//
// A compare renders the scene's camera with the same shading on the mesh path and on
// the implicit path (at the scene's [implicit] settings) and measures the mesh path
// against it: hit mismatch, depth error (mm and voxels), normal angle error, image
// RMSE / PSNR / SSIM (render/image_metrics.h), and the cost of every stage each path
// pulled through the pipeline. A sweep repeats it for each value of one scene key,
// applied as `--set KEY=VALUE`, against the implicit `exact` render: keys under
// [implicit] vary the implicit candidate (the mesh path does not change), every other
// key varies the mesh candidate. The reference is rendered once and reused when the
// key cannot change it (surface.step, surface.decimate, implicit.*), else once a value.
// All renders of one CompareSession share one StageCache, so a sweep rebuilds only the
// stages whose parameters the key reaches.
#pragma once

#include <filesystem>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "render/film.h"
#include "render/image_metrics.h"
#include "render/integrator.h"
#include "src/core/progress.h"
#include "src/pipeline/stage_cache.h"
#include "src/scene/scene.h"

namespace colonray {

// The cost of one pipeline stage a render needed: its exclusive compute time, also when
// this render found it in the cache (`reused`), so every render reports what it would
// cost on its own.
struct StageCost {
  std::string stage;  // StageCache stage name ("volume", "marching cubes", ...)
  double seconds = 0.0;
  bool reused = false;
};

// One render of one path.
struct PathRun {
  RenderPath path = RenderPath::kMesh;
  std::string label;  // "mesh", "implicit exact", ...
  Film film{1, 1};    // colour plus the depth and normal AOVs
  RenderStats stats;
  double render_seconds = 0.0;  // wall time of trace + shade
  double trace_seconds = 0.0;   // render_seconds split by the CPU-time ratio of
  double shade_seconds = 0.0;   // RenderStats (trace vs shade)
  std::vector<StageCost> stages;

  // Seconds of the named stage (0 if this render did not need it).
  double stage_seconds(std::string_view stage) const;
  double build_seconds() const;  // sum of the stages
  double total_seconds() const { return build_seconds() + render_seconds; }
  double rays_per_second() const;
};

// A candidate render measured against a reference render of the same camera.
struct CompareMetrics {
  double voxel_mm = 1.0;  // geometric mean of the volume spacing
  GeometryErrorMetrics geometry;  // a = candidate, b = reference
  ImageErrorMetrics image;
};
CompareMetrics measure(const PathRun& candidate, const PathRun& reference, double voxel_mm);

// The plain compare: the mesh path against the implicit path at the scene's settings.
struct CompareResult {
  std::string scene_name;
  PathRun mesh;
  PathRun implicit;
  CompareMetrics metrics;
};

// --sweep KEY=V1,V2,...
struct SweepSpec {
  std::string key;
  std::vector<std::string> values;
};
// Throws InvalidInput naming the argument unless it is KEY=V1[,V2...] with a dotted key
// (section.key) and no empty value.
SweepSpec parse_sweep(const std::string& argument);

// One sweep value. Rows keep the numbers of their renders, not the images: the films
// of `candidate` and of a reference that only this row uses are released (1 x 1).
struct SweepRow {
  std::string value;
  PathRun candidate;
  std::shared_ptr<const PathRun> reference;  // shared between rows when reused
  bool reference_reused = false;
  CompareMetrics metrics;
};

struct SweepResult {
  SweepSpec spec;
  RenderPath candidate_path = RenderPath::kMesh;
  std::vector<SweepRow> rows;
};

// Whether a sweep over `key` varies the implicit candidate (true for implicit.*) and
// whether the key can change the exact reference render.
bool sweep_varies_implicit(std::string_view key);
bool sweep_changes_reference(std::string_view key);

class CompareSession {
 public:
  // `load` returns the scene with extra `--set` overrides applied after the user's (it
  // throws SceneError for an unknown key or a bad value). `timings` receives every
  // stage and render of the session.
  using SceneLoader = std::function<Scene(const std::vector<std::string>& extra_sets)>;
  CompareSession(SceneLoader load, Timings& timings);

  CompareResult compare();
  // Loads the scene once per value first, so a bad key or value throws before anything
  // is rendered.
  SweepResult sweep(const SweepSpec& spec);
  // Throws SceneError for the first value that does not make a valid scene.
  void validate(const SweepSpec& spec) const;
  // The stage cache all renders of the session share (what was computed, what reused).
  const StageCache& cache() const { return cache_; }

 private:
  PathRun run(const Scene& scene, RenderPath path);
  std::shared_ptr<const PathRun> reference(const std::vector<std::string>& extra_sets);

  SceneLoader load_;
  Timings& timings_;
  StageCache cache_;
  std::map<std::string, std::shared_ptr<const PathRun>> references_;
  // Stage key -> the stages (key, cost) it was built from, for renders that reuse it.
  std::map<std::string, std::vector<std::pair<std::string, StageCost>>> inputs_;
};

// Writes DIR/metrics.json (always) and, with a sweep, DIR/sweep.csv and DIR/sweep.png,
// then DIR/mesh.png, implicit.png, difference.png and the self-contained
// DIR/report.html; every file through AtomicOutput.
void write_compare_report(const std::filesystem::path& dir, const CompareResult& result,
                          const SweepResult* sweep);

// The JSON of metrics.json, the CSV of sweep.csv (header + one line a row) and the
// stdout tables.
std::string compare_metrics_json(const CompareResult& result);
std::string sweep_csv(const SweepResult& sweep);
std::string compare_table(const CompareResult& result);
std::string sweep_table(const SweepResult& sweep);

}  // namespace colonray
