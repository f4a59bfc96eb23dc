#include "src/io/evaluation_json.h"

#include <cmath>
#include <fstream>
#include <string>

#include "src/core/errors.h"
#include "src/io/json_file.h"

namespace colonray {

namespace {

using nlohmann::json;

[[noreturn]] void fail(const std::string& where, const std::string& what) {
  throw InvalidInput(concat("truth JSON: ", where, ": ", what));
}

const json& require(const json& object, const std::string& path, const char* key) {
  const auto it = object.find(key);
  if (it == object.end()) fail(concat(path, ".", key), "missing");
  return *it;
}

std::string read_label(const json& object, const std::string& path, const char* key) {
  const json& v = require(object, path, key);
  if (!v.is_string() || v.get<std::string>().empty()) {
    fail(concat(path, ".", key), "expected a non-empty string");
  }
  return v.get<std::string>();
}

glm::dvec3 read_point(const json& object, const std::string& path, const char* key) {
  const json& v = require(object, path, key);
  if (!v.is_array() || v.size() != 3) fail(concat(path, ".", key), "expected an array of 3 numbers");
  glm::dvec3 p;
  for (std::size_t a = 0; a < 3; ++a) {
    if (!v[a].is_number() || !std::isfinite(v[a].get<double>())) {
      fail(concat(path, ".", key), "expected an array of 3 finite numbers");
    }
    p[static_cast<int>(a)] = v[a].get<double>();
  }
  return p;
}

const json& read_array(const json& root, const char* key) {
  const json& v = root.at(key);
  if (!v.is_array()) fail(key, "expected an array");
  return v;
}

json sensitivity_json(const Sensitivity& s) {
  const std::optional<double> v = s.value();
  return json{{"lesions", s.lesions},
              {"found", s.found},
              {"sensitivity", v ? json(*v) : json(nullptr)},
              {"missed", s.missed}};
}
}  // namespace

EvaluationTruth evaluation_truth_from_json(const nlohmann::json& root) {
  if (!root.is_object()) fail("<root>", "expected an object");
  if (!root.contains("lesions")) fail("lesions", "missing");
  EvaluationTruth truth;
  const json& lesions = read_array(root, "lesions");
  for (std::size_t i = 0; i < lesions.size(); ++i) {
    const std::string path = concat("lesions[", i, "]");
    const json& l = lesions[i];
    if (!l.is_object()) fail(path, "expected an object");
    TruthLesion t;
    t.id = read_label(l, path, "id");
    t.kind = read_label(l, path, "kind");
    t.center = read_point(l, path, "center");
    if (l.contains("contrast")) {
      if (!l.at("contrast").is_boolean()) fail(path + ".contrast", "expected true or false");
      t.contrast = l.at("contrast").get<bool>();
    }
    truth.lesions.push_back(std::move(t));
  }
  if (root.contains("distractors")) {
    const json& distractors = read_array(root, "distractors");
    for (std::size_t i = 0; i < distractors.size(); ++i) {
      const std::string path = concat("distractors[", i, "]");
      const json& d = distractors[i];
      if (!d.is_object()) fail(path, "expected an object");
      TruthDistractor t;
      t.id = read_label(d, path, "id");
      t.kind = read_label(d, path, "kind");
      t.center = read_point(d, path, "center");
      truth.distractors.push_back(std::move(t));
    }
  }
  return truth;
}

EvaluationTruth read_evaluation_truth_json(const std::filesystem::path& path) {
  const nlohmann::json doc = read_json_file(path, "truth");
  try {
    return evaluation_truth_from_json(doc);
  } catch (const InvalidInput& e) {
    throw InvalidInput(concat(path.string(), ": ", e.what()));
  }
}

nlohmann::json evaluation_to_json(const EvaluationResult& result) {
  json detectors = json::array();
  for (const DetectorEvaluation& d : result.detectors) {
    json per_kind = json::object();
    for (const auto& [kind, s] : d.per_lesion_kind) per_kind[kind] = sensitivity_json(s);
    json causes = json::object();
    for (const auto& [cause, count] : d.false_positives_by_distractor) causes[cause] = count;
    detectors.push_back(
        {{"kind", std::string(candidate_kind_name(d.kind))},
         {"candidates", d.candidates},
         {"true_positives", d.true_positives},
         {"false_positives", d.false_positives},
         {"false_positives_per_scan",
          static_cast<double>(d.false_positives) / static_cast<double>(result.scans)},
         {"false_positives_by_distractor", causes},
         {"sensitivity",
          {{"contrast_flat", sensitivity_json(d.contrast_flat)},
           {"all", sensitivity_json(d.all_lesions)},
           {"per_kind", per_kind}}}});
  }
  return json{{"match_radius_mm", result.match_radius_mm},
              {"scans", result.scans},
              {"detectors", detectors}};
}

}  // namespace colonray
