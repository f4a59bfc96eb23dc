// The part of space the rays of one frame can reach, so the mesh path can build its BVH
// over only the triangles those rays can hit ("a scene computes only what it needs").
//
// A RayReach is a convex region, the intersection of half-spaces dot(normal, x) <= offset
// (world mm), that holds every ray segment a frame traces: a pinhole camera's primary
// rays lie in its viewing pyramid (Camera::primary_reach); a shader that traces
// secondary rays from hits inside the region widens it to hold those too
// (Shader::extend_reach), or says it cannot bound them. A triangle whose bounding box
// lies outside one of the half-spaces meets no ray of the frame, so leaving it out of the
// BVH changes no hit: the culling is exact, not an approximation.
#pragma once

#include <string>
#include <vector>

#include <glm/glm.hpp>

namespace colonray {

// Every plane of a reach is pushed out by this much beyond what its rays need, so that
// float rounding in Embree (about 1e-5 mm at colon coordinates) never meets its edge.
inline constexpr double kRayReachMarginMm = 1.0;

struct RayReach {
  struct Plane {
    glm::dvec3 normal{0.0};  // unit, pointing out of the region
    double offset = 0.0;     // mm: the region is dot(normal, x) <= offset
  };
  std::vector<Plane> planes;  // none: all of space

  // Grows the region by `mm` in every direction (rays that start inside and run at most
  // mm further). mm >= 0 and finite.
  void dilate(double mm);
  // Grows every half-space until it holds `point`, so a segment from a point of the
  // region to `point` lies inside (a shadow ray to a point light).
  void include(const glm::dvec3& point);
  // True if the axis-aligned box [lo, hi] lies entirely outside one half-space.
  bool excludes_box(const glm::dvec3& lo, const glm::dvec3& hi) const;
  // The planes as exact text, for stage keys.
  std::string key() const;
};

}  // namespace colonray
