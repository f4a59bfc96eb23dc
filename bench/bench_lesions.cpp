// Flat-lesion dilation, contrast clusters and candidates on the full phantom (512 x 512 x
// 450, 0.7 x 0.7 x 1.0 mm), stage by stage and as one chain, with the peak resident set
// size of the process (getrusage; it includes the phantom itself).
//
//   bench_lesions [benchmark flags]        the benchmarks (the phantom is made once, ~15 s)
//   bench_lesions --table [--sizes small,default] [--seeds N] [--radius MM]
//                                          the evaluation table: per phantom size and seed
//                                          1..N, contrast-covered flat lesions found and
//                                          false positives of both candidate kinds, then
//                                          the totals (sensitivity, FP per scan); exit
#include <benchmark/benchmark.h>
#include <sys/resource.h>

#include <cstdio>
#include <cstring>
#include <iostream>
#include <memory>
#include <string>
#include <vector>

#include "features/candidates.h"
#include "features/contrast_clusters.h"
#include "features/dilation.h"
#include "features/evaluation.h"
#include "features/masked_filter.h"
#include "features/wall_masks.h"
#include "meshing/marching_cubes.h"
#include "src/core/errors.h"
#include "src/core/progress.h"
#include "src/phantom/phantom.h"

namespace colonray {
namespace {

double peak_rss_mb() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return static_cast<double>(usage.ru_maxrss) / 1024.0;  // ru_maxrss is in KiB on Linux
}

// The full phantom and its masks, made on first use.
struct Fixture {
  Phantom phantom;
  WallMasks masks;
  ContrastClusters clusters;
  double rss_after_phantom_mb = 0.0;
};

Fixture& fixture() {
  static std::unique_ptr<Fixture> f = [] {
    auto out = std::make_unique<Fixture>();
    PhantomParams p;
    p.size = PhantomSize::kFull;
    out->phantom = make_phantom(p);
    out->rss_after_phantom_mb = peak_rss_mb();
    out->masks = layered_wall_masks(out->phantom.volume);
    out->clusters = find_contrast_clusters(out->phantom.volume, out->masks);
    return out;
  }();
  return *f;
}

void report_memory(benchmark::State& state) {
  state.counters["peak_rss_MB"] = peak_rss_mb();
  state.counters["phantom_rss_MB"] = fixture().rss_after_phantom_mb;
}

void BM_WallMasks(benchmark::State& state) {
  const Volume& v = fixture().phantom.volume;
  std::size_t wall = 0;
  for (auto _ : state) {
    const WallMasks m = layered_wall_masks(v);
    wall = m.wall_voxels();
    benchmark::DoNotOptimize(m.layer.data());
  }
  state.counters["wall_voxels"] = static_cast<double>(wall);
  report_memory(state);
}

void BM_MaskedMeanFilter(benchmark::State& state) {
  const Fixture& f = fixture();
  for (auto _ : state) {
    const Volume out = masked_wall_filter(f.phantom.volume, f.masks, {});
    benchmark::DoNotOptimize(out.samples().data());
  }
  state.counters["wall_voxels/s"] =
      benchmark::Counter(static_cast<double>(f.masks.wall_voxels()), benchmark::Counter::kIsIterationInvariantRate);
  report_memory(state);
}

void BM_ContrastClusters(benchmark::State& state) {
  const Fixture& f = fixture();
  std::size_t kept = 0;
  for (auto _ : state) {
    const ContrastClusters c = find_contrast_clusters(f.phantom.volume, f.masks);
    kept = c.clusters.size();
  }
  state.counters["clusters"] = static_cast<double>(kept);
  report_memory(state);
}

void BM_DilateLesions(benchmark::State& state) {
  const Fixture& f = fixture();
  DilationReport r;
  for (auto _ : state) {
    const Volume out = dilate_lesions(f.phantom.volume, f.masks, {}, &r);
    benchmark::DoNotOptimize(out.samples().data());
  }
  state.counters["seeds"] = static_cast<double>(r.seed_voxels);
  report_memory(state);
}

void BM_DilatedSurface(benchmark::State& state) {
  const Fixture& f = fixture();
  const Volume dilated = dilate_clusters(f.phantom.volume, f.clusters);
  std::size_t faces = 0, displaced = 0;
  for (auto _ : state) {
    DilatedSurface s = extract_dilated_surface(f.phantom.volume, dilated, -650.0f);
    assign_contrast_properties(s.mesh, f.clusters);
    faces = s.mesh.n_faces();
    displaced = s.displacement.displaced;
  }
  state.counters["faces"] = static_cast<double>(faces);
  state.counters["displaced_vertices"] = static_cast<double>(displaced);
  report_memory(state);
}

void BM_Candidates(benchmark::State& state) {
  const Fixture& f = fixture();
  std::size_t n = 0;
  for (auto _ : state) {
    n = candidates_from_clusters(f.phantom.volume, f.masks, f.clusters).size();
  }
  state.counters["candidates"] = static_cast<double>(n);
  report_memory(state);
}

// Everything a "surface from the dilated volume" scene and `colonray candidates` need:
// masks, masked filter and flat-lesion dilation (§6.4.2), contrast clusters and their
// dilation (§6.5), re-extraction with displacement and contrast properties, candidates.
void BM_WholeChain(benchmark::State& state) {
  const Volume& v = fixture().phantom.volume;
  Timings timings;
  for (auto _ : state) {
    Stopwatch w;
    const WallMasks masks = layered_wall_masks(v);
    timings.add("masks", w.seconds());
    w.restart();
    const Volume flat = dilate_lesions(v, masks);
    timings.add("filter + flat-lesion dilation", w.seconds());
    w.restart();
    const ContrastClusters clusters = find_contrast_clusters(v, masks);
    timings.add("contrast clusters", w.seconds());
    w.restart();
    const Volume dilated = dilate_clusters(v, clusters);
    timings.add("contrast dilation", w.seconds());
    w.restart();
    DilatedSurface s = extract_dilated_surface(v, dilated, -650.0f);
    assign_contrast_properties(s.mesh, clusters);
    timings.add("re-extraction + displacement + colour", w.seconds());
    w.restart();
    const auto c = candidates_from_clusters(v, masks, clusters);
    timings.add("candidates", w.seconds());
    benchmark::DoNotOptimize(c.data());
    benchmark::DoNotOptimize(flat.samples().data());
  }
  for (const Timings::Entry& e : timings.entries()) {
    state.counters[e.stage + " s"] += e.seconds / static_cast<double>(state.iterations());
  }
  report_memory(state);
}

BENCHMARK(BM_WallMasks)->Unit(benchmark::kMillisecond)->Iterations(3)->UseRealTime();
BENCHMARK(BM_MaskedMeanFilter)->Unit(benchmark::kMillisecond)->Iterations(3)->UseRealTime();
BENCHMARK(BM_ContrastClusters)->Unit(benchmark::kMillisecond)->Iterations(3)->UseRealTime();
BENCHMARK(BM_DilateLesions)->Unit(benchmark::kMillisecond)->Iterations(2)->UseRealTime();
BENCHMARK(BM_DilatedSurface)->Unit(benchmark::kMillisecond)->Iterations(2)->UseRealTime();
BENCHMARK(BM_Candidates)->Unit(benchmark::kMillisecond)->Iterations(3)->UseRealTime();
BENCHMARK(BM_WholeChain)->Unit(benchmark::kMillisecond)->Iterations(2)->UseRealTime();

// ---- the evaluation table ----------------------------------------------------------------

struct TableOptions {
  std::vector<PhantomSize> sizes{PhantomSize::kSmall, PhantomSize::kDefault};
  int seeds = 5;
  double radius_mm = 10.0;
};

std::string percent(const Sensitivity& s) {
  const std::optional<double> v = s.value();
  return v ? concat(s.found, "/", s.lesions, " (", static_cast<int>(100.0 * *v + 0.5), " %)") : "-";
}

int print_table(const TableOptions& options) {
  using K = CandidateKind;
  std::printf("| phantom | seed | contrast flat lesions | contrast-cluster found | contrast-cluster FP "
              "| contrast-elevated found | contrast-elevated FP | FP causes (cluster) | seconds |\n");
  std::printf("|---|---|---|---|---|---|---|---|---|\n");
  std::vector<std::pair<PhantomSize, EvaluationResult>> totals;
  for (const PhantomSize size : options.sizes) {
    std::vector<EvaluationResult> results;
    for (int seed = 1; seed <= options.seeds; ++seed) {
      PhantomParams p;
      p.size = size;
      p.seed = static_cast<std::uint64_t>(seed);
      const Phantom phantom = make_phantom(p);
      Stopwatch w;
      CandidateParams cp;
      cp.elevation.gravity = gravity_direction(p.position);
      const std::vector<Candidate> cands = find_candidates(phantom.volume, cp);
      const double seconds = w.seconds();
      const EvaluationResult r = evaluate(
          cands, evaluation_truth_from_json(truth_to_json(phantom.truth)), options.radius_mm);
      const DetectorEvaluation& c = r.detector(K::kContrastCluster);
      const DetectorEvaluation& e = r.detector(K::kContrastElevated);
      std::string causes;
      for (const auto& [cause, n] : c.false_positives_by_distractor) {
        causes += concat(causes.empty() ? "" : ", ", cause, " ", n);
      }
      std::printf("| %s | %d | %zu | %zu | %zu | %zu | %zu | %s | %.2f |\n",
                  std::string(phantom_size_name(size)).c_str(), seed, c.contrast_flat.lesions,
                  c.contrast_flat.found, c.false_positives, e.contrast_flat.found,
                  e.false_positives, causes.empty() ? "-" : causes.c_str(), seconds);
      std::fflush(stdout);
      results.push_back(r);
    }
    totals.emplace_back(size, merge_evaluations(results));
  }
  std::printf("\n| phantom | scans | contrast-cluster sensitivity | contrast-cluster FP/scan "
              "| contrast-elevated sensitivity | contrast-elevated FP/scan |\n");
  std::printf("|---|---|---|---|---|---|\n");
  for (const auto& [size, r] : totals) {
    std::printf("| %s | %zu | %s | %.1f | %s | %.1f |\n", std::string(phantom_size_name(size)).c_str(),
                r.scans, percent(r.detector(K::kContrastCluster).contrast_flat).c_str(),
                r.false_positives_per_scan(K::kContrastCluster),
                percent(r.detector(K::kContrastElevated).contrast_flat).c_str(),
                r.false_positives_per_scan(K::kContrastElevated));
  }
  return 0;
}

int table_main(int argc, char** argv) {
  TableOptions options;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= argc) throw InvalidInput(concat(a, " needs a value"));
      return argv[++i];
    };
    if (a == "--table") continue;
    if (a == "--sizes") {
      options.sizes.clear();
      std::string list = value();
      std::size_t start = 0;
      while (start <= list.size()) {
        const std::size_t comma = list.find(',', start);
        options.sizes.push_back(parse_phantom_size(list.substr(start, comma - start)));
        if (comma == std::string::npos) break;
        start = comma + 1;
      }
    } else if (a == "--seeds") {
      options.seeds = std::stoi(value());
    } else if (a == "--radius") {
      options.radius_mm = std::stod(value());
    } else {
      throw InvalidInput(concat("unknown option ", a, "; expected --sizes, --seeds or --radius"));
    }
  }
  return print_table(options);
}

}  // namespace
}  // namespace colonray

int main(int argc, char** argv) {
  for (int i = 1; i < argc; ++i) {
    if (std::strcmp(argv[i], "--table") == 0) {
      try {
        return colonray::table_main(argc, argv);
      } catch (const std::exception& e) {
        std::cerr << "bench_lesions: " << e.what() << "\n";
        return 2;
      }
    }
  }
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
