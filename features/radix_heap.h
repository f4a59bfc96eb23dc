// Internal to colonray_features (the centerline's Dijkstra, features/lumen_graph.cpp).
#pragma once

#include <algorithm>
#include <array>
#include <cstdint>
#include <cstring>
#include <utility>
#include <vector>

#include "src/core/check.h"

namespace colonray::centerline_detail {

// A monotone priority queue for Dijkstra (a radix heap, Ahuja, Mehlhorn, Orlin & Tarjan
// 1990): keys are non-negative doubles, whose bit patterns order like the values, and
// no key pushed is smaller than the last one popped. An entry sits in the bucket of the
// highest bit in which its key differs from the last popped key, so a pop only
// redistributes one bucket into lower ones: amortised O(64) bit work per entry against
// a binary heap's O(log n) cache-missing sifts. std::priority_queue was 2-3 times slower
// here. Equal keys pop in the reverse order of their pushes: deterministic, since the
// pushes are.
class RadixHeap {
 public:
  using Entry = std::pair<std::uint64_t, std::uint32_t>;  // key bits, node
  static std::uint64_t key_of(double d) {
    std::uint64_t k;
    std::memcpy(&k, &d, sizeof k);
    return k;
  }
  static double value_of(std::uint64_t k) {
    double d;
    std::memcpy(&d, &k, sizeof d);
    return d;
  }
  bool empty() const { return size_ == 0; }
  void push(double d, std::uint32_t node) {
    const std::uint64_t k = key_of(d);
    DCHECK(k >= last_, "radix heap: key below the last popped one");
    buckets_[bucket(k)].push_back({k, node});
    ++size_;
  }
  Entry pop() {
    DCHECK(size_ > 0);
    if (buckets_[0].empty()) {
      std::size_t i = 1;
      while (buckets_[i].empty()) ++i;
      std::uint64_t smallest = buckets_[i].front().first;
      for (const Entry& e : buckets_[i]) smallest = std::min(smallest, e.first);
      last_ = smallest;
      for (const Entry& e : buckets_[i]) buckets_[bucket(e.first)].push_back(e);
      buckets_[i].clear();
    }
    const Entry e = buckets_[0].back();
    buckets_[0].pop_back();
    --size_;
    return e;
  }

 private:
  std::size_t bucket(std::uint64_t k) const {
    return k == last_ ? 0 : 64 - static_cast<std::size_t>(__builtin_clzll(k ^ last_));
  }
  std::array<std::vector<Entry>, 65> buckets_;
  std::uint64_t last_ = 0;
  std::size_t size_ = 0;
};

}  // namespace colonray::centerline_detail
