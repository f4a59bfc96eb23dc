// Evaluation of lesion candidates against ground truth: sensitivity per lesion kind (and
// for contrast-covered flat lesions apart, the thesis's target, §6.5 and §8.3) and false
// positives per scan, for each candidate kind separately.
//
// A candidate matches a lesion when its centre lies within match_radius_mm of the
// lesion's centre (world LPS mm). A lesion is found by a candidate kind when at least
// one candidate of that kind matches it; a candidate that matches no lesion is a false
// positive. False positives are attributed to the nearest distractor within the radius
// (contrast pool, tagged stool, ...) or to "none", so a table can say what they were.
//
// The truth is the "lesions" (and optional "distractors") part of the phantom's truth
// JSON (src/phantom/phantom_truth.h), read here without the rest, so the same reader
// takes hand-made truth for real scans: {"lesions": [{"id", "kind", "center": [x, y, z],
// "contrast": bool}, ...], "distractors": [{"id", "kind", "center"}, ...]}.
#pragma once

#include <cstddef>
#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <glm/glm.hpp>

#include "features/candidates.h"

namespace colonray {

struct TruthLesion {
  std::string id;
  std::string kind;  // "flat", "polyp-sessile", "polyp-pedunculated", or any label
  glm::dvec3 center{0.0};
  bool contrast = false;  // covered by a contrast film
};

struct TruthDistractor {
  std::string id;
  std::string kind;  // "contrast-pool", "stool-tagged", ...
  glm::dvec3 center{0.0};
};

struct EvaluationTruth {
  std::vector<TruthLesion> lesions;
  std::vector<TruthDistractor> distractors;
};

struct Sensitivity {
  std::size_t lesions = 0;
  std::size_t found = 0;
  std::vector<std::string> missed;  // ids, in truth order
  // found / lesions; empty when there are no lesions of the group.
  std::optional<double> value() const;
};

struct DetectorEvaluation {
  CandidateKind kind = CandidateKind::kContrastCluster;
  std::size_t candidates = 0;
  std::size_t true_positives = 0;   // candidates matching at least one lesion
  std::size_t false_positives = 0;  // candidates matching none
  std::map<std::string, Sensitivity> per_lesion_kind;  // every kind in the truth
  Sensitivity contrast_flat;  // lesions of kind "flat" with contrast
  Sensitivity all_lesions;
  // False positives by the kind of the nearest distractor within the radius, or "none".
  std::map<std::string, std::size_t> false_positives_by_distractor;
};

struct EvaluationResult {
  double match_radius_mm = 10.0;
  std::size_t scans = 1;
  std::vector<DetectorEvaluation> detectors;  // one per CandidateKind, in kCandidateKinds order

  const DetectorEvaluation& detector(CandidateKind kind) const;  // throws InvalidInput if absent
  // false_positives / scans of a detector.
  double false_positives_per_scan(CandidateKind kind) const;
};

// Evaluates one scan's candidates (every kind in kCandidateKinds is reported, with no
// candidates if none of that kind are given). Throws InvalidInput if match_radius_mm is
// not positive and finite.
EvaluationResult evaluate(const std::vector<Candidate>& candidates, const EvaluationTruth& truth,
                          double match_radius_mm = 10.0);

// Sums evaluations of several scans (counts add, scans add, missed ids are prefixed by
// "scan <n>: "). Throws InvalidInput for an empty list or different match radii.
EvaluationResult merge_evaluations(const std::vector<EvaluationResult>& results);

// One scan for a FROC curve: its candidates and its truth.
struct EvaluationScan {
  std::vector<Candidate> candidates;
  EvaluationTruth truth;
};

// One operating point of a FROC curve: the candidates of a kind scoring >= min_score.
struct FrocPoint {
  CandidateKind kind = CandidateKind::kContrastCluster;
  double min_score = 0.0;
  Sensitivity contrast_flat;  // over all scans
  Sensitivity all_lesions;
  double false_positives_per_scan = 0.0;
};

// The FROC curve of every kind over the scans: one point per distinct candidate score
// (descending, so false positives grow along the list), each evaluated as `evaluate`
// does. Throws InvalidInput for no scans or a bad radius.
std::vector<FrocPoint> froc_curve(const std::vector<EvaluationScan>& scans, double match_radius_mm = 10.0);

// CSV with the header kind,min_score,contrast_flat_found,contrast_flat_lesions,
// contrast_flat_sensitivity,all_found,all_lesions,all_sensitivity,fp_per_scan (empty
// sensitivity without lesions), written atomically; IoError when it cannot be written.
void write_froc_csv(const std::vector<FrocPoint>& points, const std::filesystem::path& path);

// A few lines for a terminal: per detector, contrast-flat and overall sensitivity and FP
// per scan.
std::string evaluation_summary(const EvaluationResult& result);

}  // namespace colonray
