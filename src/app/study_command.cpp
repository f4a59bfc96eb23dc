// colonray study (docs/studies.md): the study runner's front end.
#include <fstream>
#include <iostream>
#include <sstream>

#include "src/app/commands.h"
#include "src/core/errors.h"
#include "src/core/progress.h"
#include "src/study/backend.h"
#include "src/study/collect.h"
#include "src/study/manifest.h"
#include "src/study/plan.h"
#include "src/study/task_runner.h"

namespace colonray::app {

namespace fs = std::filesystem;
using namespace colonray::study;

namespace {

std::string log_tail(const fs::path& file, std::size_t lines) {
  std::ifstream in(file);
  std::vector<std::string> all;
  std::string line;
  while (std::getline(in, line)) all.push_back(line);
  std::string out;
  for (std::size_t i = all.size() > lines ? all.size() - lines : 0; i < all.size(); ++i) out += "    " + all[i] + "\n";
  return out;
}

// The merge, and what it says on stderr: failed tasks with the end of their log.
int collect_and_report(const fs::path& dir, const Plan& plan, Timings& timings) {
  CollectSummary s;
  {
    ScopedTiming t(timings, "collect");
    s = collect(dir, plan);
  }
  for (const std::string& id : s.failed) {
    const fs::path log = task_dir(dir, id) / "log.txt";
    std::cerr << "study: FAILED " << id << "; log " << log.string() << ":\n" << log_tail(log, 8);
  }
  if (!s.missing.empty()) {
    std::cerr << "study: " << s.missing.size() << " task" << (s.missing.size() == 1 ? "" : "s")
              << " without a result (not run, still running or killed):";
    for (std::size_t i = 0; i < s.missing.size() && i < 20; ++i) std::cerr << ' ' << s.missing[i];
    std::cerr << (s.missing.size() > 20 ? " ..." : "") << '\n';
  }
  std::cout << "wrote " << (dir / "results.csv").string() << " and " << (dir / "report.html").string() << " ("
            << s.finished << "/" << s.tasks << " tasks finished, " << s.failed.size() << " failed, "
            << s.missing.size() << " without a result)\n";
  return s.finished == s.tasks ? kExitSuccess : kExitFailure;
}

}  // namespace

int run_study(const StudyArgs& args, const CommonArgs& common) {
  const int modes = int(!args.manifest.empty()) + int(!args.collect.empty()) + int(!args.run_task.empty());
  if (modes != 1) {
    throw InvalidInput("study: give a manifest (colonray study MANIFEST.toml -o DIR), --collect DIR or --run-task DIR ID");
  }
  Timings timings;
  if (!args.run_task.empty()) {
    const fs::path dir = args.run_task.at(0);
    const std::string& id = args.run_task.at(1);
    const Plan plan = read_plan(dir);
    const Task* task = plan.find(id);
    if (!task) throw InvalidInput(concat("--run-task ", dir.string(), " ", id, ": no such task in ", (dir / "study.json").string()));
    const bool ok = run_task(dir, plan, *task, common.threads);
    if (!ok) {
      std::cerr << "colonray study: task " << id << " failed; log " << (task_dir(dir, id) / "log.txt").string() << '\n';
    }
    return ok ? kExitSuccess : kExitFailure;
  }
  if (!args.collect.empty()) {
    const fs::path dir = args.collect;
    const Plan plan = read_plan(dir);
    const int code = collect_and_report(dir, plan, timings);
    print_timing_summary(timings, common, false);
    return code;
  }
  if (args.output.empty()) throw InvalidInput("study: -o DIR is required with a manifest");
  const fs::path dir = fs::absolute(args.output).lexically_normal();
  Manifest manifest;
  Plan plan;
  {
    ScopedTiming t(timings, "plan");
    manifest = read_manifest(args.manifest);
    plan = build_plan(manifest);
  }
  std::error_code ec;
  if (fs::exists(dir, ec) && !fs::is_directory(dir, ec)) throw IoError(concat(dir.string(), ": is a file, not a study folder"));
  write_plan(plan, dir);
  std::vector<std::string> to_run;
  std::size_t finished = 0, failed = 0, stale = 0;
  for (const Task& t : plan.tasks) {
    switch (task_status(dir, t).state) {
      case TaskState::kFinished: ++finished; continue;
      case TaskState::kFailed: ++failed; break;
      case TaskState::kStale: ++stale; break;
      case TaskState::kMissing: break;
    }
    to_run.push_back(t.id);
  }
  std::cerr << "study " << plan.name << ": " << plan.tasks.size() << " tasks (" << plan.scans.size() << " scans x "
            << plan.commands.size() << " commands and their variants); " << finished << " finished already, "
            << to_run.size() << " to run";
  if (failed || stale) std::cerr << " (" << failed << " failed before, " << stale << " changed since they ran)";
  std::cerr << '\n';
  if (!to_run.empty()) {
    // Threads per task: --threads, else the manifest's study.threads, else the back end's default.
    const int threads = common.threads > 0 ? common.threads : manifest.threads;
    std::unique_ptr<Backend> backend;
    if (args.slurm) {
      SlurmOptions o;
      o.spec = manifest.slurm;
      if (args.partition) o.spec.partition = *args.partition;
      if (args.time) o.spec.time = *args.time;
      if (args.memory) o.spec.memory = *args.memory;
      if (args.cpus_per_task) o.spec.cpus_per_task = *args.cpus_per_task;
      if (args.array_throttle) o.spec.array_throttle = *args.array_throttle;
      o.spec.sbatch.insert(o.spec.sbatch.end(), args.sbatch.begin(), args.sbatch.end());
      o.spec.setup.insert(o.spec.setup.end(), args.setup.begin(), args.setup.end());
      o.wait = !args.no_wait;
      o.poll_seconds = args.poll_seconds;
      o.threads = threads;
      backend = make_slurm_backend(o);
    } else {
      backend = make_local_backend(LocalOptions{args.jobs, threads});
    }
    bool ended = false;
    {
      ScopedTiming t(timings, args.slurm ? "slurm" : "tasks");
      ended = backend->run(plan, dir, to_run);
    }
    if (!ended) {
      std::cout << "submitted; when the job has ended: colonray study --collect " << dir.string() << '\n';
      return kExitSuccess;
    }
  }
  const int code = collect_and_report(dir, plan, timings);
  print_timing_summary(timings, common, false);
  return code;
}

}  // namespace colonray::app
