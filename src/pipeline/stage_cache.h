// Results of expensive pipeline stages, keyed by everything they depend on.
//
// A stage's key spells out its parameters and the keys of its inputs, so two scenes
// that differ only in, say, AO settings share the volume, the mesh and the BVH (an
// AO experiment does not rebuild the mesh), and a stage a scene does not need is never
// run. The cache lives as long as the command (a sweep or a fly-through reuses it
// across renders), holding at most capacity() results: when a long sweep stores more,
// the least recently used are dropped (a caller that still holds one keeps it alive).
// Results are stored with their type and handed back only as that type. Thread-safe.
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <string_view>
#include <typeindex>
#include <vector>

#include "src/core/progress.h"

namespace colonray {

class StageCache {
 public:
  struct Run {
    std::string stage;  // e.g. "marching cubes"
    std::string key;    // the stage's full key
    double seconds = 0.0;
    bool reused = false;
  };

  // Results kept by default: a render needs about ten stages, a sweep row adds a few.
  static constexpr std::size_t kDefaultCapacity = 64;

  // The cached result for `key`, or compute() run now and cached. Throws InternalError
  // if `key` holds a result of another type (two stages with one key). Records the run in
  // runs() and, when `timings` is given, the stage time there ("reused" when cached).
  // Times are exclusive: a stage computed inside another's compute() (the mesh pulling
  // the volume) is subtracted from the outer stage, so the summary adds up.
  template <typename T>
  std::shared_ptr<const T> get(std::string_view stage, const std::string& key,
                               const std::function<std::shared_ptr<const T>()>& compute,
                               Timings* timings) {
    if (std::shared_ptr<const void> hit = find(key, typeid(T))) {
      record({std::string(stage), key, 0.0, true}, timings);
      return std::static_pointer_cast<const T>(hit);
    }
    const NestedTimer timer;
    std::shared_ptr<const T> result = compute();
    record({std::string(stage), key, timer.exclusive_seconds(), false}, timings);
    store(key, result, typeid(T));
    return result;
  }

  // At most `results` results are kept (>= 1); the least recently used go first.
  void set_capacity(std::size_t results);
  std::size_t capacity() const;
  // Results held now.
  std::size_t size() const;

  std::vector<Run> runs() const;
  // How many times `stage` was computed (not reused).
  int computed(std::string_view stage) const;
  // How many times `stage` was asked for, computed or reused.
  int requested(std::string_view stage) const;
  void clear();

  // Measures a stage and, on destruction, charges its whole duration to the stage that
  // encloses it on this thread (if any), so each stage reports only its own time.
  class NestedTimer {
   public:
    NestedTimer();
    ~NestedTimer();
    NestedTimer(const NestedTimer&) = delete;
    NestedTimer& operator=(const NestedTimer&) = delete;
    double exclusive_seconds() const { return watch_.seconds() - children_seconds_; }

   private:
    Stopwatch watch_;
    double children_seconds_ = 0.0;
    NestedTimer* parent_;
  };

 private:
  struct Entry {
    std::shared_ptr<const void> value;
    std::type_index type;
    std::uint64_t last_use = 0;
  };
  std::shared_ptr<const void> find(const std::string& key, std::type_index type);
  void store(const std::string& key, std::shared_ptr<const void> value, std::type_index type);
  void record(Run run, Timings* timings);
  // Drops least recently used entries down to capacity_ (mutex_ held).
  void evict();

  mutable std::mutex mutex_;
  std::map<std::string, Entry> results_;
  std::size_t capacity_ = kDefaultCapacity;
  std::uint64_t clock_ = 0;
  std::vector<Run> runs_;
};

}  // namespace colonray
