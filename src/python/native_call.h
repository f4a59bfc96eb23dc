// Native work called from Python: off the interpreter, with the GIL released, and
// interruptible by Ctrl-C (docs/python.md, "Threads, the GIL and Ctrl-C").
//
// Python runs its signal handlers only on the main thread and only between bytecodes,
// so a render running on the calling thread would hold off a Ctrl-C until it ends. The
// work therefore runs on a worker thread while the calling thread waits with the GIL
// released, taking it back every 50 ms to let Python run pending signal handlers. When a
// handler raises (KeyboardInterrupt from SIGINT), the work's CancelFlag is requested,
// the work stops at its next poll (a render: the next tile) or runs to its end (stages
// that do not poll), its result is dropped and the Python exception is raised.
#pragma once

#include <future>
#include <optional>
#include <thread>
#include <utility>

#include <pybind11/pybind11.h>

#include "src/core/cancel.h"
#include "src/core/parallel.h"

namespace colonray::python {

// The exception a pending Python signal handler raised (KeyboardInterrupt), if any.
// Takes the GIL; call it without holding it.
std::optional<pybind11::error_already_set> take_python_signal();

// Runs work() (no Python objects inside!) on a worker thread limited to `threads` TBB
// threads (0: all), as described above, and returns its result or rethrows its
// exception. `cancel` is reset before the work starts.
template <typename F>
auto call_native(CancelFlag& cancel, int threads, F work) -> decltype(work()) {
  using Result = decltype(work());
  cancel.reset();
  std::packaged_task<Result()> task([threads, work = std::move(work)]() mutable -> Result {
    ThreadLimit limit(threads);
    return limit.run(work);
  });
  std::future<Result> done = task.get_future();
  std::optional<pybind11::error_already_set> interrupt;
  {
    pybind11::gil_scoped_release release;
    std::thread worker(std::move(task));
    while (done.wait_for(std::chrono::milliseconds(50)) != std::future_status::ready) {
      if (!interrupt) {
        interrupt = take_python_signal();
        if (interrupt) cancel.request();
      }
    }
    worker.join();
  }
  if (interrupt) throw *interrupt;  // the work's result or its Interrupted is dropped
  return done.get();
}

}  // namespace colonray::python
