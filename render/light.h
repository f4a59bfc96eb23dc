// Lights: what arrives at a shading point from one light source.
//
// The interface is deliberately small (pbrt's base/light.h beside lights.cpp): a light
// says, for a shading point, the unit direction towards it, how far away it is (so a
// shadow ray knows where to stop; +inf for a directional light) and the linear RGB
// intensity arriving there. Directional and point lights live in render/lights.h; the
// lighting-model work adds tube, three-point and rim lights and shadows behind the same
// interface (DESIGN.md, technique catalogue 5.1, 5.2).
#pragma once

#include <limits>

#include <glm/glm.hpp>

#include "render/shading.h"

namespace colonray {

struct LightSample {
  glm::dvec3 direction{0.0, 0.0, 1.0};  // unit, from the shading point towards the light
  double distance = std::numeric_limits<double>::infinity();  // mm; +inf: directional
  glm::vec3 intensity{0.0f};            // incident linear RGB
};

class Light {
 public:
  virtual ~Light() = default;
  // The light arriving at point.hit.position (point.hit.hit is true). Thread-safe.
  virtual LightSample sample(const ShadingPoint& point) const = 0;
  // Where every shadow ray towards this light ends, so a frame can bound the surface its
  // rays reach (render/ray_reach.h): kPoint at `position` for a point light, kAtCamera
  // for one at the primary ray's origin; kUnbounded (the default) for lights with no
  // single position (a directional light's rays run to infinity).
  struct Reach {
    enum class Kind { kUnbounded, kAtCamera, kPoint };
    Kind kind = Kind::kUnbounded;
    glm::dvec3 position{0.0};  // world mm, for kPoint
  };
  virtual Reach shadow_reach() const { return {}; }
};

}  // namespace colonray
