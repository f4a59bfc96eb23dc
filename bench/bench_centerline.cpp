// Centerline extraction (features/centerline.h) on the default (256 x 256 x 200) and full
// (512 x 512 x 450) phantoms, on all threads and on one. The phantom is generated once per
// size, outside the timed loop. Counters: the seconds of each stage, the lumen voxels,
// the path length and the deviation from the truth centerline (RMS and max both ways,
// mm, leaving out 20 mm at each truth end; centerline_deviation in centerline.h).
#include <benchmark/benchmark.h>

#include <map>
#include <memory>
#include <string>
#include <vector>

#include "features/centerline.h"
#include "src/core/parallel.h"
#include "src/core/progress.h"
#include "src/phantom/phantom.h"

namespace colonray {
namespace {

constexpr double kEndMarginMm = 20.0;

// One phantom per size for the whole run (generation takes longer than extraction).
const Phantom& phantom(PhantomSize size) {
  static std::map<PhantomSize, std::unique_ptr<Phantom>> cache;
  auto& slot = cache[size];
  if (!slot) {
    PhantomParams params;
    params.size = size;
    slot = std::make_unique<Phantom>(make_phantom(params));
  }
  return *slot;
}

void extract(benchmark::State& state, PhantomSize size) {
  const Phantom& ph = phantom(size);
  const int threads = static_cast<int>(state.range(0));
  const ThreadLimit limit(threads);
  Timings timings;
  CenterlineStats stats;
  Centerline c;
  for (auto _ : state) {
    c = extract_centerline(ph.volume, {}, &timings, &stats);
    benchmark::DoNotOptimize(c.points.data());
  }
  for (const Timings::Entry& e : timings.entries()) {
    state.counters[e.stage + " s"] += e.seconds / static_cast<double>(state.iterations());
  }
  std::vector<glm::dvec3> truth;
  for (const CenterlinePoint& p : ph.truth.centerline) truth.push_back(p.position);
  const PolylineDeviation d = centerline_deviation(c.positions(), truth, kEndMarginMm);
  state.counters["lumen voxels"] = static_cast<double>(stats.lumen_voxels);
  state.counters["length mm"] = c.length_mm();
  state.counters["truth length mm"] = ph.truth.centerline.back().arc_length_mm;
  state.counters["RMS to truth mm"] = d.rms_to_reference;
  state.counters["RMS truth to path mm"] = d.rms_to_centerline;
  state.counters["max to truth mm"] = d.max_to_reference;
  state.counters["max truth to path mm"] = d.max_to_centerline;
  state.SetLabel(threads > 0 ? std::to_string(threads) + " thread(s)" : "all threads");
}

void BM_CenterlineDefault(benchmark::State& state) { extract(state, PhantomSize::kDefault); }
void BM_CenterlineFull(benchmark::State& state) { extract(state, PhantomSize::kFull); }

// Arg: thread limit (0 = all hardware threads).
BENCHMARK(BM_CenterlineDefault)->Arg(0)->Arg(1)->Unit(benchmark::kSecond)->Iterations(3)->UseRealTime();
BENCHMARK(BM_CenterlineFull)->Arg(0)->Unit(benchmark::kSecond)->Iterations(1)->UseRealTime();

}  // namespace
}  // namespace colonray

BENCHMARK_MAIN();
