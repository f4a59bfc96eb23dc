#include "src/scene/lighting_scene.h"

#include "src/core/errors.h"

namespace colonray {

std::string_view to_string(LightingModel model) {
  switch (model) {
    case LightingModel::kViewForum: return "viewforum";
    case LightingModel::kPoint: return "point";
    case LightingModel::kDirectional: return "directional";
    case LightingModel::kTube: return "tube";
    case LightingModel::kThreePoint: return "three_point";
  }
  return "?";
}

namespace scene_detail {

namespace {

void read_rim(TableReader& t, RimParams& rim) {
  rim.enabled = t.boolean("enabled", true);
  const std::string variant = t.string("variant", "r", {"r", "r1", "r2", "r2_printed"});
  rim.variant = variant == "r1"           ? RimVariant::kRPrime
                : variant == "r2"         ? RimVariant::kRDoublePrime
                : variant == "r2_printed" ? RimVariant::kRDoublePrimePrinted
                                          : RimVariant::kR;
  rim.strength = static_cast<float>(t.number("strength", rim.strength, Range::closed(0.0, 10.0)));
  rim.exponent = t.number("exponent", rim.exponent, Range{0.0, 100.0, true, false});
  t.finish({"enabled", "variant", "strength", "exponent"});
}

void read_lighting(TableReader& t, LightingSpec& l) {
  const std::string model =
      t.string("model", std::string(to_string(l.model)), {"viewforum", "point", "directional", "tube", "three_point"});
  l.model = model == "point"         ? LightingModel::kPoint
            : model == "directional" ? LightingModel::kDirectional
            : model == "tube"        ? LightingModel::kTube
            : model == "three_point" ? LightingModel::kThreePoint
                                     : LightingModel::kViewForum;
  if (t.has("color")) l.color = t.color("color", glm::vec3(1.0f));
  if (t.has("intensity")) l.intensity = static_cast<float>(t.number("intensity", 1.0, Range::closed(0.0, 1e6)));
  if (t.has("shininess")) l.shininess = t.number("shininess", 20.0, Range{0.0, 10000.0, true, false});
  auto only_for = [&](const char* key, LightingModel m, const char* name) {
    if (t.has(key) && l.model != m) t.fail(key, concat("applies only to lighting.model = \"", name, "\""));
  };
  only_for("direction", LightingModel::kDirectional, "directional");
  only_for("position", LightingModel::kPoint, "point");
  for (const char* key : {"wall_distance_fraction", "light_distance", "key_share", "fill_share", "back_intensity",
                          "back_light", "back_distance"}) {
    only_for(key, LightingModel::kThreePoint, "three_point");
  }
  if (t.has("falloff_distance") && l.model != LightingModel::kPoint && l.model != LightingModel::kTube) {
    t.fail("falloff_distance", "applies only to lighting.model = \"point\" or \"tube\"");
  }
  if (t.has("direction")) {
    const glm::dvec3 d = t.vec3("direction", glm::dvec3(0.0, 0.0, 1.0));
    if (!(glm::length(d) > 0.0)) t.fail("direction", "must not be zero (world LPS direction the light travels in)");
    l.direction = d;
  }
  if (t.has("position")) l.position = t.vec3("position", glm::dvec3(0.0));
  l.falloff_distance_mm = t.number("falloff_distance", l.falloff_distance_mm, Range::closed(0.0, 1e6));
  l.wall_distance_fraction = t.number("wall_distance_fraction", l.wall_distance_fraction, Range{0.0, 10.0, true, false});
  if (t.has("light_distance")) l.light_distance_mm = t.number("light_distance", 1.0, Range{0.0, 1e6, true, false});
  l.key_share = t.number("key_share", l.key_share, Range::closed(0.0, 1.0));
  l.fill_share = t.number("fill_share", l.fill_share, Range::closed(0.0, 1.0));
  if (l.key_share + l.fill_share <= 0.0) t.fail("key_share", "key and fill shares are both 0");
  l.back_intensity = t.number("back_intensity", l.back_intensity, Range::closed(0.0, 10.0));
  l.back_light = t.string("back_light", "directional", {"directional", "point"}) == "point" ? BackLight::kPoint
                                                                                          : BackLight::kDirectional;
  if (t.has("back_distance")) {
    if (l.back_light != BackLight::kPoint) t.fail("back_distance", "applies only to lighting.back_light = \"point\"");
    l.back_distance_mm = t.number("back_distance", 1.0, Range{0.0, 1e6, true, false});
  }
  if (std::optional<TableReader> rim = t.table("rim")) read_rim(*rim, l.rim);
  t.finish({"model", "color", "intensity", "shininess", "direction", "position", "falloff_distance",
            "wall_distance_fraction", "light_distance", "key_share", "fill_share", "back_intensity", "back_light",
            "back_distance", "rim"});
}

void read_shadows(TableReader& t, ShadowSpec& s) {
  s.enabled = t.boolean("enabled", true);
  s.distance_ahead_mm = t.number("distance_ahead", s.distance_ahead_mm, Range::closed(-1e5, 1e5));
  s.model_lights = t.string("light", "ahead", {"ahead", "model"}) == "model";
  if (s.model_lights && t.has("distance_ahead")) {
    t.fail("distance_ahead", "applies only to shadows.light = \"ahead\"");
  }
  t.finish({"enabled", "distance_ahead", "light"});
}

void read_ao(TableReader& t, AoSpec& a) {
  a.enabled = t.boolean("enabled", true);
  a.mode = t.string("mode", "per_pixel", {"per_pixel", "baked"}) == "baked" ? AoMode::kBaked : AoMode::kPerPixel;
  a.samples = t.integer("samples", a.samples, 1, 4096);
  a.first_sample = t.integer("first_sample", a.first_sample, 0, 1 << 30);
  a.unit = t.string("unit", "mm", {"mm", "voxels"}) == "voxels" ? AoUnit::kVoxels : AoUnit::kMm;
  a.max_distance = t.number("max_distance", a.max_distance, Range{0.0, 1e5, true, false});
  a.distribution =
      t.string("distribution", "uniform", {"uniform", "cosine"}) == "cosine" ? AoDistribution::kCosine
                                                                             : AoDistribution::kUniform;
  a.cone_angle_deg = t.number("cone_angle", a.cone_angle_deg, Range{0.0, 90.0, true, false});
  a.compensate = t.boolean("compensate", a.compensate);
  const std::string sequence = t.string("sequence", "random", {"random", "stratified", "sobol", "halton"});
  a.sequence = sequence == "stratified" ? AoSequence::kStratified
               : sequence == "sobol"    ? AoSequence::kSobol
               : sequence == "halton"   ? AoSequence::kHalton
                                        : AoSequence::kRandom;
  if (a.first_sample > 0 && a.sequence == AoSequence::kStratified) {
    t.fail("first_sample", "continues a sequence, and a stratified grid depends on the sample count: use "
                           "sequence = \"random\", \"sobol\" or \"halton\"");
  }
  a.strength = static_cast<float>(t.number("strength", a.strength, Range::closed(0.0, 1.0)));
  t.finish({"enabled", "mode", "samples", "first_sample", "unit", "max_distance", "distribution", "cone_angle", "compensate",
            "sequence", "strength"});
}

}  // namespace

void read_lighting_sections(TableReader& root, Scene& scene) {
  if (std::optional<TableReader> t = root.table("lighting")) read_lighting(*t, scene.lighting);
  if (std::optional<TableReader> t = root.table("shadows")) read_shadows(*t, scene.shadows);
  if (std::optional<TableReader> t = root.table("ao")) read_ao(*t, scene.ao);
}

}  // namespace scene_detail
}  // namespace colonray
