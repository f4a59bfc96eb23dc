// One task of a study, run in its own process (`colonray study --run-task DIR ID`) by both
// back ends: its colonray steps run as child processes with their output in the task's log;
// the task's folder DIR/tasks/<id>/ appears whole (OutputTransaction), with
//   status.json  status (ok | failed), exit status, the failed step, wall and CPU seconds,
//                peak RSS per step and in all, the key figures (figures.h), the fingerprint
//   log.txt      every step's command line, output and result
//   task.json    the task as planned
// and the step outputs (candidates.json, evaluation.json, compare/, image.png, ...). A failed
// task's folder is written too (status failed, with its log), so the merge can report it.
#pragma once

#include <filesystem>
#include <optional>
#include <string>

#include <nlohmann/json.hpp>

#include "src/study/plan.h"

namespace colonray::study {

enum class TaskState { kMissing, kFinished, kFailed, kStale };

struct TaskStatus {
  TaskState state = TaskState::kMissing;
  nlohmann::json status;  // status.json when present
};

std::filesystem::path task_dir(const std::filesystem::path& dir, const std::string& id);

// What DIR/tasks/<id>/ holds for `task`: missing, finished (status ok, same fingerprint),
// failed, or stale (finished for an older version of the task: the manifest or scene changed).
TaskStatus task_status(const std::filesystem::path& dir, const Task& task);

// Runs `task` unless it finished already (then returns true at once). Removes what an earlier,
// killed run of the same task left behind. `threads` > 0 is passed to every step as --threads.
// Returns true when the task finished; false when a step failed (the folder then holds the
// log and status failed). IoError when the task folder itself cannot be written.
bool run_task(const std::filesystem::path& dir, const Plan& plan, const Task& task, int threads);

// Removes the temporaries of earlier runs of task `id` in DIR/tasks/ (a killed task leaves
// ".<id stem>.partial-<pid>-<n><rest>"); returns how many.
int remove_stale_temporaries(const std::filesystem::path& dir, const std::string& id);

}  // namespace colonray::study
