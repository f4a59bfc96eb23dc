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
//   bench_lesions --family [--size S] [--seeds A-B] [--spacings X*Y*Z,...] [--radius MM]
//                 [--froc FILE.csv]
//                                          the randomized phantom family (docs/lesions.md):
//                                          every seed at every spacing, both kinds with their
//                                          defaults; sensitivity with a 95 % interval, FP per
//                                          scan (mean, worst), the lesions missed with their
//                                          drawn parameters, the FROC points; exit
#include <benchmark/benchmark.h>
#include <sys/resource.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <map>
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
#include "tests/dilated_surface.h"
#include "src/core/progress.h"
#include "src/phantom/phantom.h"
#include "src/io/evaluation_json.h"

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

// ---- the phantom family ----------------------------------------------------------------

struct FamilyOptions {
  PhantomSize size = PhantomSize::kDefault;
  int seed_lo = 101, seed_hi = 120;  // the report seeds; thresholds were tuned on 1-20
  std::vector<glm::dvec3> spacings{{0.6, 0.6, 0.75}, {0.75, 0.75, 1.5}, {0.9, 0.9, 2.5}};
  double radius_mm = 10.0;
  std::string froc;
  std::string dump;  // per-cluster features (CSV), for tuning
};

// What a candidate lies on: the nearest lesion within the radius ("lesion:<kind>[:contrast]"),
// else the nearest distractor's kind, else "none".
std::string label_of(const Candidate& c, const EvaluationTruth& t, double radius) {
  std::string best = "none";
  double best_d = radius;
  for (const TruthLesion& l : t.lesions) {
    const double d = glm::length(l.center - c.center);
    if (d <= best_d) {
      best_d = d;
      best = concat("lesion:", l.kind, l.contrast ? ":contrast" : "", ":", l.id);
    }
  }
  if (best != "none") return best;
  best_d = radius;
  for (const TruthDistractor& x : t.distractors) {
    const double d = glm::length(x.center - c.center);
    if (d <= best_d) {
      best_d = d;
      best = x.kind;
    }
  }
  return best;
}

// Wilson score interval of k successes in n trials, 95 %.
std::pair<double, double> wilson95(std::size_t k, std::size_t n) {
  if (n == 0) return {0.0, 1.0};
  const double z = 1.959963984540054, nn = static_cast<double>(n), p = static_cast<double>(k) / nn;
  const double denom = 1.0 + z * z / nn;
  const double center = (p + z * z / (2.0 * nn)) / denom;
  const double half = z * std::sqrt(p * (1.0 - p) / nn + z * z / (4.0 * nn * nn)) / denom;
  return {std::max(0.0, center - half), std::min(1.0, center + half)};
}

std::string spacing_name(const glm::dvec3& s) { return concat(s.x, "x", s.y, "x", s.z); }

std::string sensitivity_with_interval(const Sensitivity& s) {
  const auto [lo, hi] = wilson95(s.found, s.lesions);
  const double v = s.lesions ? static_cast<double>(s.found) / static_cast<double>(s.lesions) : 0.0;
  char buf[96];
  std::snprintf(buf, sizeof buf, "%zu/%zu = %.1f %% [%.1f, %.1f]", s.found, s.lesions, 100.0 * v, 100.0 * lo,
                100.0 * hi);
  return buf;
}

double cpu_seconds() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return static_cast<double>(usage.ru_utime.tv_sec + usage.ru_stime.tv_sec) +
         1e-6 * static_cast<double>(usage.ru_utime.tv_usec + usage.ru_stime.tv_usec);
}

// The default operating point of a kind from candidates found with min_score = 0:
// contrast-cluster keeps every cluster, contrast-elevated the scores >= the default.
std::vector<Candidate> at_defaults(const std::vector<Candidate>& all) {
  const double min_score = CandidateParams{}.min_score;
  std::vector<Candidate> out;
  for (const Candidate& c : all)
    if (c.kind == CandidateKind::kContrastCluster || c.score >= min_score) out.push_back(c);
  return out;
}

