#include "features/evaluation.h"

#include <cmath>
#include <fstream>
#include <limits>
#include <sstream>

#include <set>

#include "src/core/atomic_file.h"
#include "src/core/errors.h"

namespace colonray {

namespace {

void add(Sensitivity& into, const Sensitivity& from, const std::string& prefix) {
  into.lesions += from.lesions;
  into.found += from.found;
  for (const std::string& id : from.missed) into.missed.push_back(prefix + id);
}

}  // namespace

std::optional<double> Sensitivity::value() const {
  if (lesions == 0) return std::nullopt;
  return static_cast<double>(found) / static_cast<double>(lesions);
}

const DetectorEvaluation& EvaluationResult::detector(CandidateKind kind) const {
  for (const DetectorEvaluation& d : detectors)
    if (d.kind == kind) return d;
  throw InvalidInput(concat("evaluation has no detector \"", candidate_kind_name(kind), "\""));
}

double EvaluationResult::false_positives_per_scan(CandidateKind kind) const {
  return static_cast<double>(detector(kind).false_positives) / static_cast<double>(scans);
}

EvaluationResult evaluate(const std::vector<Candidate>& candidates, const EvaluationTruth& truth,
                          double match_radius_mm) {
  if (!std::isfinite(match_radius_mm) || match_radius_mm <= 0.0) {
    throw InvalidInput(concat("evaluation: match radius ", match_radius_mm,
                              " mm; expected a positive, finite value"));
  }
  const double r2 = match_radius_mm * match_radius_mm;
  auto within = [&](const glm::dvec3& a, const glm::dvec3& b) {
    const glm::dvec3 d = a - b;
    return glm::dot(d, d) <= r2;
  };
  EvaluationResult result;
  result.match_radius_mm = match_radius_mm;
  for (const CandidateKind kind : kCandidateKinds) {
    DetectorEvaluation det;
    det.kind = kind;
    std::vector<char> found(truth.lesions.size(), 0);
    for (const Candidate& c : candidates) {
      if (c.kind != kind) continue;
      ++det.candidates;
      bool matched = false;
      for (std::size_t l = 0; l < truth.lesions.size(); ++l) {
        if (within(c.center, truth.lesions[l].center)) {
          found[l] = 1;
          matched = true;
        }
      }
      if (matched) {
        ++det.true_positives;
        continue;
      }
      ++det.false_positives;
      std::string cause = "none";
      double best = std::numeric_limits<double>::infinity();
      for (const TruthDistractor& d : truth.distractors) {
        const double dist = glm::length(c.center - d.center);
        if (dist <= match_radius_mm && dist < best) {
          best = dist;
          cause = d.kind;
        }
      }
      ++det.false_positives_by_distractor[cause];
    }
    for (std::size_t l = 0; l < truth.lesions.size(); ++l) {
      const TruthLesion& lesion = truth.lesions[l];
      std::vector<Sensitivity*> groups{&det.per_lesion_kind[lesion.kind], &det.all_lesions};
      if (lesion.kind == "flat" && lesion.contrast) groups.push_back(&det.contrast_flat);
      for (Sensitivity* s : groups) {
        ++s->lesions;
        if (found[l]) {
          ++s->found;
        } else {
          s->missed.push_back(lesion.id);
        }
      }
    }
    result.detectors.push_back(std::move(det));
  }
  return result;
}

EvaluationResult merge_evaluations(const std::vector<EvaluationResult>& results) {
  if (results.empty()) throw InvalidInput("evaluation: nothing to merge");
  EvaluationResult out;
  out.match_radius_mm = results.front().match_radius_mm;
  out.scans = 0;
  for (const CandidateKind kind : kCandidateKinds) {
    DetectorEvaluation d;
    d.kind = kind;
    out.detectors.push_back(d);
  }
  for (std::size_t n = 0; n < results.size(); ++n) {
    const EvaluationResult& r = results[n];
    if (r.match_radius_mm != out.match_radius_mm) {
      throw InvalidInput(concat("evaluation: cannot merge match radii of ", out.match_radius_mm,
                                " and ", r.match_radius_mm, " mm"));
    }
    out.scans += r.scans;
    const std::string prefix = concat("scan ", n + 1, ": ");
    for (DetectorEvaluation& into : out.detectors) {
      const DetectorEvaluation& from = r.detector(into.kind);
      into.candidates += from.candidates;
      into.true_positives += from.true_positives;
      into.false_positives += from.false_positives;
      for (const auto& [cause, count] : from.false_positives_by_distractor) {
        into.false_positives_by_distractor[cause] += count;
      }
      for (const auto& [kind, s] : from.per_lesion_kind) add(into.per_lesion_kind[kind], s, prefix);
      add(into.contrast_flat, from.contrast_flat, prefix);
      add(into.all_lesions, from.all_lesions, prefix);
    }
  }
  return out;
}

std::string evaluation_summary(const EvaluationResult& result) {
  std::ostringstream out;
  out << "evaluation: " << result.scans << (result.scans == 1 ? " scan" : " scans")
      << ", match radius " << result.match_radius_mm << " mm\n";
  auto fraction = [](const Sensitivity& s) {
    const std::optional<double> v = s.value();
    return v ? concat(s.found, "/", s.lesions, " (", std::lround(100.0 * *v), " %)")
             : std::string("-");
  };
  for (const DetectorEvaluation& d : result.detectors) {
    out << "  " << candidate_kind_name(d.kind) << ": " << d.candidates << " candidates, "
        << "contrast-covered flat lesions found " << fraction(d.contrast_flat)
        << ", all lesions " << fraction(d.all_lesions) << ", false positives per scan "
        << static_cast<double>(d.false_positives) / static_cast<double>(result.scans) << "\n";
  }
  return out.str();
}

std::vector<FrocPoint> froc_curve(const std::vector<EvaluationScan>& scans, double match_radius_mm) {
  if (scans.empty()) throw InvalidInput("FROC: no scans");
  std::vector<FrocPoint> out;
  for (const CandidateKind kind : kCandidateKinds) {
    std::set<double, std::greater<>> scores;
    for (const EvaluationScan& s : scans)
      for (const Candidate& c : s.candidates)
        if (c.kind == kind) scores.insert(c.score);
    for (const double t : scores) {
      std::vector<EvaluationResult> results;
      for (const EvaluationScan& s : scans) {
        std::vector<Candidate> kept;
        for (const Candidate& c : s.candidates)
          if (c.kind == kind && c.score >= t) kept.push_back(c);
        results.push_back(evaluate(kept, s.truth, match_radius_mm));
      }
      const EvaluationResult merged = merge_evaluations(results);
      const DetectorEvaluation& d = merged.detector(kind);
      out.push_back({kind, t, d.contrast_flat, d.all_lesions, merged.false_positives_per_scan(kind)});
    }
  }
  return out;
}

void write_froc_csv(const std::vector<FrocPoint>& points, const std::filesystem::path& path) {
  AtomicOutput out(path);
  std::ofstream file(out.temp_path());
  file << "kind,min_score,contrast_flat_found,contrast_flat_lesions,contrast_flat_sensitivity,"
          "all_found,all_lesions,all_sensitivity,fp_per_scan\n";
  auto value = [](const Sensitivity& s) {
    const std::optional<double> v = s.value();
    return v ? concat(*v) : std::string();
  };
  for (const FrocPoint& p : points) {
    file << candidate_kind_name(p.kind) << ',' << p.min_score << ',' << p.contrast_flat.found << ','
         << p.contrast_flat.lesions << ',' << value(p.contrast_flat) << ',' << p.all_lesions.found << ','
         << p.all_lesions.lesions << ',' << value(p.all_lesions) << ',' << p.false_positives_per_scan << '\n';
  }
  file.close();
  if (!file) throw IoError(concat(path.string(), ": write failed"));
  out.commit();
}

}  // namespace colonray
