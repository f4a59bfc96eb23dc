#include "src/pipeline/stage_cache.h"

#include <atomic>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

namespace colonray {
namespace {

std::function<std::shared_ptr<const int>()> value(int v, int* calls) {
  return [v, calls] {
    ++*calls;
    return std::make_shared<const int>(v);
  };
}

TEST(StageCache, ComputesOncePerKeyAndReusesTheSameObject) {
  StageCache cache;
  int calls = 0;
  const auto a = cache.get<int>("volume", "volume seed=1", value(1, &calls), nullptr);
  const auto b = cache.get<int>("volume", "volume seed=1", value(99, &calls), nullptr);
  EXPECT_EQ(calls, 1);
  EXPECT_EQ(*b, 1) << "a cached key must not run compute() again";
  EXPECT_EQ(a.get(), b.get());
  const auto c = cache.get<int>("volume", "volume seed=2", value(2, &calls), nullptr);
  EXPECT_EQ(calls, 2);
  EXPECT_EQ(*c, 2);
  EXPECT_EQ(cache.computed("volume"), 2);
  EXPECT_EQ(cache.requested("volume"), 3);
  EXPECT_EQ(cache.computed("mesh"), 0);
  const std::vector<StageCache::Run> runs = cache.runs();
  ASSERT_EQ(runs.size(), 3u);
  EXPECT_EQ(runs[0].key, "volume seed=1");
  EXPECT_FALSE(runs[0].reused);
  EXPECT_TRUE(runs[1].reused);
  EXPECT_EQ(runs[1].seconds, 0.0);
  EXPECT_FALSE(runs[2].reused);
}

TEST(StageCache, ClearForgetsResultsAndRuns) {
  StageCache cache;
  int calls = 0;
  (void)cache.get<int>("volume", "k", value(1, &calls), nullptr);
  cache.clear();
  EXPECT_TRUE(cache.runs().empty());
  EXPECT_EQ(cache.requested("volume"), 0);
  (void)cache.get<int>("volume", "k", value(1, &calls), nullptr);
  EXPECT_EQ(calls, 2);
}

TEST(StageCache, TimingsNoteReusedStages) {
  StageCache cache;
  Timings timings;
  int calls = 0;
  (void)cache.get<int>("marching cubes", "mc", value(1, &calls), &timings);
  (void)cache.get<int>("marching cubes", "mc", value(1, &calls), &timings);
  const std::vector<Timings::Entry> e = timings.entries();
  ASSERT_EQ(e.size(), 2u);
  EXPECT_EQ(e[0].stage, "marching cubes");
  EXPECT_EQ(e[1].note, "reused");
}

// A stage computed inside another's compute() is charged to itself, not to the outer
// one: the exclusive times of the two add up to at most the outer stage's whole time.
TEST(StageCache, NestedStagesReportExclusiveTimes) {
  StageCache cache;
  Stopwatch whole;
  auto busy = [](int n) {
    volatile double x = 0.0;
    for (int i = 0; i < n; ++i) x = x + 1e-9 * i;
    return x;
  };
  (void)cache.get<int>(
      "mesh", "mesh",
      [&]() -> std::shared_ptr<const int> {
        busy(200000);
        (void)cache.get<int>("volume", "volume", [&]() -> std::shared_ptr<const int> {
          busy(2000000);
          return std::make_shared<const int>(1);
        }, nullptr);
        return std::make_shared<const int>(2);
      },
      nullptr);
  const double total = whole.seconds();
  const std::vector<StageCache::Run> runs = cache.runs();
  ASSERT_EQ(runs.size(), 2u);
  EXPECT_EQ(runs[0].stage, "volume");  // recorded when it finished
  EXPECT_EQ(runs[1].stage, "mesh");
  EXPECT_GE(runs[0].seconds, 0.0);
  EXPECT_GE(runs[1].seconds, 0.0);
  EXPECT_LE(runs[0].seconds + runs[1].seconds, total * (1.0 + 1e-9) + 1e-9)
      << "inner " << runs[0].seconds << " s, outer " << runs[1].seconds << " s, whole " << total << " s";
}

TEST(StageCache, ConcurrentRequestsForOneKeyGiveOneValue) {
  StageCache cache;
  std::atomic<int> calls{0};
  std::vector<std::shared_ptr<const int>> got(8);
  std::vector<std::thread> threads;
  for (int t = 0; t < 8; ++t) {
    threads.emplace_back([&, t] {
      got[static_cast<std::size_t>(t)] = cache.get<int>("volume", "k", [&]() -> std::shared_ptr<const int> {
        ++calls;
        return std::make_shared<const int>(7);
      }, nullptr);
    });
  }
  for (std::thread& t : threads) t.join();
  for (const auto& g : got) {
    ASSERT_NE(g, nullptr);
    EXPECT_EQ(*g, 7);
  }
  EXPECT_GE(calls.load(), 1);
  EXPECT_EQ(cache.requested("volume"), 8);
}

}  // namespace
}  // namespace colonray
