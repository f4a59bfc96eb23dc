// colonray compare: both ray paths on one scene, optionally an experiment over a grid
// of scene keys against converged references (src/pipeline/compare.h, experiment.h;
// docs/compare.md, docs/experiments.md).
#include <cmath>
#include <fstream>
#include <iostream>
#include <sstream>

#include "src/app/commands.h"
#include "src/core/errors.h"
#include "src/phantom/phantom_cache.h"
#include "src/pipeline/compare.h"
#include "src/pipeline/experiment.h"

namespace colonray::app {

namespace {

// What defines the scene besides the experiment's own overrides: the scene text, the
// folder its relative paths resolve against, the volume file's size and time, and the
// user's --set options, in order.
std::string scene_identity(const CompareArgs& args, const Scene& scene) {
  std::ostringstream id;
  if (args.scene.empty()) {
    id << "<built-in default scene>\n" << default_scene_text();
  } else {
    std::ifstream in(args.scene, std::ios::binary);
    id << std::filesystem::absolute(args.scene).string() << '\n' << in.rdbuf();
  }
  id << "\ndirectory " << std::filesystem::absolute(scene.directory).string();
  if (!scene.volume.path.empty()) {
    std::error_code ec;
    const auto size = std::filesystem::file_size(scene.volume.path, ec);
    const auto time = std::filesystem::last_write_time(scene.volume.path, ec);
    id << "\nvolume " << std::filesystem::absolute(scene.volume.path).string() << ' ' << (ec ? 0 : size) << ' '
       << (ec ? 0 : time.time_since_epoch().count());
  }
  for (const std::string& set : args.sets) id << "\n--set " << set;
  return id.str();
}

}  // namespace

int run_compare(const CompareArgs& args, const CommonArgs& common) {
  // Everything the command line can get wrong is checked before anything is rendered or
  // written: the sweep syntax and options, then the scene with each sweep value.
  ExperimentOptions options;
  for (const std::string& s : args.sweeps) options.sweeps.push_back(parse_sweep(s));
  if (args.reference != "implicit" && args.reference != "mesh") {
    throw InvalidInput(concat("--reference ", args.reference, ": expected implicit or mesh"));
  }
  options.reference = args.reference == "mesh" ? RenderPath::kMesh : RenderPath::kImplicit;
  if (args.seeds < 1 || args.seeds > 64) throw InvalidInput(concat("--seeds ", args.seeds, ": expected 1 to 64"));
  options.seeds = args.seeds;
  if (!std::isnan(args.target_error)) {
    if (!(args.target_error > 0.0 && std::isfinite(args.target_error))) {
      throw InvalidInput(concat("--target-error ", args.target_error, ": expected a positive number"));
    }
    options.target_error = args.target_error;
  }
  if (!(args.ao_standard_error > 0.0 && args.ao_standard_error < 1.0)) {
    throw InvalidInput(concat("--reference-ao-se ", args.ao_standard_error, ": expected a number in (0, 1)"));
  }
  options.convergence.ao_standard_error = args.ao_standard_error;
  if (args.ao_pass_samples < 1 || args.ao_pass_samples > 4096) {
    throw InvalidInput(concat("--reference-ao-pass-samples ", args.ao_pass_samples, ": expected 1 to 4096"));
  }
  options.convergence.ao_pass_samples = args.ao_pass_samples;
  if (args.ao_max_samples < 2 * options.convergence.ao_pass_samples || args.ao_max_samples > (1 << 20)) {
    throw InvalidInput(concat("--reference-ao-max-samples ", args.ao_max_samples, ": expected ",
                              2 * options.convergence.ao_pass_samples, " to ", 1 << 20));
  }
  options.convergence.ao_max_samples = args.ao_max_samples;
  if (!args.no_cache) options.cache_dir = args.cache.empty() ? default_reference_cache_dir() : std::filesystem::path(args.cache);
  if (args.sweeps.empty() && (args.seeds > 1 || options.target_error)) {
    throw InvalidInput("--seeds and --target-error measure sweep rows; give at least one --sweep");
  }

  if (!options.sweeps.empty()) validate_experiment_options(options);

  // Every render of the session runs with its scene's render.threads (a sweep can vary
  // it) unless --threads names the count for all of them.
  const CompareSession::SceneLoader load = [&args, &common](const std::vector<std::string>& extra) {
    std::vector<std::string> sets = args.sets;
    sets.insert(sets.end(), extra.begin(), extra.end());
    Scene scene = args.scene.empty() ? default_scene(sets) : load_scene(args.scene, sets);
    apply_threads_option(scene, common);
    return scene;
  };
  const Scene scene = load({});
  options.scene_identity = scene_identity(args, scene);
  Timings timings;
  CompareSession session(load, timings, default_phantom_cache_dir());
  for (const SweepSpec& spec : options.sweeps) session.validate(spec);

  const CompareResult result = session.compare();
  std::optional<ExperimentResult> experiment;
  if (!options.sweeps.empty()) experiment = run_experiment(session, options);
  std::cout << compare_table(result);
  if (experiment) std::cout << experiment_table(*experiment);
  if (!args.report.empty()) {
    {
      ScopedTiming t(timings, "write report");
      write_compare_report(args.report, result, experiment ? &*experiment : nullptr);
    }
    std::cout << "wrote " << (std::filesystem::path(args.report) / "report.html").string() << ", metrics.json"
              << (experiment ? ", sweep.csv, sweep.png" : "") << '\n';
  }
  print_timing_summary(timings, common);
  return 0;
}

}  // namespace colonray::app
