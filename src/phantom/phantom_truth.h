// Ground truth of the built-in colon phantom, and its JSON form.
//
// Every position is world LPS in mm (DESIGN.md), every value HU. Angles are degrees
// around the centerline, measured in its rotation-minimising frame: the direction of
// angle θ at a centerline point is cos θ · frame_u + sin θ · (tangent × frame_u).
// Normals point into the lumen, like the surface normal of DESIGN.md.
#pragma once

#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <glm/glm.hpp>
#include <nlohmann/json.hpp>

#include "src/core/volume.h"
#include "src/phantom/phantom_params.h"

namespace colonray {

// One centerline sample (about every 1 mm of arc length).
struct CenterlinePoint {
  glm::dvec3 position{0.0};  // world mm
  double radius_mm = 0.0;    // lumen radius without folds and lesions
  double arc_length_mm = 0.0;
  glm::dvec3 tangent{0.0};  // unit, in the direction of increasing arc length
  glm::dvec3 frame_u{0.0};  // unit, perpendicular to the tangent: angle 0
};

// A haustral fold: a ring ridge (a local reduction of the lumen radius, so it is wall
// tissue) across the centerline at one arc length.
struct FoldTruth {
  double arc_length_mm = 0.0;  // of the crest
  double height_mm = 0.0;      // radius reduction at the crest
  double thickness_mm = 0.0;   // full width at half height, along the arc length
  double angular_extent_deg =
      0.0;                 // 360 for a full ring, else the crescent's extent at half height
  double angle_deg = 0.0;  // centre of a crescent (0 for a full ring)
};

enum class LesionKind { kPolypSessile, kPolypPedunculated, kFlat };
std::string_view lesion_kind_name(
    LesionKind kind);  // "polyp-sessile", "polyp-pedunculated", "flat"
LesionKind parse_lesion_kind(std::string_view text);  // throws InvalidInput

struct LesionTruth {
  std::string id;  // "hero" for the designated contrast-covered flat lesion
  LesionKind kind = LesionKind::kFlat;
  glm::dvec3 center{0.0};      // polyp: head centre; flat: centre of the lesion's top surface
  glm::dvec3 wall_point{0.0};  // on the un-lesioned wall under the centre
  glm::dvec3 normal{0.0};      // unit, into the lumen, of the un-lesioned wall at wall_point
  double diameter_mm = 0.0;    // polyp: head diameter across the normal; flat: at half height
  double height_mm = 0.0;      // from wall_point along the normal to the top of the lesion
  double arc_length_mm = 0.0;
  double angle_deg = 0.0;
  bool contrast = false;               // covered by a contrast film
  double contrast_hu = 0.0;            // nominal film HU (0 without film)
  double contrast_thickness_mm = 0.0;  // film thickness on the lumen side of the top (0 without)
  // Family phantoms: every parameter drawn for this lesion (JSON "family", only when any).
  std::map<std::string, double> family;
};

enum class DistractorKind { kContrastPool, kStoolTagged, kStoolUntagged, kBlood };
// "contrast-pool", "stool-tagged", "stool-untagged", "blood"
std::string_view distractor_kind_name(DistractorKind kind);
DistractorKind parse_distractor_kind(std::string_view text);  // throws InvalidInput

struct DistractorTruth {
  std::string id;
  DistractorKind kind = DistractorKind::kBlood;
  glm::dvec3 center{0.0};      // pool: centre of the fluid below the level; blobs: blob centre
  double size_mm = 0.0;        // pool: length along the centerline; blobs: diameter
  double hu = 0.0;             // nominal
  double arc_length_mm = 0.0;  // of the centre's nearest centerline point
  std::optional<double>
      fluid_level_y;               // pool only: the fluid surface is the plane y = this (world mm)
  std::optional<double> depth_mm;  // pool only: deepest fluid below the level
  std::map<std::string, double> family;  // family phantoms: every drawn parameter
};

struct PhantomTruth {
  PhantomParams params;
  VolumeGeometry geometry;
  std::vector<CenterlinePoint> centerline;
  std::vector<FoldTruth> folds;      // by increasing arc length
  std::vector<LesionTruth> lesions;  // the hero first
  std::vector<DistractorTruth> distractors;
  std::map<std::string, double> family;  // family phantoms: the scan-level draws

  // The lesion or distractor with this id, or null.
  const LesionTruth* find_lesion(std::string_view id) const;
  const DistractorTruth* find_distractor(std::string_view id) const;
};

// JSON with the keys "params", "geometry", "centerline", "folds", "lesions" and
// "distractors" (vectors as [x, y, z] arrays). Doubles round-trip exactly.
nlohmann::json truth_to_json(const PhantomTruth& truth);
// The inverse of truth_to_json. Throws InvalidInput naming the key path (for example
// "lesions[2].normal") when a key is missing, has the wrong type or an unknown value.
PhantomTruth truth_from_json(const nlohmann::json& json);

}  // namespace colonray
