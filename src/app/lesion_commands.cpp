// colonray candidates and colonray evaluate (docs/lesions.md).
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <sstream>

#include "features/evaluation.h"
#include "src/core/colormap.h"
#include "render/lesion_shader.h"
#include "src/io/legend_image.h"
#include "src/app/commands.h"
#include "src/core/atomic_file.h"
#include "src/core/errors.h"
#include "src/phantom/phantom_cache.h"
#include "src/pipeline/pipeline.h"
#include "src/io/candidates_json.h"
#include "src/io/evaluation_json.h"

namespace colonray::app {

namespace fs = std::filesystem;

namespace {

std::optional<CandidateKind> kind_filter(const std::string& kind, const char* option) {
  if (kind.empty() || kind == "all") return std::nullopt;
  try {
    return parse_candidate_kind(kind);
  } catch (const InvalidInput&) {
    throw InvalidInput(concat(option, " ", kind, ": expected contrast-cluster, contrast-elevated or all"));
  }
}

std::string percent(const Sensitivity& s) {
  const std::optional<double> v = s.value();
  if (!v) return "-";
  std::ostringstream out;
  out << s.found << "/" << s.lesions << " (" << std::fixed << std::setprecision(0) << 100.0 * *v << " %)";
  return out.str();
}

}  // namespace

int run_candidates(const CandidatesArgs& args, const CommonArgs& common) {
  const std::optional<CandidateKind> only = kind_filter(args.kind, "--kind");
  Scene scene = scene_for_input(args.input, args.sets);
  apply_threads_option(scene, common);
  Timings timings;
  StageCache cache;
  Pipeline pipeline(std::move(scene), cache, timings, default_phantom_cache_dir());
  return run_with_threads(pipeline.scene().render.threads, [&]() -> int {
    std::vector<Candidate> candidates;
    std::size_t cluster_count = 0;
    {
      // Volume, wall masks, contrast clusters, shape features: one line per step.
      Progress progress("candidates", 4);
      pipeline.volume();
      progress.advance();
      pipeline.wall_masks();
      progress.advance();
      cluster_count = pipeline.contrast_clusters()->clusters.size();
      progress.advance();
      const std::shared_ptr<const std::vector<Candidate>> all = pipeline.candidates();
      progress.advance();
      for (const Candidate& c : *all) {
        if (!only || c.kind == *only) candidates.push_back(c);
      }
    }
    {
      ScopedTiming t(timings, "write");
      write_candidates_json(candidates, args.output);
    }
    std::size_t by_kind[2] = {0, 0};
    for (const Candidate& c : candidates) ++by_kind[c.kind == CandidateKind::kContrastElevated ? 1 : 0];
    std::cout << "wrote " << args.output << " (" << candidates.size() << " candidates: " << by_kind[0]
              << " contrast-cluster, " << by_kind[1] << " contrast-elevated; "
              << cluster_count << " contrast clusters)\n";
    print_timing_summary(timings, common);
    return 0;
  });
}

int run_evaluate(const EvaluateArgs& args, const CommonArgs& common) {
  if (!std::isfinite(args.match_radius_mm) || !(args.match_radius_mm > 0.0)) {
    throw InvalidInput(concat("--match-radius ", args.match_radius_mm, ": expected a positive distance in mm"));
  }
  const std::optional<CandidateKind> only = kind_filter(args.kind, "--kind");
  Timings timings;
  std::vector<Candidate> candidates;
  EvaluationTruth truth;
  {
    ScopedTiming t(timings, "read");
    candidates = read_candidates_json(args.candidates);
    truth = read_evaluation_truth_json(args.truth);
  }
  EvaluationResult result;
  {
    ScopedTiming t(timings, "evaluate");
    result = evaluate(candidates, truth, args.match_radius_mm);
  }
  if (only) {
    std::erase_if(result.detectors, [&](const DetectorEvaluation& d) { return d.kind != *only; });
  }
  // The table: one row per candidate kind.
  std::cout << "match radius " << args.match_radius_mm << " mm, " << result.scans << " scan, "
            << truth.lesions.size() << " lesions\n\n";
  std::cout << "| kind | candidates | true positives | false positives | FP per scan | contrast-covered flat lesions | all lesions";
  std::vector<std::string> lesion_kinds;
  if (!result.detectors.empty()) {
    for (const auto& [kind, s] : result.detectors.front().per_lesion_kind) lesion_kinds.push_back(kind);
  }
  for (const std::string& k : lesion_kinds) std::cout << " | " << k;
  std::cout << " |\n|---|---|---|---|---|---|---";
  for (std::size_t i = 0; i < lesion_kinds.size(); ++i) std::cout << "|---";
  std::cout << "|\n";
  for (const DetectorEvaluation& d : result.detectors) {
    std::cout << "| " << candidate_kind_name(d.kind) << " | " << d.candidates << " | " << d.true_positives << " | "
              << d.false_positives << " | " << std::fixed << std::setprecision(1)
              << result.false_positives_per_scan(d.kind) << std::defaultfloat << " | " << percent(d.contrast_flat)
              << " | " << percent(d.all_lesions);
    for (const std::string& k : lesion_kinds) {
      const auto it = d.per_lesion_kind.find(k);
      std::cout << " | " << (it == d.per_lesion_kind.end() ? std::string("-") : percent(it->second));
    }
    std::cout << " |\n";
  }
  for (const DetectorEvaluation& d : result.detectors) {
    if (!d.contrast_flat.missed.empty()) {
      std::cout << candidate_kind_name(d.kind) << " missed contrast-covered flat lesions:";
      for (const std::string& id : d.contrast_flat.missed) std::cout << ' ' << id;
      std::cout << '\n';
    }
    if (!d.false_positives_by_distractor.empty()) {
      std::cout << candidate_kind_name(d.kind) << " false positives by cause:";
      for (const auto& [cause, n] : d.false_positives_by_distractor) std::cout << ' ' << cause << ' ' << n;
      std::cout << '\n';
    }
  }
  if (!args.froc.empty()) {
    ScopedTiming t(timings, "write FROC");
    std::vector<FrocPoint> points = froc_curve({EvaluationScan{candidates, truth}}, args.match_radius_mm);
    if (only) std::erase_if(points, [&](const FrocPoint& p) { return p.kind != *only; });
    write_froc_csv(points, args.froc);
    std::cout << "wrote " << args.froc << " (" << points.size() << " FROC points)\n";
  }
  if (!args.json.empty()) {
    ScopedTiming t(timings, "write");
    AtomicOutput out(args.json);
    std::ofstream file(out.temp_path());
    file << std::setw(2) << evaluation_to_json(result) << '\n';
    file.close();
    if (!file) throw IoError(concat(args.json, ": write failed"));
    out.commit();
    std::cout << "wrote " << args.json << '\n';
  }
  print_timing_summary(timings, common, false);
  return 0;
}

}  // namespace colonray::app
