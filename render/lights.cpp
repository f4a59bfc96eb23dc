#include "render/lights.h"

#include <algorithm>
#include <cmath>

#include "src/core/errors.h"

namespace colonray {

namespace {

void check_intensity(const glm::vec3& intensity, const char* light) {
  for (int c = 0; c < 3; ++c) {
    if (!(std::isfinite(intensity[c]) && intensity[c] >= 0.0f)) {
      throw InvalidInput(concat(light, ": intensity (", intensity.r, ", ", intensity.g, ", ",
                                intensity.b, ") must be finite and non-negative (linear RGB)"));
    }
  }
}

bool finite3(const glm::dvec3& v) {
  return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z);
}

}  // namespace

DirectionalLight::DirectionalLight(const DirectionalLightParams& params)
    : intensity_(params.intensity) {
  check_intensity(params.intensity, "directional light");
  if (params.direction) {
    const glm::dvec3& d = *params.direction;
    const double length = glm::length(d);
    if (!finite3(d) || !(length > 0.0)) {
      throw InvalidInput(concat("directional light: direction (", d.x, ", ", d.y, ", ", d.z,
                                ") must be a finite, non-zero world direction"));
    }
    towards_light_ = -d / length;
  }
}

LightSample DirectionalLight::sample(const ShadingPoint& point) const {
  LightSample s;
  s.direction = towards_light_ ? *towards_light_ : -point.view_plane_normal;
  s.intensity = intensity_;
  return s;
}

PointLight::PointLight(const PointLightParams& params)
    : position_(params.position),
      intensity_(params.intensity),
      falloff_distance_mm_(params.falloff_distance_mm) {
  check_intensity(params.intensity, "point light");
  if (position_ && !finite3(*position_)) {
    throw InvalidInput("point light: position must be finite (world LPS mm)");
  }
  if (!(std::isfinite(falloff_distance_mm_) && falloff_distance_mm_ >= 0.0)) {
    throw InvalidInput(concat("point light: falloff distance ", falloff_distance_mm_,
                              " mm must be finite and >= 0 (0 = no falloff)"));
  }
}

LightSample PointLight::sample(const ShadingPoint& point) const {
  const glm::dvec3 light = position_ ? *position_ : point.ray.origin;
  const glm::dvec3 to_light = light - point.hit.position;
  const double d = glm::length(to_light);
  LightSample s;
  // A light exactly at the shading point lights it head-on.
  s.direction = d > 0.0 ? to_light / d : -point.ray.direction;
  s.distance = d;
  s.intensity = intensity_;
  if (falloff_distance_mm_ > 0.0) {
    const double ratio = falloff_distance_mm_ / std::max(d, 1e-6);
    s.intensity *= static_cast<float>(ratio * ratio);
  }
  return s;
}

}  // namespace colonray
