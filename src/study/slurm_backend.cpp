// The Slurm back end: one job array through sbatch, then (unless --no-wait) squeue polls.
#include <chrono>
#include <fstream>
#include <iostream>
#include <sstream>
#include <thread>

#include "src/core/atomic_file.h"
#include "src/core/errors.h"
#include "src/core/progress.h"
#include "src/study/backend.h"
#include "src/study/process.h"
#include "src/study/task_runner.h"

namespace colonray::study {

namespace fs = std::filesystem;

namespace {

std::string quote(const std::string& s) {
  std::string out = "'";
  for (char c : s) {
    if (c == '\'') {
      out += "'\\''";
    } else {
      out += c;
    }
  }
  return out + "'";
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

std::string trim(std::string s) {
  while (!s.empty() && (s.back() == '\n' || s.back() == '\r' || s.back() == ' ')) s.pop_back();
  return s;
}

class SlurmBackend : public Backend {
 public:
  explicit SlurmBackend(const SlurmOptions& o) : options_(o) {}

  bool run(const Plan& plan, const fs::path& dir, const std::vector<std::string>& ids) override {
    const fs::path slurm = dir / "slurm";
    std::error_code ec;
    fs::create_directories(slurm, ec);
    if (ec) throw IoError(concat(slurm.string(), ": cannot create the folder: ", ec.message()));
    int n = 0;
    while (fs::exists(slurm / concat("submit-", n, ".tasks"), ec)) ++n;
    const fs::path tasks_file = slurm / concat("submit-", n, ".tasks");
    const fs::path script_file = slurm / concat("submit-", n, ".sh");
    std::string list;
    for (const std::string& id : ids) list += id + "\n";
    write_text(tasks_file, list);
    write_text(script_file,
               slurm_script(options_, concat("colonray-", plan.name), self_executable(), dir, tasks_file, ids.size()));
    std::string output;
    ChildResult r;
    try {
      r = run_capture({"sbatch", "--parsable", script_file.string()}, output, true);
    } catch (const IoError& e) {
      throw IoError(concat("--slurm: ", e.what(), " (is Slurm's sbatch on PATH?)"));
    }
    if (r.exit_code != 0) {
      throw IoError(concat("sbatch ", script_file.string(), " failed (", r.describe(), "): ", trim(output)));
    }
    std::string job = trim(output);
    if (const std::size_t nl = job.rfind('\n'); nl != std::string::npos) job = job.substr(nl + 1);  // after warnings
    if (const std::size_t semi = job.find(';'); semi != std::string::npos) job = job.substr(0, semi);
    write_text(slurm / concat("submit-", n, ".job"), job + "\n");
    std::cerr << "study: submitted " << ids.size() << " tasks as Slurm job array " << job << " (" << script_file.string()
              << ")" << std::endl;
    if (!options_.wait) return false;
    wait_for(job, plan, dir, ids);
    return true;
  }

 private:
  void wait_for(const std::string& job, const Plan& plan, const fs::path& dir, const std::vector<std::string>& ids) {
    std::string last;
    int errors = 0;
    Stopwatch watch;
    for (;;) {
      std::string output;
      const ChildResult r = run_capture({"squeue", "-h", "-j", job, "-o", "%i %T"}, output, true);
      bool queued = false;
      int running = 0;
      int waiting = 0;
      if (r.exit_code == 0) {
        errors = 0;
        std::istringstream lines(output);
        std::string id_field, state;
        while (lines >> id_field >> state) {
          queued = true;
          (state == "RUNNING" || state == "COMPLETING") ? ++running : ++waiting;
        }
      } else if (output.find("Invalid job id") == std::string::npos) {
        if (++errors >= 5) throw IoError(concat("squeue -j ", job, " failed 5 times: ", trim(output)));
        queued = true;
      }
      std::size_t ended = 0, failed = 0;
      for (const std::string& id : ids) {
        const TaskState s = task_status(dir, *plan.find(id)).state;
        if (s == TaskState::kFinished) ++ended;
        if (s == TaskState::kFailed) ++ended, ++failed;
      }
      const std::string line = concat("study: job ", job, ": ", ended, "/", ids.size(), " ended",
                                      failed ? concat(" (", failed, " failed)") : std::string(), ", ", running,
                                      " running, ", waiting, " pending");
      if (line != last) {
        std::cerr << line << " (" << static_cast<int>(watch.seconds()) << " s)" << std::endl;
        last = line;
      }
      if (!queued) return;
      std::this_thread::sleep_for(std::chrono::duration<double>(options_.poll_seconds));
    }
  }

  SlurmOptions options_;
};

}  // namespace

std::string slurm_script(const SlurmOptions& o, const std::string& job_name, const fs::path& exe, const fs::path& dir,
                         const fs::path& tasks_file, std::size_t task_count) {
  if (task_count == 0) throw InternalError("a Slurm array of no tasks");
  std::ostringstream s;
  s << "#!/bin/bash\n";
  s << "#SBATCH --job-name=" << job_name << "\n";
  s << "#SBATCH --array=0-" << task_count - 1;
  if (o.spec.array_throttle > 0) s << "%" << o.spec.array_throttle;
  s << "\n#SBATCH --output=" << (dir / "slurm" / "%A_%a.out").string() << "\n";
  s << "#SBATCH --cpus-per-task=" << o.spec.cpus_per_task << "\n";
  if (!o.spec.partition.empty()) s << "#SBATCH --partition=" << o.spec.partition << "\n";
  if (!o.spec.time.empty()) s << "#SBATCH --time=" << o.spec.time << "\n";
  if (!o.spec.memory.empty()) s << "#SBATCH --mem=" << o.spec.memory << "\n";
  for (const std::string& line : o.spec.sbatch) s << "#SBATCH " << line << "\n";
  s << "# Written by colonray study: array index i runs the task on line i + 1 of\n# " << tasks_file.string()
    << "\nset -euo pipefail\n";
  for (const std::string& line : o.spec.setup) s << line << "\n";
  s << "id=$(sed -n \"$((SLURM_ARRAY_TASK_ID + 1))p\" " << quote(tasks_file.string()) << ")\n";
  s << "exec " << quote(exe.string()) << " --threads ";
  if (o.threads > 0) {
    s << o.threads;
  } else {
    s << "\"${SLURM_CPUS_PER_TASK:-1}\"";
  }
  s << " study --run-task " << quote(dir.string()) << " \"$id\"\n";
  return s.str();
}

std::unique_ptr<Backend> make_slurm_backend(const SlurmOptions& options) {
  return std::make_unique<SlurmBackend>(options);
}

}  // namespace colonray::study
