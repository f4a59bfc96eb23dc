// colonray compare: both ray paths on one scene, optionally swept over one scene key
// (src/pipeline/compare.h; docs/compare.md).
#include <iostream>

#include "src/app/commands.h"
#include "src/core/errors.h"
#include "src/pipeline/compare.h"

namespace colonray::app {

int run_compare(const CompareArgs& args, const CommonArgs& common) {
  // Everything the command line can get wrong is checked before anything is rendered or
  // written: the sweep syntax, then the scene with each sweep value.
  std::optional<SweepSpec> spec;
  if (!args.sweep.empty()) spec = parse_sweep(args.sweep);
  const CompareSession::SceneLoader load = [&args](const std::vector<std::string>& extra) {
    std::vector<std::string> sets = args.sets;
    sets.insert(sets.end(), extra.begin(), extra.end());
    return args.scene.empty() ? default_scene(sets) : load_scene(args.scene, sets);
  };
  (void)load({});
  Timings timings;
  CompareSession session(load, timings);
  if (spec) session.validate(*spec);

  const CompareResult result = session.compare();
  std::optional<SweepResult> sweep;
  if (spec) sweep = session.sweep(*spec);
  std::cout << compare_table(result);
  if (sweep) std::cout << sweep_table(*sweep);
  if (!args.report.empty()) {
    {
      ScopedTiming t(timings, "write report");
      write_compare_report(args.report, result, sweep ? &*sweep : nullptr);
    }
    std::cout << "wrote " << (std::filesystem::path(args.report) / "report.html").string() << ", metrics.json"
              << (sweep ? ", sweep.csv, sweep.png" : "") << '\n';
  }
  if (!common.quiet) timings.print(std::cerr, "timing summary", true);
  return 0;
}

}  // namespace colonray::app
