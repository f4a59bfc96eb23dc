#include "src/core/parallel.h"

#include <tbb/global_control.h>
#include <tbb/info.h>

namespace colonray {

int hardware_threads() { return tbb::info::default_concurrency(); }

ThreadLimit::ThreadLimit(int threads) {
  if (threads > 0) {
    control_ = std::make_unique<tbb::global_control>(
        tbb::global_control::max_allowed_parallelism, static_cast<std::size_t>(threads));
    arena_ = std::make_unique<tbb::task_arena>(threads);
  }
}

ThreadLimit::~ThreadLimit() = default;

}  // namespace colonray
