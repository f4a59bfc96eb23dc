#include "src/phantom/phantom_truth.h"

#include <cmath>
#include <limits>

#include <glm/gtc/matrix_access.hpp>

#include "src/core/errors.h"

namespace colonray {

using nlohmann::json;

std::string_view lesion_kind_name(LesionKind kind) {
  switch (kind) {
    case LesionKind::kPolypSessile:
      return "polyp-sessile";
    case LesionKind::kPolypPedunculated:
      return "polyp-pedunculated";
    case LesionKind::kFlat:
      return "flat";
  }
  throw InvalidInput(concat("lesion kind has the invalid value ", static_cast<int>(kind)));
}

LesionKind parse_lesion_kind(std::string_view text) {
  if (text == "polyp-sessile") return LesionKind::kPolypSessile;
  if (text == "polyp-pedunculated") return LesionKind::kPolypPedunculated;
  if (text == "flat") return LesionKind::kFlat;
  throw InvalidInput(concat("lesion kind \"", text,
                            "\" is not known; expected polyp-sessile, polyp-pedunculated or flat"));
}

std::string_view distractor_kind_name(DistractorKind kind) {
  switch (kind) {
    case DistractorKind::kContrastPool:
      return "contrast-pool";
    case DistractorKind::kStoolTagged:
      return "stool-tagged";
    case DistractorKind::kStoolUntagged:
      return "stool-untagged";
    case DistractorKind::kBlood:
      return "blood";
  }
  throw InvalidInput(concat("distractor kind has the invalid value ", static_cast<int>(kind)));
}

DistractorKind parse_distractor_kind(std::string_view text) {
  if (text == "contrast-pool") return DistractorKind::kContrastPool;
  if (text == "stool-tagged") return DistractorKind::kStoolTagged;
  if (text == "stool-untagged") return DistractorKind::kStoolUntagged;
  if (text == "blood") return DistractorKind::kBlood;
  throw InvalidInput(concat("distractor kind \"", text,
                            "\" is not known; expected contrast-pool, stool-tagged, "
                            "stool-untagged or blood"));
}

const LesionTruth* PhantomTruth::find_lesion(std::string_view id) const {
  for (const LesionTruth& l : lesions)
    if (l.id == id) return &l;
  return nullptr;
}

const DistractorTruth* PhantomTruth::find_distractor(std::string_view id) const {
  for (const DistractorTruth& d : distractors)
    if (d.id == id) return &d;
  return nullptr;
}

namespace {

json vec_json(const glm::dvec3& v) {
  return json::array({v.x, v.y, v.z});
}
json ivec_json(const glm::ivec3& v) {
  return json::array({v.x, v.y, v.z});
}

// Reads one JSON object, naming the key path in every error.
class Reader {
 public:
  Reader(const json& node, std::string path) : node_(node), path_(std::move(path)) {
    if (!node_.is_object()) fail(path_, "expected an object");
  }

  [[noreturn]] static void fail(const std::string& where, const std::string& what) {
    throw InvalidInput(
        concat("phantom truth JSON: ", where.empty() ? "<root>" : where, ": ", what));
  }

  std::string key_path(const std::string& key) const {
    return path_.empty() ? key : path_ + "." + key;
  }
  const json& at(const std::string& key) const {
    const auto it = node_.find(key);
    if (it == node_.end()) fail(key_path(key), "missing");
    return *it;
  }
  bool has(const std::string& key) const { return node_.contains(key); }

