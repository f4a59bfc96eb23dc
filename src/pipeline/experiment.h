// Experiments: every technique's error against its run time, measured against that
// technique converged (DESIGN.md, "What compare reports"; docs/experiments.md documents
// every number and file).
//
// An experiment is a grid of `--sweep` keys (their Cartesian product, the first key
// outermost). Every row renders the candidate (the mesh path, or the implicit path for
// implicit.* keys or a swept render.path) and measures each channel it produces
// against a converged reference of the same scene:
//   - the reference path is `reference` (implicit by default, the design's truth, or
//     mesh), the implicit caster in `exact` mode, the mesh at surface.step 1 and no
//     decimation;
//   - ambient occlusion converges progressively: every hit pixel has `ao_streams`
//     independent Sobol' streams, each with its own Cranley–Patterson rotation
//     (render.seed 2^62 + 1 + stream, never a row's seed), so their estimates are
//     independent and unbiased and the per-pixel standard error of their mean is their
//     spread over √streams. Each stream starts with `ao_pass_samples` samples; then the
//     streams of only the pixels that need it most (a Neyman allocation on the squared
//     standard error smoothed over 5 × 5 pixels) are extended with the next samples of
//     the same sequence (randomised QMC keeps its N^-0.75 on a visibility edge along one
//     stream, where new independent passes would average as N^-0.5) until the RMS over
//     the hit pixels of the per-pixel standard error (the noise it adds to a measured
//     RMSE) is at most `ao_standard_error` or every pixel has `ao_max_samples`; its p99
//     and max are reported;
//   - behind-the-wall probes (threshold projection, wall thickness, transparency) march
//     at `fine_step_mm` (transparency.step_vox scenes at `fine_step_vox`);
//   - hard shadows, depth and normals are deterministic and take the reference path's
//     converged render as they are.
// The keys that only sample a technique (ao.samples, ao.sequence, ao.mode, render.seed,
// the probe steps, implicit.*, surface.step and surface.decimate, render.path) do not
// reach the reference, so rows that differ only in them share one. References are
// cached on disk under `cache_dir`, keyed by everything that defines them (the scene
// identity, the overrides, the path, the convergence settings, a format version).
#pragma once

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <limits>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <glm/glm.hpp>
#include <nlohmann/json.hpp>

#include "src/pipeline/compare.h"

