#include "src/study/task_runner.h"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstring>
#include <ctime>
#include <fstream>
#include <iomanip>
#include <sstream>

#include "src/core/atomic_file.h"
#include "src/core/errors.h"
#include "src/core/progress.h"
#include "src/study/figures.h"
#include "src/study/process.h"
#include "src/study/task_scene.h"

namespace colonray::study {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

std::string replace_all(std::string text, const std::string& from, const std::string& to) {
  for (std::size_t at = text.find(from); at != std::string::npos; at = text.find(from, at + to.size())) {
    text.replace(at, from.size(), to);
  }
  return text;
}

// Steps run in the task's folder, so "{out}/x" becomes "x": the log shows paths that stay
// true after the folder is renamed into place.
std::string substitute(const std::string& arg) {
  std::string s = replace_all(arg, "{out}/", "");
  s = replace_all(s, "{out}", ".");
  return replace_all(s, "{scene}", "scene.toml");
}

std::string shell_quote(const std::string& s) {
  if (!s.empty() && s.find_first_of(" \t\n'\"\\$`*?[]{}()<>|&;#~") == std::string::npos) return s;
  std::string out = "'";
  for (char c : s) {
    if (c == '\'') {
      out += "'\\''";
    } else {
      out += c;
    }
  }
  out += '\'';
  return out;
}

std::string utc_now() {
  const std::time_t t = std::time(nullptr);
  std::tm tm{};
  ::gmtime_r(&t, &tm);
  std::ostringstream out;
  out << std::put_time(&tm, "%Y-%m-%dT%H:%M:%SZ");
  return out.str();
}

std::string host_name() {
  char buffer[256] = {};
  if (::gethostname(buffer, sizeof buffer - 1) != 0) return "unknown";
  return buffer;
}

void write_json_file(const fs::path& path, const json& j) {
  std::ofstream out(path, std::ios::binary);
  out << j.dump(2) << '\n';
  out.close();
  if (!out) throw IoError(concat(path.string(), ": write failed"));
}

// Appends to the task's log; every write is flushed so a killed task's log is readable.
class Log {
 public:
  explicit Log(const fs::path& path) : path_(path) {
    fd_ = ::open(path.c_str(), O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC, 0644);
    if (fd_ < 0) throw IoError(concat(path.string(), ": cannot write the task log: ", std::strerror(errno)));
  }
  ~Log() { ::close(fd_); }
  Log(const Log&) = delete;
  Log& operator=(const Log&) = delete;
  int fd() const { return fd_; }
  void line(const std::string& text) {
    const std::string s = text + "\n";
    if (::write(fd_, s.data(), s.size()) != static_cast<ssize_t>(s.size())) {
      throw IoError(concat(path_.string(), ": write failed"));
    }
  }

 private:
  fs::path path_;
  int fd_ = -1;
};

bool temp_of(const std::string& name, const std::string& id) {
  if (name.size() < 2 || name[0] != '.') return false;
  for (const char* what : {".partial-", ".previous-"}) {
    const std::size_t at = name.find(what, 1);
    if (at == std::string::npos) continue;
    const std::string stem = name.substr(1, at - 1);
    std::size_t p = at + std::strlen(what);
    // <pid>-<n>
    const std::size_t digits1 = name.find_first_not_of("0123456789", p);
    if (digits1 == std::string::npos || digits1 == p || name[digits1] != '-') continue;
    p = digits1 + 1;
    const std::size_t digits2 = name.find_first_not_of("0123456789", p);
    const std::string rest = digits2 == std::string::npos ? "" : name.substr(digits2);
    if (digits2 == p) continue;
    if (!rest.empty() && rest[0] != '.') continue;
    if (stem + rest == id) return true;
  }
  return false;
}

}  // namespace

fs::path task_dir(const fs::path& dir, const std::string& id) { return dir / "tasks" / id; }

TaskStatus task_status(const fs::path& dir, const Task& task) {
  TaskStatus s;
  const fs::path file = task_dir(dir, task.id) / "status.json";
  std::ifstream in(file, std::ios::binary);
  if (!in) return s;
  try {
    s.status = json::parse(in);
  } catch (const json::exception&) {
    s.state = TaskState::kFailed;  // unreadable: run it again
    return s;
  }
  if (s.status.value("status", "") != "ok") {
    s.state = TaskState::kFailed;
  } else if (s.status.value("fingerprint", "") != task.fingerprint) {
    s.state = TaskState::kStale;
  } else {
    s.state = TaskState::kFinished;
  }
  return s;
}

int remove_stale_temporaries(const fs::path& dir, const std::string& id) {
  int removed = 0;
  std::error_code ec;
  const fs::path tasks = dir / "tasks";
  std::vector<fs::path> doomed;
  for (const auto& entry : fs::directory_iterator(tasks, ec)) {
    if (temp_of(entry.path().filename().string(), id)) doomed.push_back(entry.path());
  }
  for (const fs::path& p : doomed) {
    fs::remove_all(p, ec);
    if (!ec) ++removed;
  }
  return removed;
}