std::string family_params_text(const std::map<std::string, double>& m) {
  std::string out;
  for (const auto& [k, v] : m) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "%s%s %.3g", out.empty() ? "" : ", ", k.c_str(), v);
    out += buf;
  }
  return out;
}

int print_family(const FamilyOptions& o) {
  using K = CandidateKind;
  Stopwatch total;
  const double cpu0 = cpu_seconds();
  std::printf("| spacing | seed | noise HU | blur mm | contrast flat | cluster found | cluster FP | elevated found | "
              "elevated FP | seconds |\n|---|---|---|---|---|---|---|---|---|---|\n");
  struct Row {
    glm::dvec3 spacing;
    int seed;
    EvaluationResult result;
  };
  std::vector<Row> rows;
  std::vector<EvaluationScan> scans;
  std::vector<std::string> missed;
  double phantom_s = 0.0, candidates_s = 0.0;
  for (const glm::dvec3& spacing : o.spacings) {
    for (int seed = o.seed_lo; seed <= o.seed_hi; ++seed) {
      PhantomParams p;
      p.size = o.size;
      p.seed = static_cast<std::uint64_t>(seed);
      p.family = true;
      p.spacing = spacing;
      Stopwatch w;
      const Phantom phantom = make_phantom(p);
      phantom_s += w.seconds();
      w.restart();
      CandidateParams cp;
      cp.elevation.gravity = gravity_direction(p.position);
      cp.min_score = 0.0;
      const std::vector<Candidate> all = find_candidates(phantom.volume, cp);
      const double seconds = w.seconds();
      candidates_s += seconds;
      const EvaluationTruth truth = evaluation_truth_from_json(truth_to_json(phantom.truth));
      const EvaluationResult r = evaluate(at_defaults(all), truth, o.radius_mm);
      scans.push_back({all, truth});
      if (!o.dump.empty()) {
        std::FILE* f = std::fopen(o.dump.c_str(), "a");
        if (!f) throw IoError(concat(o.dump, ": cannot append"));
        auto opt = [](const std::optional<double>& v) { return v ? *v : std::nan(""); };
        for (const Candidate& c : all) {
          if (c.kind != K::kContrastCluster) continue;
          const CandidateFeatures& ft = c.features;
          std::fprintf(f, "%s,%d,%s,%zu,%.2f,%.1f,%.3f,%.3f,%.3f,%.1f,%d,%zu,%.3f\n", spacing_name(spacing).c_str(), seed,
                       label_of(c, truth, o.radius_mm).c_str(), c.voxels, c.volume_mm3, c.peak_hu, opt(ft.elevation_mm),
                       opt(ft.tissue_elevation_mm), opt(ft.ring_rms_mm), opt(ft.level_angle_deg), ft.fluid_level ? 1 : 0,
                       ft.ring_inliers, elevated_score(ft, c.peak_hu, ElevationParams{}));
        }
        std::fclose(f);
      }
      const DetectorEvaluation& c = r.detector(K::kContrastCluster);
      const DetectorEvaluation& e = r.detector(K::kContrastElevated);
      std::printf("| %s | %d | %.1f | %.2f | %zu | %zu | %zu | %zu | %zu | %.2f |\n", spacing_name(spacing).c_str(),
                  seed, phantom.truth.params.noise_sigma_hu, phantom.truth.params.blur_sigma_mm,
                  c.contrast_flat.lesions, c.contrast_flat.found, c.false_positives, e.contrast_flat.found,
                  e.false_positives, seconds);
      std::fflush(stdout);
      for (const DetectorEvaluation* d : {&c, &e}) {
        for (const std::string& id : d->contrast_flat.missed) {
          const LesionTruth* l = phantom.truth.find_lesion(id);
          missed.push_back(concat(candidate_kind_name(d->kind), " | ", spacing_name(spacing), " | ", seed, " | ", id,
                                  " | noise ", phantom.truth.params.noise_sigma_hu, ", blur ",
                                  phantom.truth.params.blur_sigma_mm, ", ",
                                  l ? family_params_text(l->family) : std::string("?")));
          std::fprintf(stderr, "missed: %s\n", missed.back().c_str());
        }
      }
      rows.push_back({spacing, seed, r});
    }
  }
  std::printf("\n| spacing | kind | scans | contrast-covered flat lesions found [95 %% Wilson] | FP/scan mean | "
              "FP/scan worst |\n|---|---|---|---|---|---|\n");
  auto summary = [&](const std::string& label, const std::vector<const Row*>& subset) {
    std::vector<EvaluationResult> results;
    for (const Row* r : subset) results.push_back(r->result);
    const EvaluationResult m = merge_evaluations(results);
    for (const K kind : kCandidateKinds) {
      std::size_t worst = 0;
      for (const Row* r : subset) worst = std::max(worst, r->result.detector(kind).false_positives);
      std::printf("| %s | %s | %zu | %s | %.2f | %zu |\n", label.c_str(), std::string(candidate_kind_name(kind)).c_str(),
                  m.scans, sensitivity_with_interval(m.detector(kind).contrast_flat).c_str(),
                  m.false_positives_per_scan(kind), worst);
    }
  };
  for (const glm::dvec3& spacing : o.spacings) {
    std::vector<const Row*> subset;
    for (const Row& r : rows)
      if (r.spacing == spacing) subset.push_back(&r);
    summary(spacing_name(spacing), subset);
  }
  std::vector<const Row*> every;
  for (const Row& r : rows) every.push_back(&r);
  summary("all", every);
  std::printf("\nmissed contrast-covered flat lesions (kind | spacing | seed | id | parameters):\n");
  if (missed.empty()) std::printf("none\n");
  for (const std::string& m : missed) std::printf("- %s\n", m.c_str());
  if (!o.froc.empty()) {
    const std::vector<FrocPoint> points = froc_curve(scans, o.radius_mm);
    write_froc_csv(points, o.froc);
    std::printf("\nwrote %s (%zu FROC points)\n", o.froc.c_str(), points.size());
  }
  std::printf("\n%zu scans: phantoms %.1f s, candidates %.1f s; total wall %.1f s, CPU %.1f s\n", rows.size(),
              phantom_s, candidates_s, total.seconds(), cpu_seconds() - cpu0);
  return 0;
}