namespace colonray {

struct ConvergenceOptions {
  double ao_standard_error = 0.004;  // bound on the RMS per-pixel standard error of the AO factor
  int ao_pass_samples = 256;         // Sobol' samples of a stream's first pass
  int ao_streams = 2;                // independent streams a pixel: a standard error needs two
  // Stream j is rendered with render.seed = ao_seed_base + 1 + j, far from the seeds rows
  // use (the scene's, 1 by default, and the next --seeds − 1): a row with a stream's seed
  // would share its Cranley–Patterson rotation, so its samples would be the reference's
  // own and its error would read low.
  std::uint64_t ao_seed_base = std::uint64_t{1} << 62;
  int ao_max_samples = 16384;        // per pixel: the cap when the bound is not met
  double fine_step_mm = 0.02;        // behind-the-wall probes
  double fine_step_vox = 0.02;
};

// The error of one channel, candidate − reference, over the pixels both renders hit
// (all pixels for the image).
struct ChannelError {
  std::size_t count = 0;
  // ao against a converged reference: √max(rmse_raw² − reference_variance, 0), the
  // candidate's error against the exact factor with the reference's own noise removed.
  double rmse = 0.0;
  double rmse_raw = std::numeric_limits<double>::quiet_NaN();            // ao: RMS of candidate − reference
  double reference_variance = std::numeric_limits<double>::quiet_NaN();  // ao: mean of the reference's SE²
  double bias = 0.0;  // mean signed error
  double p99 = 0.0;   // of |error|, nearest rank
  double max = 0.0;
  // image only (render/image_metrics.h); NaN elsewhere, +inf PSNR for identical images.
  double psnr_db = std::numeric_limits<double>::quiet_NaN();
  double ssim = std::numeric_limits<double>::quiet_NaN();
  // probe_depth only: pixels both hit where only the candidate's (the reference's) probe
  // found a depth; `count` are those where both did.
  std::size_t only_candidate = 0, only_reference = 0;
};

// Per-pixel variance of the primary channel over the seeds of a row (render.seed =
// seed, seed + 1, ...): bias and variance apart.
struct NoiseStats {
  int seeds = 1;
  double variance = 0.0;        // mean over hit pixels of the unbiased per-pixel variance
  double std = 0.0;             // √variance
  double rmse_of_mean = 0.0;    // RMSE of the per-pixel mean over the seeds, against the reference
  double bias_rmse = 0.0;       // √max(rmse_of_mean² − variance / seeds, 0): the error no seed count removes
};

// Distances of hit positions to the phantom's analytic iso-surface (PhantomField).
struct TruthError {
  bool available = false;
  ErrorStats mm;            // |distance|
  ErrorStats vox;           // the same in voxels
  double mean_signed_mm = 0.0;  // > 0: hits lie on the tissue side
};

// One converged reference.
struct Reference {
  std::string key;               // what defines it (the disk cache key, before hashing)
  RenderPath path = RenderPath::kImplicit;
  std::string label;             // "implicit exact", "mesh"
  std::string technique;         // how it converged: "ao progressive", "fine step", "deterministic"
  std::shared_ptr<const Film> film;  // colour (mean of the passes) and the AOVs; ao_se for AO
  double render_seconds = 0.0;   // wall time of all its passes when it was computed
  double cpu_seconds = 0.0;
  int passes = 1;                // AO: the renders (one stream's index range over the pixels of a mask each)
  int rounds = 1;                // AO: the first pass of every stream, then one a round of extensions
  int samples_per_pixel = 0;     // AO samples a hit pixel, mean over the hit pixels (0 without AO)
  int samples_per_pixel_min = 0, samples_per_pixel_max = 0;
  double se_p99 = 0.0, se_rms = 0.0, se_max = 0.0;  // per-pixel standard error of the AO factor
  double ao_mean = std::numeric_limits<double>::quiet_NaN();  // mean converged AO factor over hit pixels
  bool bound_met = true;
  bool from_disk = false;        // read from the cache this run
  TruthError truth;
};

struct ExperimentRow {
  std::vector<std::pair<std::string, std::string>> values;  // swept key -> value, in sweep order
  PathRun candidate;             // film released (1 x 1) after measuring
  std::size_t reference = 0;     // index into ExperimentResult::references
  bool reference_reused = false; // an earlier row (or the disk cache) had it
  CompareMetrics metrics;        // hit mismatch, depth, normals, image (compare.h)
  std::map<std::string, ChannelError> errors;  // "ao", "shadow", "image", "depth", "normal", "behind_wall", "probe_depth"
  std::optional<NoiseStats> noise;
  TruthError truth;
  bool pareto = false;           // on the front of (render CPU seconds, primary channel RMSE)
};

// A convergence slope: least-squares log10(RMSE) against log10(ao.samples) over the rows
// that agree on every other key.
struct SlopeFit {
  std::vector<std::pair<std::string, std::string>> group;  // the other keys' values
  double slope = 0.0;
  int points = 0;
};

struct ExperimentOptions {
  std::vector<SweepSpec> sweeps;
  RenderPath reference = RenderPath::kImplicit;
  int seeds = 1;                       // --seeds K, >= 1
  std::optional<double> target_error;  // --target-error E
  ConvergenceOptions convergence;
  std::filesystem::path cache_dir;     // empty: no disk cache
  // What defines the scene besides the overrides the experiment applies (the scene
  // text, its folder and the user's --set options): part of the cache key.
  std::string scene_identity;
};

struct ExperimentResult {
  std::vector<SweepSpec> sweeps;
  RenderPath reference_path = RenderPath::kImplicit;
  ConvergenceOptions convergence;
  std::string channel;  // the primary channel: the y-axis, Pareto and target error
  int seeds = 1;
  std::vector<Reference> references;  // films released after the rows that use them
  std::vector<ExperimentRow> rows;
  std::vector<SlopeFit> slopes;
  std::optional<double> target_error;
  // Per candidate path ("mesh", "implicit"): the row with the least render CPU time whose
  // primary RMSE is at most target_error (absent when none reaches it).
  std::map<std::string, std::size_t> fastest;
  std::filesystem::path cache_dir;
  std::size_t cache_hits = 0, cache_misses = 0;
};

// $XDG_CACHE_HOME/colonray/references, else $HOME/.cache/colonray/references; empty when
// neither variable is set.
std::filesystem::path default_reference_cache_dir();

// The channel an experiment over these keys is judged by: "ao" for ao.*, "shadow" for
// shadows.*, "depth" for surface.* and implicit.*, "image" otherwise (lighting, shading,
// behind-the-wall probes, camera). The first key that is not render.* decides.
std::string primary_channel(const std::vector<SweepSpec>& sweeps);

// Indices of the points no other point dominates (smaller or equal in both coordinates,
// smaller in one); non-finite points are never on the front.
std::vector<bool> pareto_front(const std::vector<glm::dvec2>& time_error);
// Least-squares slope of log10 y against log10 x (NaN with fewer than two positive points
// at distinct x).
double log_log_slope(const std::vector<glm::dvec2>& points);

// The converged reference of the scene `session` loads with `sets` (the row's overrides;
// the keys that only sample a technique are dropped) on `path`, without the disk cache:
// what run_experiment measures every row against, its film included.
Reference converged_reference(CompareSession& session, const std::vector<std::string>& sets, RenderPath path,
                              const ConvergenceOptions& convergence);

// Throws InvalidInput for seeds < 1, no sweep or a repeated sweep key, a non-positive
// target error or convergence settings out of range.
void validate_experiment_options(const ExperimentOptions& options);

// Runs the grid (validate_experiment_options first). Loads every row's scene first, so a bad key or value throws (SceneError)
// before anything is rendered. Throws InvalidInput for seeds < 1, an empty or repeated
// sweep key, or a non-positive target error.
ExperimentResult run_experiment(CompareSession& session, const ExperimentOptions& options);

// The "sweep" object of metrics.json, sweep.csv (one line a row), the stdout table.
nlohmann::json experiment_json(const ExperimentResult& result);
std::string experiment_csv(const ExperimentResult& result);
std::string experiment_table(const ExperimentResult& result);
// DIR/sweep.png: primary RMSE against render CPU time, log-log, one curve per candidate
// path and ao.sequence (or the last key), the Pareto front marked.
void write_experiment_plot(const std::filesystem::path& file, const ExperimentResult& result);

}  // namespace colonray
