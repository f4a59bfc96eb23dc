// Where the tasks of a study run: one interface, two back ends. Both start the same
// `colonray study --run-task DIR ID` per task (task_runner.h), so a task gives the same
// outputs on a laptop and on a cluster node.
#pragma once

#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "src/study/manifest.h"
#include "src/study/plan.h"

namespace colonray::study {

class Backend {
 public:
  virtual ~Backend() = default;
  // Runs the tasks `ids` of `plan` (which is written to DIR/study.json already). Returns
  // true when they have all ended (finished or failed) and false when they were handed to
  // a scheduler without waiting. IoError when they cannot be started or submitted.
  virtual bool run(const Plan& plan, const std::filesystem::path& dir, const std::vector<std::string>& ids) = 0;
};

struct LocalOptions {
  int jobs = 1;     // tasks at once
  int threads = 0;  // per task; 0: hardware threads / jobs (at least 1)
};
// Local processes, `jobs` at a time, with a progress line per task on stderr.
std::unique_ptr<Backend> make_local_backend(const LocalOptions& options);

struct SlurmOptions {
  SlurmSpec spec;           // from the manifest's [slurm], with the command line's overrides
  bool wait = true;         // poll squeue until the array has left the queue
  double poll_seconds = 10.0;
  int threads = 0;          // per task; 0: $SLURM_CPUS_PER_TASK
};
// One job array through sbatch: DIR/slurm/submit-<n>.sh, .tasks (array index -> task id),
// .job (the job id), and the array tasks' output <job>_<index>.out beside them.
std::unique_ptr<Backend> make_slurm_backend(const SlurmOptions& options);

// The batch script for one submission (exposed for tests): `tasks_file` lists the ids, one
// per line, array index i running line i + 1.
std::string slurm_script(const SlurmOptions& options, const std::string& job_name, const std::filesystem::path& exe,
                         const std::filesystem::path& dir, const std::filesystem::path& tasks_file,
                         std::size_t task_count);

}  // namespace colonray::study
