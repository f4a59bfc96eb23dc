// Thread-count control. Options carry the thread count explicitly (no global
// options); the command line creates one ThreadLimit for the whole run.
#pragma once

#include <memory>
#include <utility>

#include <tbb/global_control.h>
#include <tbb/task_arena.h>

namespace colonray {

// Number of hardware threads TBB would use by default.
int hardware_threads();

// Limits TBB to `threads` worker threads while alive; threads <= 0 means no limit.
// run() executes work in an arena of exactly `threads` slots, so `--threads 2` really
// runs two threads even where the hardware has one (results must not depend on it).
class ThreadLimit {
 public:
  explicit ThreadLimit(int threads);
  ~ThreadLimit();
  ThreadLimit(const ThreadLimit&) = delete;
  ThreadLimit& operator=(const ThreadLimit&) = delete;

  template <typename F>
  auto run(F&& work) {
    if (!arena_) return work();
    return arena_->execute(std::forward<F>(work));
  }

 private:
  std::unique_ptr<tbb::global_control> control_;
  std::unique_ptr<tbb::task_arena> arena_;
};

}  // namespace colonray
