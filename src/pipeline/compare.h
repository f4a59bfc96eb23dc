// `colonray compare`: one scene through both ray paths, the implicit caster as the
// reference, and sweeps of one scene key (DESIGN.md, "What compare reports";
// docs/compare.md documents every number and file).
//
// A compare renders the scene's camera with the same shading on the mesh path and on
// the implicit path (at the scene's [implicit] settings) and measures the mesh path
// against it: hit mismatch, depth error (mm and voxels), normal angle error, image
// RMSE / PSNR / SSIM (render/image_metrics.h), and the cost of every stage each path
// pulled through the pipeline. Sweeps (grids of scene keys against converged
// references) are experiments: experiment.h. All renders of one CompareSession share
// one StageCache, so a sweep rebuilds only the stages whose parameters its keys reach.
#pragma once

#include <cstdint>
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
#include "src/core/cancel.h"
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
  double render_cpu_seconds = 0.0;  // process CPU time of trace + shade (all threads)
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

class CompareSession {
 public:
  // `load` returns the scene with extra `--set` overrides applied after the user's (it
  // throws SceneError for an unknown key or a bad value). `timings` receives every
  // stage and render of the session. Phantoms are cached on disk in `phantom_cache_dir`
  // (Pipeline's constructor; empty: not at all).
  using SceneLoader = std::function<Scene(const std::vector<std::string>& extra_sets)>;
  CompareSession(SceneLoader load, Timings& timings, std::filesystem::path phantom_cache_dir = {});

  CompareResult compare();
  // Throws SceneError for the first value that does not make a valid scene.
  void validate(const SweepSpec& spec) const;
  // The stage cache all renders of the session share (what was computed, what reused).
  const StageCache& cache() const { return cache_; }
  // The same cache for other pipelines of the session's owner (the Python Session
  // renders through it, so a compare reuses its volume, mesh and BVH).
  StageCache& cache() { return cache_; }
  // Every render of the session polls `flag` (Pipeline::set_cancel_flag); null: none.
  void set_cancel_flag(const CancelFlag* flag) { cancel_ = flag; }

  // The scene with `extra_sets` applied after the user's.
  Scene load(const std::vector<std::string>& extra_sets) const { return load_(extra_sets); }
  // One render of `scene` on `path` through the shared cache, with the depth, normal,
  // position, ao, shadow and probe_depth AOVs, its stage costs and timings. With
  // `pixel_mask` only its non-zero pixels are rendered (Pipeline::set_pixel_mask).
  PathRun run(const Scene& scene, RenderPath path, const std::vector<std::uint8_t>* pixel_mask = nullptr);
  // The geometric mean of the spacing of the scene's volume (through the cache).
  double voxel_mm(const Scene& scene);

 private:
  SceneLoader load_;
  Timings& timings_;
  std::filesystem::path phantom_cache_dir_;
  StageCache cache_;
  const CancelFlag* cancel_ = nullptr;
  // Stage key -> the stages (key, cost) it was built from, for renders that reuse it.
  std::map<std::string, std::vector<std::pair<std::string, StageCost>>> inputs_;
};

struct ExperimentResult;  // experiment.h

// Writes DIR/metrics.json (always; with an experiment its "sweep" object) and, with an
// experiment, DIR/sweep.csv and DIR/sweep.png, then DIR/mesh.png, implicit.png,
// difference.png and the self-contained DIR/report.html; every file through AtomicOutput.
void write_compare_report(const std::filesystem::path& dir, const CompareResult& result,
                          const ExperimentResult* experiment);

// The JSON of metrics.json (with the experiment's "sweep" object when given) and the
// stdout table of the plain compare.
std::string compare_metrics_json(const CompareResult& result, const ExperimentResult* experiment = nullptr);
std::string compare_table(const CompareResult& result);

}  // namespace colonray
