// Thread-count control. Options carry the thread count explicitly (no global
// options); the command line creates one ThreadLimit for the whole run.
#pragma once

#include <memory>

#include <tbb/global_control.h>

namespace colonray {

// Number of hardware threads TBB would use by default.
int hardware_threads();

// Limits TBB to `threads` worker threads while alive; threads <= 0 means no limit.
class ThreadLimit {
 public:
  explicit ThreadLimit(int threads);
  ~ThreadLimit();
  ThreadLimit(const ThreadLimit&) = delete;
  ThreadLimit& operator=(const ThreadLimit&) = delete;

 private:
  std::unique_ptr<tbb::global_control> control_;
};

}  // namespace colonray
