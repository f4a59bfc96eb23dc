#include "src/io/candidates_json.h"

#include <cmath>
#include <fstream>
#include <optional>
#include <string>

#include "src/core/atomic_file.h"
#include "src/core/errors.h"
#include "src/io/json_file.h"

namespace colonray {

namespace {

using nlohmann::json;

json vec_json(const glm::dvec3& v) { return json::array({v.x, v.y, v.z}); }

template <typename T>
json optional_json(const std::optional<T>& v) {
  return v ? json(*v) : json(nullptr);
}

// Reads one JSON object, naming the key path in every error.
class Reader {
 public:
  Reader(const json& node, std::string path) : node_(node), path_(std::move(path)) {
    if (!node_.is_object()) fail(path_, "expected an object");
  }
  [[noreturn]] static void fail(const std::string& where, const std::string& what) {
    throw InvalidInput(concat("candidates JSON: ", where.empty() ? "<root>" : where, ": ", what));
  }
  std::string key_path(const std::string& key) const {
    return path_.empty() ? key : path_ + "." + key;
  }
  bool has(const std::string& key) const { return node_.contains(key); }
  bool is_null(const std::string& key) const { return node_.at(key).is_null(); }
  const json& at(const std::string& key) const {
    const auto it = node_.find(key);
    if (it == node_.end()) fail(key_path(key), "missing");
    return *it;
  }
  double number(const std::string& key) const {
    const json& v = at(key);
    if (!v.is_number()) fail(key_path(key), "expected a number");
    const double d = v.get<double>();
    if (!std::isfinite(d)) fail(key_path(key), "expected a finite number");
    return d;
  }
  std::optional<double> optional_number(const std::string& key) const {
    if (!has(key) || is_null(key)) return std::nullopt;
    return number(key);
  }
  std::uint64_t count(const std::string& key) const {
    const json& v = at(key);
    if (!v.is_number_integer() || (!v.is_number_unsigned() && v.get<std::int64_t>() < 0)) {
      fail(key_path(key), "expected a non-negative integer");
    }
    return v.get<std::uint64_t>();
  }
  bool boolean(const std::string& key) const {
    const json& v = at(key);
    if (!v.is_boolean()) fail(key_path(key), "expected true or false");
    return v.get<bool>();
  }
  std::string string(const std::string& key) const {
    const json& v = at(key);
    if (!v.is_string()) fail(key_path(key), "expected a string");
    return v.get<std::string>();
  }
  glm::dvec3 vec3(const std::string& key) const {
    const json& v = at(key);
    if (!v.is_array() || v.size() != 3) fail(key_path(key), "expected an array of 3 numbers");
    glm::dvec3 out;
    for (std::size_t a = 0; a < 3; ++a) {
      if (!v[a].is_number() || !std::isfinite(v[a].get<double>())) {
        fail(key_path(key), "expected an array of 3 finite numbers");
      }
      out[static_cast<int>(a)] = v[a].get<double>();
    }
    return out;
  }
  Reader object(const std::string& key) const { return Reader(at(key), key_path(key)); }

