#include "render/lights.h"

#include <algorithm>
#include <cmath>

#include "src/core/errors.h"
#include "src/core/geometry.h"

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

TubeLight::TubeLight(std::shared_ptr<const PolylineNearest> centerline, const glm::vec3& intensity,
                     double falloff_distance_mm)
    : centerline_(std::move(centerline)), intensity_(intensity), falloff_distance_mm_(falloff_distance_mm) {
  if (!centerline_) throw InvalidInput("tube light: no centerline");
  check_intensity(intensity, "tube light");
  if (!(std::isfinite(falloff_distance_mm_) && falloff_distance_mm_ >= 0.0)) {
    throw InvalidInput(concat("tube light: falloff distance ", falloff_distance_mm_,
                              " mm must be finite and >= 0 (0 = no falloff)"));
  }
}

LightSample TubeLight::sample(const ShadingPoint& point) const {
  const PolylinePoint nearest = centerline_->nearest(point.hit.position);
  return light_sample_at_distance(point, nearest.position - point.hit.position, nearest.distance_mm, intensity_,
                            falloff_distance_mm_);
}

LightSet::LightSet(std::span<const std::shared_ptr<const Light>> lights) {
  lights_.reserve(lights.size());
  for (std::size_t i = 0; i < lights.size(); ++i) {
    const Light* light = lights[i].get();
    if (!light) throw InvalidInput(concat("light ", i, " is null"));
    if (const auto* d = dynamic_cast<const DirectionalLight*>(light)) {
      lights_.emplace_back(*d);
    } else if (const auto* p = dynamic_cast<const PointLight*>(light)) {
      lights_.emplace_back(*p);
    } else if (const auto* t = dynamic_cast<const TubeLight*>(light)) {
      lights_.emplace_back(*t);
    } else {
      throw InvalidInput(concat("light ", i, " is of a kind LightSet does not list; expected a directional, point or "
                                "tube light"));
    }
  }
}

std::vector<std::shared_ptr<const Light>> make_three_point_lights(const ThreePointParams& p) {
  check_intensity(p.intensity, "three-point lighting");
  if (!(std::isfinite(p.light_distance_mm) && p.light_distance_mm > 0.0)) {
    throw InvalidInput(concat("three-point lighting: light distance ", p.light_distance_mm,
                              " mm must be positive and finite"));
  }
  const double total = p.key_share + p.fill_share;
  if (!(p.key_share >= 0.0 && p.fill_share >= 0.0 && total > 0.0 && std::isfinite(total))) {
    throw InvalidInput(concat("three-point lighting: key share ", p.key_share, " and fill share ", p.fill_share,
                              " must be >= 0 and not both 0"));
  }
  if (!(std::isfinite(p.back_intensity) && p.back_intensity >= 0.0)) {
    throw InvalidInput(concat("three-point lighting: back intensity ", p.back_intensity, " must be finite and >= 0"));
  }
  if (p.back_light == BackLight::kPoint && !(std::isfinite(p.back_distance_mm) && p.back_distance_mm > 0.0)) {
    throw InvalidInput(concat("three-point lighting: back light distance ", p.back_distance_mm,
                              " mm must be positive and finite"));
  }
  const double f_len = glm::length(p.forward);
  if (!finite3(p.camera_position) || !finite3(p.forward) || !finite3(p.up) || !(f_len > 0.0)) {
    throw InvalidInput("three-point lighting: the camera frame must be finite with a non-zero forward");
  }
  const glm::dvec3 forward = p.forward / f_len;
  const glm::dvec3 right_raw = glm::cross(forward, p.up);  // right = forward x up (DESIGN.md)
  if (!(glm::length(right_raw) > 1e-9)) throw InvalidInput("three-point lighting: up is parallel to forward");
  const glm::dvec3 right = glm::normalize(right_raw);
  const glm::dvec3 up = glm::cross(right, forward);
  const glm::dvec3 key_offset = glm::normalize(up - right) * p.light_distance_mm;  // up left
  auto share = [&](double s) { return p.intensity * static_cast<float>(s / total); };
  PointLightParams key;
  key.position = p.camera_position + key_offset;
  key.intensity = share(p.key_share);
  PointLightParams fill;
  fill.position = p.camera_position - key_offset;  // opposite the key across the camera
  fill.intensity = share(p.fill_share);
  const glm::vec3 back_intensity = p.intensity * static_cast<float>(p.back_intensity);
  std::shared_ptr<const Light> back;
  if (p.back_light == BackLight::kPoint) {
    PointLightParams point;
    point.position = p.camera_position + p.back_distance_mm * forward;
    point.intensity = back_intensity;
    back = std::make_shared<PointLight>(point);
  } else {
    DirectionalLightParams directional;
    directional.direction = -forward;  // from ahead, towards the camera
    directional.intensity = back_intensity;
    back = std::make_shared<DirectionalLight>(directional);
  }
  return {std::make_shared<PointLight>(key), std::make_shared<PointLight>(fill), std::move(back)};
}

}  // namespace colonray
