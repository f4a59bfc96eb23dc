// The local back end: `jobs` worker processes at a time, one task each.
#include <algorithm>
#include <deque>
#include <iomanip>
#include <iostream>
#include <map>
#include <thread>

#include "src/core/errors.h"
#include "src/core/progress.h"
#include "src/study/backend.h"
#include "src/study/process.h"
#include "src/study/task_runner.h"

namespace colonray::study {

namespace fs = std::filesystem;

namespace {

class LocalBackend : public Backend {
 public:
  explicit LocalBackend(const LocalOptions& o) : options_(o) {}

  bool run(const Plan& plan, const fs::path& dir, const std::vector<std::string>& ids) override {
    const int jobs = std::max(1, options_.jobs);
    int threads = options_.threads;
    if (threads <= 0) threads = std::max(1, static_cast<int>(std::thread::hardware_concurrency()) / jobs);
    const fs::path exe = self_executable();
    std::deque<std::string> pending(ids.begin(), ids.end());
    struct Running {
      std::string id;
      Stopwatch watch;
    };
    std::map<pid_t, Running> running;
    std::size_t done = 0;
    std::size_t failed = 0;
    const std::size_t total = ids.size();
    while (!pending.empty() || !running.empty()) {
      while (!pending.empty() && static_cast<int>(running.size()) < jobs) {
        const std::string id = pending.front();
        pending.pop_front();
        const pid_t pid = spawn({exe.string(), "--threads", std::to_string(threads), "study", "--run-task",
                                 dir.string(), id});
        running.emplace(pid, Running{id, Stopwatch()});
      }
      ChildResult r;
      const pid_t pid = wait_any(r);
      if (pid < 0) break;
      const auto it = running.find(pid);
      if (it == running.end()) continue;  // not ours
      const Task* task = plan.find(it->second.id);
      const bool ok = r.exit_code == 0 && task && task_status(dir, *task).state == TaskState::kFinished;
      ++done;
      if (!ok) ++failed;
      std::cerr << "study: [" << done << "/" << total << "] " << (ok ? "ok     " : "FAILED ") << it->second.id << "  "
                << std::fixed << std::setprecision(1) << it->second.watch.seconds() << " s"
                << (ok || r.exit_code >= 0 ? "" : concat(" (", r.describe(), ")")) << "; " << running.size() - 1
                << " running, " << pending.size() << " waiting" << (failed ? concat(", ", failed, " failed") : "")
                << std::endl;
      running.erase(it);
    }
    return true;
  }

 private:
  LocalOptions options_;
};

}  // namespace

std::unique_ptr<Backend> make_local_backend(const LocalOptions& options) {
  return std::make_unique<LocalBackend>(options);
}

}  // namespace colonray::study
