// Progress lines and timing summaries for long work.
//
// Progress draws one self-overwriting line on stderr ("marching cubes  42%  1.3 s,
// about 1.8 s left") only when stderr is a terminal, so logs and CI output stay clean.
// It is safe to call advance() from many threads. Timings collects named stage times
// and prints the summary every command ends with.
#pragma once

#include <atomic>
#include <chrono>
#include <cstddef>
#include <mutex>
#include <ostream>
#include <string>
#include <vector>

namespace colonray {

// True when stderr is an interactive terminal.
bool stderr_is_terminal();

class Progress {
 public:
  // `total` units of work; `enabled` defaults to stderr_is_terminal().
  Progress(std::string label, std::size_t total);
  Progress(std::string label, std::size_t total, bool enabled);
  ~Progress();
  Progress(const Progress&) = delete;
  Progress& operator=(const Progress&) = delete;

  // Adds `n` finished units; redraws at most ten times a second.
  void advance(std::size_t n = 1);
  // Draws the final 100% line and ends it with a newline (called by the destructor).
  void finish();

 private:
  void draw(std::size_t done, bool final_line);

  std::string label_;
  std::size_t total_;
  bool enabled_;
  bool finished_ = false;
  std::atomic<std::size_t> done_{0};
  std::atomic<long long> next_draw_ns_{0};
  std::mutex draw_mutex_;
  std::chrono::steady_clock::time_point start_;
};

// CPU seconds the process has used so far, all threads (CLOCK_PROCESS_CPUTIME_ID): the
// difference around a parallel stage is its CPU time, beside the Stopwatch's wall time.
double process_cpu_seconds();

// Wall-clock seconds since construction.
class Stopwatch {
 public:
  Stopwatch() : start_(std::chrono::steady_clock::now()) {}
  double seconds() const {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  }
  void restart() { start_ = std::chrono::steady_clock::now(); }

 private:
  std::chrono::steady_clock::time_point start_;
};

// Named stage durations in the order they were recorded; thread-safe.
class Timings {
 public:
  struct Entry {
    std::string stage;
    double seconds = 0.0;
    std::string note;  // e.g. "reused" or "1.2 M triangles"
  };
  void add(std::string stage, double seconds, std::string note = {});
  std::vector<Entry> entries() const;
  double total_seconds() const;
  // Entries with the same stage name merged in order of first appearance: seconds
  // summed, the note saying how many runs there were when more than one ("120 runs";
  // "1 run, 7 reused" when some entries are noted "reused" by the stage cache).
  std::vector<Entry> merged() const;
  // "timing summary" block: one line a stage, then the total; with `merge`, repeated
  // stages (the frames of a fly-through) are summed into one line.
  // `total_note`, when given, follows the total line in parentheses (the worker threads
  // and CPU seconds a command ran with).
  void print(std::ostream& out, const std::string& title = "timing", bool merge = false,
             const std::string& total_note = {}) const;

 private:
  mutable std::mutex mutex_;
  std::vector<Entry> entries_;
};

// Times a scope and adds it to `timings` on destruction.
class ScopedTiming {
 public:
  ScopedTiming(Timings& timings, std::string stage) : timings_(timings), stage_(std::move(stage)) {}
  ~ScopedTiming() { timings_.add(stage_, watch_.seconds(), note_); }
  void note(std::string text) { note_ = std::move(text); }
  ScopedTiming(const ScopedTiming&) = delete;
  ScopedTiming& operator=(const ScopedTiming&) = delete;

 private:
  Timings& timings_;
  std::string stage_;
  std::string note_;
  Stopwatch watch_;
};

}  // namespace colonray
