#include "render/camera.h"

#include <array>
#include <cmath>
#include <limits>
#include <numbers>

#include "src/core/errors.h"
#include "src/core/geometry.h"

namespace colonray {

PinholeCamera::PinholeCamera(const PinholeCameraParams& params) : params_(params) {
  if (!finite3(params.position) || !finite3(params.look_at) || !finite3(params.up)) {
    throw InvalidInput("pinhole camera: position, look_at and up must be finite (world LPS mm)");
  }
  const glm::dvec3 view = params.look_at - params.position;
  const double view_length = glm::length(view);
  if (!(view_length > 0.0)) {
    throw InvalidInput(concat("pinhole camera: look_at equals position (", params.position.x, ", ",
                              params.position.y, ", ", params.position.z,
                              "); expected a point to look at away from the camera"));
  }
  const double up_length = glm::length(params.up);
  if (!(up_length > 0.0)) {
    throw InvalidInput("pinhole camera: up is the zero vector; expected a world direction");
  }
  forward_ = view / view_length;
  const glm::dvec3 side = glm::cross(forward_, params.up / up_length);
  const double side_length = glm::length(side);
  // sin of the angle between up and the view direction; 1e-6 rad is "parallel".
  if (!(side_length > 1e-6)) {
    throw InvalidInput(concat("pinhole camera: up (", params.up.x, ", ", params.up.y, ", ",
                              params.up.z,
                              ") is parallel to the view direction; expected an up vector "
                              "across the view"));
  }
  if (!(params.fov_degrees > 0.0 && params.fov_degrees < 180.0)) {
    throw InvalidInput(concat("pinhole camera: fov ", params.fov_degrees,
                              " degrees is outside (0, 180); expected the vertical field of view"));
  }
  if (params.width <= 0 || params.height <= 0) {
    throw InvalidInput(concat("pinhole camera: image size ", params.width, " x ", params.height,
                              " is not positive"));
  }
  right_ = side / side_length;             // right = forward × up
  up_ = glm::cross(right_, forward_);      // so that forward × up_ = right_ exactly
  tan_half_fov_ = std::tan(0.5 * params.fov_degrees * std::numbers::pi / 180.0);
}

std::optional<RayReach> PinholeCamera::primary_reach() const {
  // The corner rays in order around the image; every pixel's ray is a positive
  // combination of them, so it lies in the pyramid they span.
  const double w = params_.width, h = params_.height;
  const std::array<glm::dvec2, 4> corners{glm::dvec2(0.0, 0.0), glm::dvec2(w, 0.0), glm::dvec2(w, h), glm::dvec2(0.0, h)};
  std::array<glm::dvec3, 4> d;
  for (std::size_t i = 0; i < 4; ++i) {
    Ray ray;
    generate_ray(corners[i].x, corners[i].y, ray);
    d[i] = ray.direction;
  }
  RayReach reach;
  for (std::size_t i = 0; i < 4; ++i) {
    glm::dvec3 n = glm::cross(d[i], d[(i + 1) % 4]);
    const double length = glm::length(n);
    if (!(length > 0.0)) return std::nullopt;  // a degenerate pyramid: do not bound
    n /= length;
    if (glm::dot(n, forward_) > 0.0) n = -n;  // outward: the view direction is inside
    reach.planes.push_back({n, glm::dot(n, params_.position) + kRayReachMarginMm});
  }
  return reach;
}

}  // namespace colonray