 private:
  const json& node_;
  std::string path_;
};

}  // namespace

nlohmann::json candidates_to_json(const std::vector<Candidate>& candidates) {
  json list = json::array();
  for (const Candidate& c : candidates) {
    const CandidateFeatures& f = c.features;
    list.push_back({{"kind", std::string(candidate_kind_name(c.kind))},
                    {"cluster", c.cluster},
                    {"center", vec_json(c.center)},
                    {"size_voxels", c.voxels},
                    {"size_mm3", c.volume_mm3},
                    {"peak_hu", c.peak_hu},
                    {"score", c.score},
                    {"features",
                     {{"lumen_direction", vec_json(f.lumen_direction)},
                      {"elevation_mm", optional_json(f.elevation_mm)},
                      {"tissue_elevation_mm", optional_json(f.tissue_elevation_mm)},
                      {"surface_normal", f.surface_normal ? vec_json(*f.surface_normal) : json(nullptr)},
                      {"level_angle_deg", optional_json(f.level_angle_deg)},
                      {"wall_offset_mm", optional_json(f.wall_offset_mm)},
                      {"ring_probes", f.ring_probes},
                      {"ring_inliers", f.ring_inliers},
                      {"ring_rms_mm", optional_json(f.ring_rms_mm)},
                      {"fluid_level", f.fluid_level}}}});
  }
  return json{{"candidates", std::move(list)}};
}

std::vector<Candidate> candidates_from_json(const nlohmann::json& root) {
  const Reader r(root, "");
  const json& list = r.at("candidates");
  if (!list.is_array()) Reader::fail("candidates", "expected an array");
  std::vector<Candidate> out;
  for (std::size_t i = 0; i < list.size(); ++i) {
    const Reader e(list[i], concat("candidates[", i, "]"));
    Candidate c;
    const std::string kind = e.string("kind");
    try {
      c.kind = parse_candidate_kind(kind);
    } catch (const InvalidInput& error) {
      Reader::fail(e.key_path("kind"), error.what());
    }
    if (e.has("cluster")) {
      const json& id = e.at("cluster");
      if (!id.is_number_integer()) Reader::fail(e.key_path("cluster"), "expected an integer");
      c.cluster = id.get<int>();
    }
    c.center = e.vec3("center");
    c.voxels = static_cast<std::size_t>(e.count("size_voxels"));
    c.volume_mm3 = e.number("size_mm3");
    if (c.volume_mm3 < 0.0) Reader::fail(e.key_path("size_mm3"), "expected a value >= 0");
    c.peak_hu = e.number("peak_hu");
    c.score = e.number("score");
    if (c.score < 0.0 || c.score > 1.0) Reader::fail(e.key_path("score"), "expected a value in [0, 1]");
    if (e.has("features") && !e.is_null("features")) {
      const Reader f = e.object("features");
      CandidateFeatures& cf = c.features;
      if (f.has("lumen_direction")) cf.lumen_direction = f.vec3("lumen_direction");
      cf.elevation_mm = f.optional_number("elevation_mm");
      cf.tissue_elevation_mm = f.optional_number("tissue_elevation_mm");
      if (f.has("surface_normal") && !f.is_null("surface_normal")) {
        cf.surface_normal = f.vec3("surface_normal");
      }
      cf.level_angle_deg = f.optional_number("level_angle_deg");
      cf.wall_offset_mm = f.optional_number("wall_offset_mm");
      if (f.has("ring_probes")) cf.ring_probes = static_cast<std::size_t>(f.count("ring_probes"));
      if (f.has("ring_inliers")) cf.ring_inliers = static_cast<std::size_t>(f.count("ring_inliers"));
      cf.ring_rms_mm = f.optional_number("ring_rms_mm");
      if (f.has("fluid_level")) cf.fluid_level = f.boolean("fluid_level");
    }
    out.push_back(std::move(c));
  }
  return out;
}

void write_candidates_json(const std::vector<Candidate>& candidates,
                           const std::filesystem::path& path) {
  const std::string text = candidates_to_json(candidates).dump(2) + "\n";
  AtomicOutput out(path);
  {
    std::ofstream file(out.temp_path(), std::ios::binary | std::ios::trunc);
    if (!file) throw IoError(concat(path.string(), ": cannot open for writing"));
    file << text;
    file.flush();
    if (!file) throw IoError(concat(path.string(), ": write failed"));
  }
  out.commit();
}

std::vector<Candidate> read_candidates_json(const std::filesystem::path& path) {
  const nlohmann::json doc = read_json_file(path, "candidates");
  try {
    return candidates_from_json(doc);
  } catch (const InvalidInput& e) {
    throw InvalidInput(concat(path.string(), ": ", e.what()));
  }
}

}  // namespace colonray
