// Child processes for the study runner: a task's colonray steps, the local back end's
// workers, and Slurm's client commands. POSIX spawn and wait4, so the runner learns each
// child's exit status, CPU time and peak resident memory from the kernel.
#pragma once

#include <sys/types.h>

#include <filesystem>
#include <string>
#include <vector>

namespace colonray::study {

struct ChildResult {
  int exit_code = -1;         // exit status; -1 when killed by a signal
  int signal = 0;             // the signal that ended it, 0 if it exited
  double wall_seconds = 0.0;
  double cpu_seconds = 0.0;   // user + system, the child and the children it waited for
  double peak_rss_mib = 0.0;  // the largest resident set of the child or its waited-for children
  std::string describe() const;  // "exit 0", "exit 2", "killed by signal 9 (Killed)"
};

// The absolute path of the running executable (/proc/self/exe).
std::filesystem::path self_executable();

// Starts `argv[0]` (searched on PATH when it has no '/') with `argv`; stdin from /dev/null,
// stdout and stderr to `out_fd` / `err_fd` (-1: inherited), in the folder `cwd` (empty:
// this process's). Throws IoError if it cannot start.
pid_t spawn(const std::vector<std::string>& argv, int out_fd = -1, int err_fd = -1,
            const std::filesystem::path& cwd = {});

// Waits for `pid`; fills exit status, CPU time and peak RSS (wall time is the caller's).
ChildResult wait_child(pid_t pid);
// Waits for any child; returns its pid (or -1 when there is none) and fills `result`.
pid_t wait_any(ChildResult& result);

// Runs argv to completion, returning its standard output in `output` (stderr: inherited
// unless `merge_stderr`). IoError if it cannot start.
ChildResult run_capture(const std::vector<std::string>& argv, std::string& output, bool merge_stderr = false);

}  // namespace colonray::study
