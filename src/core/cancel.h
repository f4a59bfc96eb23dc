// Cooperative cancellation of long work (the Python module's Ctrl-C, docs/python.md).
//
// A front end owns a CancelFlag and hands a pointer to the work; the work polls it at
// points where stopping leaves nothing half-written that anyone keeps (the renderer
// once a tile: the film is discarded) and throws Interrupted. Polling is one relaxed
// atomic load, cheap enough for a per-tile check. Nothing here touches signals: the
// front end decides when to request.
#pragma once

#include <atomic>
#include <string>

#include "src/core/errors.h"

namespace colonray {

// The work stopped because its front end asked it to (not bad input, not a bug).
class Interrupted : public Error {
 public:
  using Error::Error;
};

class CancelFlag {
 public:
  void request() { requested_.store(true, std::memory_order_relaxed); }
  void reset() { requested_.store(false, std::memory_order_relaxed); }
  bool requested() const { return requested_.load(std::memory_order_relaxed); }
  // Throws Interrupted("<what> interrupted") when cancellation was requested.
  void throw_if_requested(const char* what) const {
    if (requested()) throw Interrupted(std::string(what) + " interrupted");
  }

 private:
  std::atomic<bool> requested_{false};
};

}  // namespace colonray
