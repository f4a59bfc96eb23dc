// Light variants (the interface is render/light.h).
#pragma once

#include <algorithm>
#include <cstdint>
#include <memory>
#include <new>
#include <optional>
#include <span>
#include <variant>
#include <vector>

#include <glm/glm.hpp>

#include "render/light.h"
#include "render/polyline_nearest.h"

namespace colonray {

// A light at `to_light` (d = its length) from the shading point: unit direction, distance
// and the intensity with the inverse-square falloff (none when falloff_distance_mm is 0).
// A light exactly at the point lights it head-on. (Point and tube lights.)
inline LightSample light_sample_at_distance(const ShadingPoint& point, const glm::dvec3& to_light, double d,
                                            const glm::vec3& intensity, double falloff_distance_mm) {
  LightSample s;
  s.direction = d > 0.0 ? to_light / d : -point.ray.direction;
  s.distance = d;
  s.intensity = intensity;
  if (falloff_distance_mm > 0.0) {
    const double ratio = falloff_distance_mm / std::max(d, 1e-6);
    s.intensity *= static_cast<float>(ratio * ratio);
  }
  return s;
}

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
  LightSample sample(const ShadingPoint& point) const override {
    LightSample s;
    s.direction = towards_light_ ? *towards_light_ : -point.view_plane_normal;
    s.intensity = intensity_;
    return s;
  }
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
  LightSample sample(const ShadingPoint& point) const override {
    const glm::dvec3 light = position_ ? *position_ : point.ray.origin;
    const glm::dvec3 to_light = light - point.hit.position;
    return light_sample_at_distance(point, to_light, glm::length(to_light), intensity_, falloff_distance_mm_);
  }
  bool at_camera() const { return !position_.has_value(); }
  Reach shadow_reach() const override {
    return position_ ? Reach{Reach::Kind::kPoint, *position_} : Reach{Reach::Kind::kAtCamera, glm::dvec3(0.0)};
  }

 private:
  std::optional<glm::dvec3> position_;
  glm::vec3 intensity_;
  double falloff_distance_mm_;
};

// Tube light (thesis §5.1.3): a light along the lumen centerline; each shading point is
// lit by the nearest point of the polyline, treated as a point light there (direction
// and distance to that point; intensity with the PointLight falloff rule).
class TubeLight final : public Light {
 public:
  // Throws InvalidInput if `centerline` is null or the intensity or falloff is invalid
  // (as PointLight).
  TubeLight(std::shared_ptr<const PolylineNearest> centerline, const glm::vec3& intensity,
            double falloff_distance_mm = 0.0);
  LightSample sample(const ShadingPoint& point) const override;
  const PolylineNearest& centerline() const { return *centerline_; }

 private:
  std::shared_ptr<const PolylineNearest> centerline_;
  glm::vec3 intensity_;
  double falloff_distance_mm_;
};

// Three-point lighting fixed to the camera (thesis §5.1.4): a key light up and to the
// left of the camera and a fill light opposite it (down and to the right), both point
// lights at distance `light_distance_mm` from the camera (the thesis: a quarter of the
// wall distance), and a back light that lights the rims of surfaces turned away from the
// viewer. The thesis made "the total intensity of the two lights" (key and fill) equal
// the single light's: key = key_share · I, fill = fill_share · I with the two shares
// normalised to sum 1. The back light is separate, back_intensity · I:
//  - kDirectional (the thesis's first back light): shining from ahead towards the camera,
//    travelling along −forward;
//  - kPoint (the thesis's second try, "replacing it with a point light"): a point light
//    on the view axis `back_distance_mm` ahead of the camera, no falloff.
enum class BackLight : std::uint8_t { kDirectional, kPoint };
struct ThreePointParams {
  glm::dvec3 camera_position{0.0};
  glm::dvec3 forward{0.0, 0.0, 1.0};  // unit view direction
  glm::dvec3 up{0.0, -1.0, 0.0};      // unit, orthogonal to forward
  double light_distance_mm = 5.0;     // > 0
  glm::vec3 intensity{1.0f};          // the single light's, linear RGB
  double key_share = 0.6;
  double fill_share = 0.4;
  double back_intensity = 0.2;        // × intensity, >= 0
  BackLight back_light = BackLight::kDirectional;
  double back_distance_mm = 20.0;     // kPoint: > 0
};
// The key, fill and back lights, in that order. Throws InvalidInput for a non-positive
// distance, a negative share, key and fill shares summing to 0, a negative or non-finite
// back intensity, or an invalid frame.
std::vector<std::shared_ptr<const Light>> make_three_point_lights(const ThreePointParams& params);

// The light kinds above as a closed set: a shader's block loop picks the kind once per
// light and block (std::visit) and samples every point of the block with a direct,
// inlinable call, where the Light interface would cost a virtual call per point and
// light. The samples equal Light::sample() bit for bit (the same functions).
class LightSet {
 public:
  using Kind = std::variant<DirectionalLight, PointLight, TubeLight>;
  LightSet() = default;
  // Copies of `lights`; throws InvalidInput for a null light or one of another kind
  // (every kind must be listed in Kind).
  explicit LightSet(std::span<const std::shared_ptr<const Light>> lights);
  std::size_t size() const { return lights_.size(); }
  bool empty() const { return lights_.empty(); }
  // Writes light `index`'s sample at *points[p] to out[p] (storage for points.size()
  // samples, which may be uninitialised).
  void sample_block(std::size_t index, std::span<const ShadingPoint* const> points, LightSample* out) const {
    std::visit(
        [&](const auto& light) {
          for (std::size_t p = 0; p < points.size(); ++p) ::new (static_cast<void*>(out + p)) LightSample(light.sample(*points[p]));
        },
        lights_[index]);
  }

 private:
  std::vector<Kind> lights_;
};

}  // namespace colonray
