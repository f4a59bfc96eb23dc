// Internal to colonray_phantom: the few shape helpers the layout, the HU field and the
// truth share (phantom_layout.cpp, phantom_field.cpp, anatomy_truth.cpp).
#pragma once

#include <cmath>
#include <numbers>

#include <glm/glm.hpp>

#include "src/phantom/centerline_curve.h"

namespace colonray::phantom_shapes {

inline constexpr double kTwoPi = 2.0 * std::numbers::pi;
inline constexpr double kDeg = std::numbers::pi / 180.0;

// An angle in [-π, π).
inline double wrap_angle(double a) {
  a = std::fmod(a + std::numbers::pi, kTwoPi);
  if (a < 0.0) a += kTwoPi;
  return a - std::numbers::pi;
}

inline double mix(double a, double b, double t) {
  return a + t * (b - a);
}

// Wall point and inward normal of the un-lesioned wall (no folds, no lesions) at (s, θ):
// the surface f = d - r(s) = 0 with ∇f = e - r'(s) ∇s and ∇s = T / (1 - ρ·κ), ρ = r e.
inline void wall_frame(const CenterlineCurve& curve, double s, double theta, glm::dvec3& wall,
                glm::dvec3& normal) {
  const CenterlineSample c = curve.at(s);
  const glm::dvec3 e = std::cos(theta) * c.frame_u + std::sin(theta) * c.frame_v;
  wall = c.position + c.radius_mm * e;
  const double metric = 1.0 / std::max(1.0 - c.radius_mm * glm::dot(e, c.curvature), 0.1);
  normal = -glm::normalize(e - c.radius_slope * metric * c.tangent);
}

}  // namespace colonray::phantom_shapes