int family_main(int argc, char** argv) {
  FamilyOptions o;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= argc) throw InvalidInput(concat(a, " needs a value"));
      return argv[++i];
    };
    if (a == "--family") continue;
    if (a == "--size") {
      o.size = parse_phantom_size(value());
    } else if (a == "--seeds") {
      const std::string v = value();
      const std::size_t dash = v.find('-');
      if (dash == std::string::npos) throw InvalidInput(concat("--seeds ", v, ": expected A-B"));
      o.seed_lo = std::stoi(v.substr(0, dash));
      o.seed_hi = std::stoi(v.substr(dash + 1));
    } else if (a == "--spacings") {
      o.spacings.clear();
      std::string list = value();
      std::size_t start = 0;
      while (start <= list.size()) {
        const std::size_t comma = list.find(',', start);
        const std::string item = list.substr(start, comma - start);
        glm::dvec3 sp;
        if (std::sscanf(item.c_str(), "%lfx%lfx%lf", &sp.x, &sp.y, &sp.z) != 3) {
          throw InvalidInput(concat("--spacings: \"", item, "\" is not XxYxZ"));
        }
        o.spacings.push_back(sp);
        if (comma == std::string::npos) break;
        start = comma + 1;
      }
    } else if (a == "--radius") {
      o.radius_mm = std::stod(value());
    } else if (a == "--froc") {
      o.froc = value();
    } else if (a == "--dump") {
      o.dump = value();
    } else {
      throw InvalidInput(concat("unknown option ", a, "; expected --size, --seeds, --spacings, --radius or --froc"));
    }
  }
  return print_family(o);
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
    if (std::strcmp(argv[i], "--family") == 0) {
      try {
        return colonray::family_main(argc, argv);
      } catch (const std::exception& e) {
        std::cerr << "bench_lesions: " << e.what() << "\n";
        return 2;
      }
    }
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
