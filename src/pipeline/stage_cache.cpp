#include "src/pipeline/stage_cache.h"

#include "src/core/errors.h"

namespace colonray {

namespace {
thread_local StageCache::NestedTimer* innermost_timer = nullptr;
}  // namespace

StageCache::NestedTimer::NestedTimer() : parent_(innermost_timer) { innermost_timer = this; }

StageCache::NestedTimer::~NestedTimer() {
  innermost_timer = parent_;
  if (parent_) parent_->children_seconds_ += watch_.seconds();
}

std::shared_ptr<const void> StageCache::find(const std::string& key, std::type_index type) {
  std::lock_guard lock(mutex_);
  const auto it = results_.find(key);
  if (it == results_.end()) return nullptr;
  if (it->second.type != type) {
    throw InternalError(concat("stage cache: the key \"", key, "\" holds a ", it->second.type.name(), " but a ",
                               type.name(), " was asked for; two stages share a key"));
  }
  it->second.last_use = ++clock_;
  return it->second.value;
}

void StageCache::store(const std::string& key, std::shared_ptr<const void> value, std::type_index type) {
  std::lock_guard lock(mutex_);
  results_.insert_or_assign(key, Entry{std::move(value), type, ++clock_});
  evict();
}

void StageCache::evict() {
  while (results_.size() > capacity_) {
    auto oldest = results_.begin();
    for (auto it = results_.begin(); it != results_.end(); ++it) {
      if (it->second.last_use < oldest->second.last_use) oldest = it;
    }
    results_.erase(oldest);
  }
}

void StageCache::set_capacity(std::size_t results) {
  if (results == 0) throw InvalidInput("stage cache: the capacity must be at least one result");
  std::lock_guard lock(mutex_);
  capacity_ = results;
  evict();
}

std::size_t StageCache::capacity() const {
  std::lock_guard lock(mutex_);
  return capacity_;
}

std::size_t StageCache::size() const {
  std::lock_guard lock(mutex_);
  return results_.size();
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
