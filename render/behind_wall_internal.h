// Parameter checks and hit helpers shared by the behind-the-wall sources
// (render/behind_wall.h); not part of their interface.
#pragma once

#include <cmath>

#include <glm/glm.hpp>

#include "render/shading.h"
#include "src/core/check.h"
#include "src/core/errors.h"
#include "src/core/volume.h"

namespace colonray::behind_wall_internal {

inline void check_positive(double v, const char* what) {
  if (!std::isfinite(v) || !(v > 0.0)) {
    throw InvalidInput(concat(what, " ", v, "; expected a positive, finite value"));
  }
}

inline void check_strength(float s, const char* what) {
  if (!(s >= 0.0f && s <= 1.0f)) throw InvalidInput(concat(what, " ", s, "; expected 0 to 1"));
}

inline void check_color(const glm::vec3& c, const char* what) {
  for (int i = 0; i < 3; ++i) {
    if (!std::isfinite(c[i]) || c[i] < 0.0f) {
      throw InvalidInput(concat(what, " (", c.r, ", ", c.g, ", ", c.b, ") must be finite and non-negative"));
    }
  }
}

inline const Volume& volume_of(const ShadingServices& services) {
  CHECK(services.volume != nullptr, "behind-the-wall shading needs the HU volume in ShadingServices");
  return *services.volume;
}

// The unit normal into the tissue at a hit (−N; N points into the lumen).
inline glm::dvec3 inward_normal(const SurfaceHit& hit) {
  const double len = glm::length(hit.normal);
  if (!(len > 0.0) || !std::isfinite(len)) return glm::dvec3(0.0);
  return -hit.normal / len;
}

}  // namespace colonray::behind_wall_internal
