// Candidate visualization (thesis §6.1): the wall within a standard polyp radius of each
// lesion candidate (features/candidates.h, `colonray candidates` output) is tinted,
// scaled by the candidate's score (its confidence) — realistic veins from 3D Perlin
// noise (§6.1.1, figure 6.2), a plain meta colour (§6.1.2, figure 6.4) or a subtle
// lighting change (§6.1.2, last paragraph).
//
// Weight of a hit at distance r (mm) from a candidate centre of score s:
//   w = s · (1 − smoothstep(radius − edge, radius, r)),
// exactly 0 at and beyond the radius; over several candidates the largest weight wins.
// Styles (C the wall colour of the inner shader, W = strength · w):
//   kVeins:    c = 1 − |p| with p the fractal Perlin noise at the hit (octaves, frequency
//              per mm), optionally sharpened as c^k, k = vein_sharpness (1, the thesis's
//              c of figure 6.3, by default); C' = mix(mix(C, color, W), vein_color, W·c^k):
//              a reddish polyp with darker veins.
//   kMeta:     C' = mix(C, meta_color, W).
//   kLighting: C unchanged, light gain 1 + lighting_gain·W (the base lights brighten).
// Composes with any WallColorShader (the plain wall, threshold projection, wall
// thickness, transparency colour mapping), whose lighting it keeps.
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include <glm/glm.hpp>

#include "features/candidates.h"
#include "render/behind_wall.h"
#include "render/perlin_noise.h"

namespace colonray {

enum class CandidateStyle : std::uint8_t { kVeins, kMeta, kLighting };

struct CandidateVisualParams {
  CandidateStyle style = CandidateStyle::kVeins;
  // A standard polyp of 10 mm (the "typical polyp size of 10mm" of Summers 2000 the thesis
  // cites in §3.1; flat lesions are 6-10 mm, §8.3): radius 5 mm.
  double radius_mm = 5.0;
  double edge_mm = 1.5;       // width of the smooth falloff inside the radius, (0, radius]
  double min_score = 0.0;     // candidates scoring below this are not shown
  float strength = 1.0f;      // [0, 1]
  glm::vec3 polyp_color{0.72f, 0.16f, 0.12f};  // veins: reddish polyp
  glm::vec3 vein_color{0.30f, 0.02f, 0.04f};   // veins: darker red
  glm::vec3 meta_color{0.10f, 0.55f, 0.95f};   // meta: a blue that is not tissue
  float lighting_gain = 0.35f;                 // lighting: +35 % light at full weight
  int octaves = 4;
  double frequency = 0.8;                      // per mm, first octave
  double vein_sharpness = 1.0;                 // exponent k on c, >= 1; 1: the thesis
  std::uint64_t seed = 1;                      // Perlin permutation
};

class CandidateShader final : public WallColorShader {
 public:
  // Throws InvalidInput for a radius that is not positive and finite, an edge outside
  // (0, radius], a strength outside [0, 1], negative or non-finite colours or gain,
  // bad noise parameters (PerlinNoise::fractal) or a null inner shader.
  CandidateShader(const CandidateVisualParams& params, std::vector<Candidate> candidates,
                  std::unique_ptr<WallColorShader> inner, const PhongShader& base);

  // The weight w (above) at a world point, [0, 1].
  double weight(const glm::dvec3& position) const;
  WallLook look(const ShadingPoint& point, const ShadingServices& services) const override;
  AttributeMask required_attributes() const override { return inner_->required_attributes(); }
  bool extend_reach(RayReach& reach) const override {
    return WallColorShader::extend_reach(reach) && inner_->extend_reach(reach);
  }
  std::size_t candidate_count() const { return candidates_.size(); }

 private:
  CandidateVisualParams params_;
  std::vector<Candidate> candidates_;  // those scoring at least min_score
  std::unique_ptr<WallColorShader> inner_;
  PerlinNoise noise_;
};

}  // namespace colonray
