// The lit wall every behind-the-wall and candidate shader draws on: the base Phong
// lighting split into what multiplies the wall colour and what is added to it.
//
// Composition with the lighting, not a copy of it (as render/curvature_shader.h): a base
// PhongShader (its parameters and lights, whatever lights, shadows or AO the lighting work
// puts into it) is linear in the wall colour C before its final clamp,
// I(C) = C ⊙ D + S. PhongLightingProbe recovers D (ambient + diffuse light) and S (the
// highlight) in one pass of the base's lights, shadow rays and AO, and every shader here is
//   colour = clamp(C ⊙ D·g + S)
// with its own wall colour C (and light gain g, 1 except for the candidate lighting
// style), or, for plain transparency, the composite of lit samples described at
// TransparencyShader.
#pragma once

#include <memory>

#include <glm/glm.hpp>

#include "render/phong_shader.h"
#include "render/shading.h"

namespace colonray {

// Lighting of the base look.

struct WallLighting {
  glm::vec3 diffuse{0.0f};   // D: ambient + diffuse light, multiplies the wall colour
  glm::vec3 specular{0.0f};  // S: the highlight, added
};

class PhongLightingProbe {
 public:
  // The probes validate the base as PhongShader does (InvalidInput).
  explicit PhongLightingProbe(const PhongShader& base);
  WallLighting evaluate(const ShadingPoint& point, const ShadingServices& services) const;
  const glm::vec3& wall_color() const { return wall_color_; }
  const glm::vec3& background() const { return background_; }
  // The base's rays (PhongShader::extend_reach).
  bool extend_reach(RayReach& reach) const { return base_->extend_reach(reach); }

 private:
  glm::vec3 wall_color_;
  glm::vec3 background_;
  std::unique_ptr<PhongShader> base_;  // D and S in one pass (PhongShader::shade_block_split)
};

// clamp(color ⊙ D·gain + S) per channel to [0, 1].
glm::vec3 lit_wall(const WallLighting& lighting, const glm::vec3& color, float gain = 1.0f);

// What a wall-colour shader gives a hit.
struct WallLook {
  glm::vec3 color{0.0f};  // C, linear RGB
  float light_gain = 1.0f;
};

// The base look with the wall colour of look() (the plain wall colour here; the
// behind-the-wall colour maps and the candidate tint override it).
class WallColorShader : public Shader {
 public:
  explicit WallColorShader(const PhongShader& base) : probe_(base) {}
  virtual WallLook look(const ShadingPoint& point, const ShadingServices& services) const;
  glm::vec3 shade(const ShadingPoint& point, const ShadingServices& services) const override;
  glm::vec3 background() const override { return probe_.background(); }
  // The probes march the volume, not the surface: only the lighting traces rays.
  bool extend_reach(RayReach& reach) const override { return probe_.extend_reach(reach); }
  const PhongLightingProbe& probe() const { return probe_; }

 protected:
  PhongLightingProbe probe_;
};

}  // namespace colonray
