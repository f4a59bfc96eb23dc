#include "src/pipeline/stage_cache.h"

namespace colonray {

namespace {
thread_local StageCache::NestedTimer* innermost_timer = nullptr;
}  // namespace

StageCache::NestedTimer::NestedTimer() : parent_(innermost_timer) { innermost_timer = this; }

StageCache::NestedTimer::~NestedTimer() {
  innermost_timer = parent_;
  if (parent_) parent_->children_seconds_ += watch_.seconds();
}

std::shared_ptr<const void> StageCache::find(const std::string& key) const {
  std::lock_guard lock(mutex_);
  const auto it = results_.find(key);
  return it == results_.end() ? nullptr : it->second;
}

void StageCache::store(const std::string& key, std::shared_ptr<const void> value) {
  std::lock_guard lock(mutex_);
  results_[key] = std::move(value);
}

void StageCache::record(Run run, Timings* timings) {
  if (timings) timings->add(run.stage, run.seconds, run.reused ? "reused" : "");
  std::lock_guard lock(mutex_);
  runs_.push_back(std::move(run));
}

std::vector<StageCache::Run> StageCache::runs() const {
  std::lock_guard lock(mutex_);
  return runs_;
}

int StageCache::computed(std::string_view stage) const {
  std::lock_guard lock(mutex_);
  int n = 0;
  for (const Run& r : runs_) n += (r.stage == stage && !r.reused) ? 1 : 0;
  return n;
}

int StageCache::requested(std::string_view stage) const {
  std::lock_guard lock(mutex_);
  int n = 0;
  for (const Run& r : runs_) n += r.stage == stage ? 1 : 0;
  return n;
}

void StageCache::clear() {
  std::lock_guard lock(mutex_);
  results_.clear();
  runs_.clear();
}

}  // namespace colonray