  double number(const std::string& key) const {
    const json& v = at(key);
    if (!v.is_number()) fail(key_path(key), "expected a number");
    return v.get<double>();
  }
  std::uint64_t unsigned_integer(const std::string& key) const {
    const json& v = at(key);
    if (!v.is_number_unsigned() && !(v.is_number_integer() && v.get<std::int64_t>() >= 0)) {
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
    for (int a = 0; a < 3; ++a) {
      if (!v[a].is_number()) fail(key_path(key), "expected an array of 3 numbers");
      out[a] = v[a].get<double>();
    }
    return out;
  }
  glm::ivec3 ivec3(const std::string& key) const {
    const json& v = at(key);
    if (!v.is_array() || v.size() != 3) fail(key_path(key), "expected an array of 3 integers");
    glm::ivec3 out;
    for (int a = 0; a < 3; ++a) {
      if (!v[a].is_number_integer()) fail(key_path(key), "expected an array of 3 integers");
      const std::int64_t n = v[a].get<std::int64_t>();
      if (n < std::numeric_limits<int>::min() || n > std::numeric_limits<int>::max()) {
        fail(key_path(key), "integer out of range");
      }
      out[a] = static_cast<int>(n);
    }
    return out;
  }
  Reader object(const std::string& key) const { return Reader(at(key), key_path(key)); }
  // Calls f(Reader, index) for each element of the array `key`.
  template <typename F>
  void each(const std::string& key, F&& f) const {
    const json& v = at(key);
    if (!v.is_array()) fail(key_path(key), "expected an array");
    for (std::size_t n = 0; n < v.size(); ++n) {
      f(Reader(v[n], concat(key_path(key), "[", n, "]")));
    }
  }
  // Wraps a parser that throws InvalidInput so the message names this key.
  template <typename F>
  auto parse(const std::string& key, F&& f) const {
    const std::string text = string(key);
    try {
      return f(text);
    } catch (const InvalidInput& e) {
      fail(key_path(key), e.what());
    }
  }

 private:
  const json& node_;
  std::string path_;
};

}  // namespace

json truth_to_json(const PhantomTruth& truth) {
  json out;
  const PhantomParams& p = truth.params;
  out["params"] = {
      {"size", std::string(phantom_size_name(p.size))},
      {"seed", p.seed},
      {"noise_sigma_hu", p.noise_sigma_hu},
      {"blur_sigma_mm", p.blur_sigma_mm},
      {"spacing", vec_json(p.spacing)},
      {"position", std::string(patient_position_name(p.position))},
      {"family", p.family},
  };
  if (!truth.family.empty()) out["family"] = truth.family;
  const VolumeGeometry& g = truth.geometry;
  out["geometry"] = {
      {"dims", ivec_json(g.dims)},
      {"spacing", vec_json(g.spacing)},
      {"origin", vec_json(g.origin)},
      // Rows of the direction matrix; column k is the world direction of index axis k.
      {"direction",
       json::array({vec_json(glm::row(g.direction, 0)), vec_json(glm::row(g.direction, 1)),
                    vec_json(glm::row(g.direction, 2))})},
  };
  json& centerline = out["centerline"] = json::array();
  for (const CenterlinePoint& c : truth.centerline) {
    centerline.push_back({{"position", vec_json(c.position)},
                          {"radius", c.radius_mm},
                          {"arc_length", c.arc_length_mm},
                          {"tangent", vec_json(c.tangent)},
                          {"frame_u", vec_json(c.frame_u)}});
  }
  json& folds = out["folds"] = json::array();
  for (const FoldTruth& f : truth.folds) {
    folds.push_back({{"arc_length", f.arc_length_mm},
                     {"height_mm", f.height_mm},
                     {"thickness_mm", f.thickness_mm},
                     {"angular_extent_deg", f.angular_extent_deg},
                     {"angle_deg", f.angle_deg}});
  }
  json& lesions = out["lesions"] = json::array();
  for (const LesionTruth& l : truth.lesions) {
    lesions.push_back({{"id", l.id},
                       {"kind", std::string(lesion_kind_name(l.kind))},
                       {"center", vec_json(l.center)},
                       {"wall_point", vec_json(l.wall_point)},
                       {"normal", vec_json(l.normal)},
                       {"diameter_mm", l.diameter_mm},
                       {"height_mm", l.height_mm},
                       {"arc_length_mm", l.arc_length_mm},
                       {"angle_deg", l.angle_deg},
                       {"contrast", l.contrast},
                       {"contrast_hu", l.contrast_hu},
                       {"contrast_thickness_mm", l.contrast_thickness_mm}});
    if (!l.family.empty()) lesions.back()["family"] = l.family;
  }
  json& distractors = out["distractors"] = json::array();
  for (const DistractorTruth& d : truth.distractors) {
    json item = {{"id", d.id},
                 {"kind", std::string(distractor_kind_name(d.kind))},
                 {"center", vec_json(d.center)},
                 {"size_mm", d.size_mm},
                 {"hu", d.hu},
                 {"arc_length_mm", d.arc_length_mm}};
    if (d.fluid_level_y) item["fluid_level_y"] = *d.fluid_level_y;
    if (d.depth_mm) item["depth_mm"] = *d.depth_mm;
    if (!d.family.empty()) item["family"] = d.family;
    distractors.push_back(std::move(item));
  }
  return out;
}

PhantomTruth truth_from_json(const json& root) {
  const Reader r(root, "");
  PhantomTruth t;

  const Reader p = r.object("params");
  t.params.size = p.parse("size", parse_phantom_size);
  t.params.seed = p.unsigned_integer("seed");
  t.params.noise_sigma_hu = p.number("noise_sigma_hu");
  t.params.blur_sigma_mm = p.number("blur_sigma_mm");
  t.params.spacing = p.vec3("spacing");
  t.params.position = p.parse("position", parse_patient_position);
  if (p.has("family")) t.params.family = p.boolean("family");
  auto read_family = [](const Reader& node, std::map<std::string, double>& out) {
    if (!node.has("family")) return;
    const Reader f = node.object("family");
    for (const auto& item : node.at("family").items()) out[item.key()] = f.number(item.key());
  };
  read_family(r, t.family);

  const Reader g = r.object("geometry");
  t.geometry.dims = g.ivec3("dims");
  t.geometry.spacing = g.vec3("spacing");
  t.geometry.origin = g.vec3("origin");
  {
    const json& rows = g.at("direction");
    if (!rows.is_array() || rows.size() != 3) {
      Reader::fail(g.key_path("direction"), "expected 3 rows of 3 numbers");
    }
    for (int row = 0; row < 3; ++row) {
      if (!rows[row].is_array() || rows[row].size() != 3) {
        Reader::fail(g.key_path("direction"), "expected 3 rows of 3 numbers");
      }
      for (int col = 0; col < 3; ++col) {
        if (!rows[row][col].is_number()) {
          Reader::fail(g.key_path("direction"), "expected 3 rows of 3 numbers");
        }
        t.geometry.direction[col][row] = rows[row][col].get<double>();
      }
    }
  }

  r.each("centerline", [&](const Reader& c) {
    CenterlinePoint point;
    point.position = c.vec3("position");
    point.radius_mm = c.number("radius");
    point.arc_length_mm = c.number("arc_length");
    point.tangent = c.vec3("tangent");
    point.frame_u = c.vec3("frame_u");
    t.centerline.push_back(point);
  });
  r.each("folds", [&](const Reader& f) {
    FoldTruth fold;
    fold.arc_length_mm = f.number("arc_length");
    fold.height_mm = f.number("height_mm");
    fold.thickness_mm = f.number("thickness_mm");
    fold.angular_extent_deg = f.number("angular_extent_deg");
    fold.angle_deg = f.number("angle_deg");
    t.folds.push_back(fold);
  });
  r.each("lesions", [&](const Reader& l) {
    LesionTruth lesion;
    lesion.id = l.string("id");
    lesion.kind = l.parse("kind", parse_lesion_kind);
    lesion.center = l.vec3("center");
    lesion.wall_point = l.vec3("wall_point");
    lesion.normal = l.vec3("normal");
    lesion.diameter_mm = l.number("diameter_mm");
    lesion.height_mm = l.number("height_mm");
    lesion.arc_length_mm = l.number("arc_length_mm");
    lesion.angle_deg = l.number("angle_deg");
    lesion.contrast = l.boolean("contrast");
    lesion.contrast_hu = l.number("contrast_hu");
    lesion.contrast_thickness_mm = l.number("contrast_thickness_mm");
    read_family(l, lesion.family);
    t.lesions.push_back(std::move(lesion));
  });
  r.each("distractors", [&](const Reader& d) {
    DistractorTruth item;
    item.id = d.string("id");
    item.kind = d.parse("kind", parse_distractor_kind);
    item.center = d.vec3("center");
    item.size_mm = d.number("size_mm");
    item.hu = d.number("hu");
    item.arc_length_mm = d.number("arc_length_mm");
    if (d.has("fluid_level_y")) item.fluid_level_y = d.number("fluid_level_y");
    if (d.has("depth_mm")) item.depth_mm = d.number("depth_mm");
    read_family(d, item.family);
    if (item.kind == DistractorKind::kContrastPool && !item.fluid_level_y) {
      d.at("fluid_level_y");  // throws: a pool needs its level
    }
    t.distractors.push_back(std::move(item));
  });
  return t;
}

}  // namespace colonray