bool run_task(const fs::path& dir, const Plan& plan, const Task& task, int threads) {
  if (task_status(dir, task).state == TaskState::kFinished) return true;
  remove_stale_temporaries(dir, task.id);
  OutputTransaction transaction;
  const fs::path target = task_dir(dir, task.id);
  const fs::path out = transaction.add(target, OutputTransaction::Kind::kFolder);
  std::error_code ec;
  fs::create_directories(out, ec);
  if (ec) throw IoError(concat(out.string(), ": cannot create the task folder: ", ec.message()));
  const fs::path exe = self_executable();
  const fs::path volume = substitute(task.volume.string());  // relative: resolved against scene.toml's folder
  const fs::path scene = out / "scene.toml";
  {
    json planned = json::object();
    planned["id"] = task.id;
    planned["scan"] = task.scan;
    planned["command"] = task.command;
    planned["variant"] = task.variant;
    json steps = json::array();
    for (const TaskStep& s : task.steps) steps.push_back({{"name", s.name}, {"args", s.args}});
    planned["steps"] = steps;
    write_json_file(out / "task.json", planned);
  }
  Log log(out / "log.txt");
  log.line(concat("# task ", task.id, " on ", host_name(), ", started ", utc_now()));
  log.line(concat("# the steps run in ", out.filename().string(), ", which becomes ", target.string(),
                  " when the task ends"));
  json status = {{"id", task.id},           {"scan", task.scan},    {"command", task.command},
                 {"run", task.run},         {"variant", task.variant}, {"fingerprint", task.fingerprint},
                 {"host", host_name()},     {"started", utc_now()}, {"exit_code", 0},
                 {"failed_step", ""},       {"error", ""}};
  json steps = json::array();
  Stopwatch total;
  double cpu = 0.0;
  double peak = 0.0;
  bool ok = true;
  for (const TaskStep& step : task.steps) {
    if (step.args.size() > 1 && step.args[1] == "{scene}" && !fs::exists(scene, ec)) {
      // The scene this task renders: the command's scene reading this scan.
      try {
        std::ofstream file(scene, std::ios::binary);
        file << task_scene_text(task.scene, volume);
        file.close();
        if (!file) throw IoError(concat(scene.string(), ": write failed"));
      } catch (const Error& e) {
        log.line(concat("colonray study: ", e.what()));
        status["exit_code"] = kExitBadInput;
        status["failed_step"] = step.name;
        status["error"] = e.what();
        ok = false;
        break;
      }
    }
    std::vector<std::string> argv = {exe.string()};
    if (threads > 0) argv.insert(argv.end(), {"--threads", std::to_string(threads)});
    for (const std::string& a : step.args) argv.push_back(substitute(a));
    std::string line = "$ colonray";
    for (std::size_t i = 1; i < argv.size(); ++i) {
      line += ' ';
      line += shell_quote(argv[i]);
    }
    log.line(line);
    Stopwatch watch;
    ChildResult r;
    try {
      r = wait_child(spawn(argv, log.fd(), log.fd(), out));
    } catch (const IoError& e) {
      r.exit_code = kExitFailure;
      log.line(concat("colonray study: ", e.what()));
    }
    r.wall_seconds = watch.seconds();
    cpu += r.cpu_seconds;
    peak = std::max(peak, r.peak_rss_mib);
    log.line(concat("# ", step.name, ": ", r.describe(), ", ", std::fixed, std::setprecision(2), r.wall_seconds,
                    " s wall, ", r.cpu_seconds, " s CPU, ", std::setprecision(1), r.peak_rss_mib, " MiB peak"));
    steps.push_back({{"name", step.name}, {"exit_code", r.exit_code}, {"signal", r.signal},
                     {"wall_s", r.wall_seconds}, {"cpu_s", r.cpu_seconds}, {"peak_rss_mib", r.peak_rss_mib}});
    if (r.exit_code != 0) {
      status["exit_code"] = r.exit_code;
      status["failed_step"] = step.name;
      status["error"] = concat(step.name, ": ", r.describe());
      ok = false;
      break;
    }
  }
  json figures = json::object();
  if (ok) {
    try {
      figures = read_figures(task.run, out);
    } catch (const Error& e) {
      log.line(concat("colonray study: reading the figures: ", e.what()));
      status["exit_code"] = kExitFailure;
      status["failed_step"] = "figures";
      status["error"] = e.what();
      ok = false;
    }
  }
  if (!plan.keep_volumes) fs::remove_all(out / "input", ec);
  status["status"] = ok ? "ok" : "failed";
  status["steps"] = steps;
  status["figures"] = figures;
  status["wall_s"] = total.seconds();
  status["cpu_s"] = cpu;
  status["peak_rss_mib"] = peak;
  status["finished"] = utc_now();
  log.line(concat("# task ", task.id, ": ", ok ? "ok" : "FAILED", ", finished ", utc_now()));
  write_json_file(out / "status.json", status);
  transaction.commit();
  return ok;
}

}  // namespace colonray::study
