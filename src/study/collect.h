// The merge of a study (`colonray study --collect DIR`, and the end of every run that
// waits): whatever tasks have finished, in one table and one page.
//   DIR/results.csv  one row per task of the plan: id, scan, command, run, variant, status
//                    (ok | failed | missing | stale), exit code, failed step, wall_s, cpu_s,
//                    peak_rss_mib, then the key figures of every command (figures.h)
//   DIR/report.html  FROC and sensitivity per lesion kind across scans (candidates tasks
//                    with truth), error against run time across scans for compare sweeps,
//                    timing and memory per command, and the failed and missing tasks with
//                    the end of their logs.
// Both are written together, atomically (OutputTransaction).
#pragma once

#include <cstddef>
#include <filesystem>
#include <string>
#include <vector>

#include "src/study/plan.h"

namespace colonray::study {

struct CollectSummary {
  std::size_t tasks = 0;
  std::size_t finished = 0;
  std::vector<std::string> failed;   // ids
  std::vector<std::string> missing;  // ids: never ran, killed, or stale
};

// Columns of results.csv that differ from run to run of the same task (timings and memory).
bool is_timing_column(const std::string& name);

CollectSummary collect(const std::filesystem::path& dir, const Plan& plan);

}  // namespace colonray::study
