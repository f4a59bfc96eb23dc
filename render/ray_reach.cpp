#include "render/ray_reach.h"

#include <cmath>
#include <cstdio>

#include "src/core/check.h"

namespace colonray {

void RayReach::dilate(double mm) {
  CHECK(mm >= 0.0 && std::isfinite(mm), "RayReach::dilate by ", mm, " mm");
  for (Plane& p : planes) p.offset += mm;
}

void RayReach::include(const glm::dvec3& point) {
  for (Plane& p : planes) p.offset = std::max(p.offset, glm::dot(p.normal, point));
}

bool RayReach::excludes_box(const glm::dvec3& lo, const glm::dvec3& hi) const {
  for (const Plane& p : planes) {
    // The box corner furthest into the half-space (smallest dot product with the normal).
    const glm::dvec3 inner(p.normal.x >= 0.0 ? lo.x : hi.x, p.normal.y >= 0.0 ? lo.y : hi.y,
                           p.normal.z >= 0.0 ? lo.z : hi.z);
    if (glm::dot(p.normal, inner) > p.offset) return true;
  }
  return false;
}

std::string RayReach::key() const {
  std::string key = "reach";
  char text[160];
  for (const Plane& p : planes) {
    std::snprintf(text, sizeof text, " [%a %a %a %a]", p.normal.x, p.normal.y, p.normal.z, p.offset);
    key += text;
  }
  return key;
}

}  // namespace colonray
