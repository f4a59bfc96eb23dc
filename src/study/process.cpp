#include "src/study/process.h"

#include <fcntl.h>
#include <spawn.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

#include "src/core/errors.h"
#include "src/core/progress.h"

extern char** environ;

namespace colonray::study {

namespace fs = std::filesystem;

namespace {

ChildResult from_status(int status, const rusage& usage) {
  ChildResult r;
  if (WIFEXITED(status)) {
    r.exit_code = WEXITSTATUS(status);
  } else if (WIFSIGNALED(status)) {
    r.signal = WTERMSIG(status);
  }
  r.cpu_seconds = double(usage.ru_utime.tv_sec) + 1e-6 * double(usage.ru_utime.tv_usec) +
                  double(usage.ru_stime.tv_sec) + 1e-6 * double(usage.ru_stime.tv_usec);
  r.peak_rss_mib = double(usage.ru_maxrss) / 1024.0;  // Linux: KiB
  return r;
}

}  // namespace

std::string ChildResult::describe() const {
  if (signal != 0) return concat("killed by signal ", signal, " (", ::strsignal(signal), ")");
  return concat("exit ", exit_code);
}

fs::path self_executable() {
  std::error_code ec;
  fs::path p = fs::read_symlink("/proc/self/exe", ec);
  if (ec) throw IoError(concat("/proc/self/exe: cannot find the colonray executable: ", ec.message()));
  return p;
}

pid_t spawn(const std::vector<std::string>& argv, int out_fd, int err_fd, const fs::path& cwd) {
  std::vector<char*> args;
  for (const std::string& a : argv) args.push_back(const_cast<char*>(a.c_str()));
  args.push_back(nullptr);
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, 0, "/dev/null", O_RDONLY, 0);
  if (out_fd >= 0) posix_spawn_file_actions_adddup2(&actions, out_fd, 1);
  if (err_fd >= 0) posix_spawn_file_actions_adddup2(&actions, err_fd, 2);
  if (!cwd.empty()) posix_spawn_file_actions_addchdir_np(&actions, cwd.c_str());
  pid_t pid = -1;
  const bool search = argv.at(0).find('/') == std::string::npos;
  const int rc = search ? ::posix_spawnp(&pid, args[0], &actions, nullptr, args.data(), environ)
                        : ::posix_spawn(&pid, args[0], &actions, nullptr, args.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  if (rc != 0) throw IoError(concat(argv[0], ": cannot start: ", std::strerror(rc)));
  return pid;
}

ChildResult wait_child(pid_t pid) {
  int status = 0;
  rusage usage{};
  while (::wait4(pid, &status, 0, &usage) < 0) {
    if (errno != EINTR) throw IoError(concat("waiting for process ", pid, ": ", std::strerror(errno)));
  }
  return from_status(status, usage);
}

pid_t wait_any(ChildResult& result) {
  int status = 0;
  rusage usage{};
  pid_t pid;
  while ((pid = ::wait4(-1, &status, 0, &usage)) < 0) {
    if (errno == ECHILD) return -1;
    if (errno != EINTR) throw IoError(concat("waiting for a task: ", std::strerror(errno)));
  }
  result = from_status(status, usage);
  return pid;
}

ChildResult run_capture(const std::vector<std::string>& argv, std::string& output, bool merge_stderr) {
  int fds[2];
  if (::pipe2(fds, O_CLOEXEC) != 0) throw IoError(concat("pipe: ", std::strerror(errno)));
  Stopwatch watch;
  pid_t pid = -1;
  try {
    pid = spawn(argv, fds[1], merge_stderr ? fds[1] : -1);
  } catch (...) {
    ::close(fds[0]);
    ::close(fds[1]);
    throw;
  }
  ::close(fds[1]);
  output.clear();
  char buffer[4096];
  for (;;) {
    const ssize_t n = ::read(fds[0], buffer, sizeof buffer);
    if (n > 0) {
      output.append(buffer, static_cast<std::size_t>(n));
    } else if (n == 0 || errno != EINTR) {
      break;
    }
  }
  ::close(fds[0]);
  ChildResult r = wait_child(pid);
  r.wall_seconds = watch.seconds();
  return r;
}

}  // namespace colonray::study
