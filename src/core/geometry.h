// Small geometric helpers shared by the phantom, features and render.
#pragma once

#include <algorithm>
#include <cmath>

#include <glm/glm.hpp>

namespace colonray {

// True when every component is finite (no NaN, no infinity).
inline bool finite3(const glm::dvec3& v) { return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z); }

// Unit u, v with (u, v, n) orthonormal, around unit n (Duff et al., "Building an
// orthonormal basis, revisited", JCGT 2017): continuous, no branch on a threshold.
inline void orthonormal_basis(const glm::dvec3& n, glm::dvec3& u, glm::dvec3& v) {
  const double sign = std::copysign(1.0, n.z);
  const double a = -1.0 / (sign + n.z);
  const double b = n.x * n.y * a;
  u = glm::dvec3(1.0 + sign * n.x * n.x * a, sign * b, -sign * n.x);
  v = glm::dvec3(b, sign + n.y * n.y * a, -n.y);
}

// The parameter t in [0, 1] of the point a + t·ab of segment [a, a + ab] closest to p;
// 0 for a degenerate segment (ab = 0). The one kernel of every nearest-point-on-polyline
// search (src/phantom/centerline_curve.h, features/centerline.cpp, render/polyline_nearest.cpp).
inline double closest_segment_parameter(const glm::dvec3& p, const glm::dvec3& a, const glm::dvec3& ab) {
  const double len_sq = glm::dot(ab, ab);
  return len_sq > 0.0 ? std::clamp(glm::dot(p - a, ab) / len_sq, 0.0, 1.0) : 0.0;
}

}  // namespace colonray
