// Light variants (the interface is render/light.h).
#pragma once

#include <optional>

#include <glm/glm.hpp>

#include "render/light.h"

namespace colonray {

struct DirectionalLightParams {
  // World direction the light travels in (need not be unit). Unset: along the view plane
  // normal of each ray, i.e. travelling with the camera's forward axis, L = -view plane
  // normal — the ViewForum light (thesis §4.2, §5.1.2).
  std::optional<glm::dvec3> direction;
  glm::vec3 intensity{1.0f};  // linear RGB
};

// A light at infinity (thesis §5.1.2): the same direction and intensity everywhere.
class DirectionalLight final : public Light {
 public:
  // Throws InvalidInput if the direction is zero or not finite, or an intensity
  // component is negative or not finite.
  explicit DirectionalLight(const DirectionalLightParams& params);
  LightSample sample(const ShadingPoint& point) const override;
  bool follows_view() const { return !towards_light_.has_value(); }

 private:
  std::optional<glm::dvec3> towards_light_;  // unit, -travel direction
  glm::vec3 intensity_;
};

struct PointLightParams {
  // World position, mm. Unset: at the camera, i.e. the primary ray's origin (thesis
  // §5.1.1, the light rays coincide with the camera rays).
  std::optional<glm::dvec3> position;
  glm::vec3 intensity{1.0f};  // linear RGB, at falloff_distance_mm if that is set
  // 0: no falloff (the thesis's point light). > 0: inverse-square falloff,
  // intensity · (falloff_distance_mm / d)², d floored at 1e-6 mm.
  double falloff_distance_mm = 0.0;
};

class PointLight final : public Light {
 public:
  // Throws InvalidInput if the position is not finite, an intensity component is
  // negative or not finite, or the falloff distance is negative or not finite.
  explicit PointLight(const PointLightParams& params);
  LightSample sample(const ShadingPoint& point) const override;
  bool at_camera() const { return !position_.has_value(); }

 private:
  std::optional<glm::dvec3> position_;
  glm::vec3 intensity_;
  double falloff_distance_mm_;
};

}  // namespace colonray
