// Generation time of the built-in phantom: the default size (256 x 256 x 200) and the
// full size (512 x 512 x 450), with the default blur and noise, on all threads and on one.
// Counters: voxels per second and the seconds of each stage (layout, tube index, voxels).
#include <benchmark/benchmark.h>

#include <string>

#include "src/core/parallel.h"
#include "src/core/progress.h"
#include "src/phantom/phantom.h"

namespace colonray {
namespace {

void generate(benchmark::State& state, PhantomSize size) {
  PhantomParams params;
  params.size = size;
  const int threads = static_cast<int>(state.range(0));
  const ThreadLimit limit(threads);
  std::size_t voxels = 0;
  Timings timings;
  for (auto _ : state) {
    Phantom phantom = make_phantom(params, nullptr, &timings);
    voxels = phantom.volume.size();
    benchmark::DoNotOptimize(phantom.volume.samples().data());
  }
  state.counters["voxels/s"] =
      benchmark::Counter(static_cast<double>(voxels) * static_cast<double>(state.iterations()),
                         benchmark::Counter::kIsRate);
  for (const Timings::Entry& e : timings.entries()) {
    state.counters[e.stage + " s"] += e.seconds / static_cast<double>(state.iterations());
  }
  state.SetLabel(threads > 0 ? std::to_string(threads) + " thread(s)" : "all threads");
}

void BM_PhantomDefault(benchmark::State& state) {
  generate(state, PhantomSize::kDefault);
}
void BM_PhantomFull(benchmark::State& state) {
  generate(state, PhantomSize::kFull);
}

// Arg: thread limit (0 = all hardware threads).
BENCHMARK(BM_PhantomDefault)
    ->Arg(0)
    ->Arg(1)
    ->Unit(benchmark::kSecond)
    ->Iterations(3)
    ->UseRealTime();
BENCHMARK(BM_PhantomFull)->Arg(0)->Unit(benchmark::kSecond)->Iterations(1)->UseRealTime();

}  // namespace
}  // namespace colonray

BENCHMARK_MAIN();
