// Cameras turn image positions into primary rays.
//
// Image conventions (DESIGN.md): pixel row 0 is the top of the image, rays pass
// through pixel centres ((x + 0.5, y + 0.5) for pixel (x, y)), right = forward × up.
#pragma once

#include <limits>
#include <optional>

#include <glm/glm.hpp>

#include "render/ray.h"
#include "render/ray_reach.h"

namespace colonray {

class Camera {
 public:
  virtual ~Camera() = default;
  virtual int width() const = 0;
  virtual int height() const = 0;
  // The ray through image position (x, y) in pixel units, (0, 0) being the top-left
  // corner of the image. Returns false where the camera sees nothing (e.g. the unused
  // squares of an unfolded-cube layout); `ray` is then unspecified.
  virtual bool generate_ray(double x, double y, Ray& ray) const = 0;
  // The view plane normal (unit, pointing away from the viewer into the scene) that
  // applies to `ray`: the camera's forward axis for a pinhole, the face's axis for an
  // unfolded cube. The ViewForum light and the rim term r' use it.
  virtual glm::dvec3 view_plane_normal(const Ray& ray) const = 0;
  // A convex region holding every ray generate_ray gives for positions inside the image
  // (render/ray_reach.h), with kRayReachMarginMm to spare; empty when the camera cannot
  // bound its rays so (the default).
  virtual std::optional<RayReach> primary_reach() const { return std::nullopt; }
};

struct PinholeCameraParams {
  glm::dvec3 position{0.0};            // world LPS mm
  glm::dvec3 look_at{0.0, 0.0, 1.0};   // world LPS mm
  glm::dvec3 up{0.0, -1.0, 0.0};       // world direction, need not be unit
  double fov_degrees = 60.0;           // vertical field of view
  int width = 512;
  int height = 512;
};

class PinholeCamera final : public Camera {
 public:
  // Throws InvalidInput if position == look_at, up is parallel to the view direction,
  // the field of view is outside (0, 180) degrees or a size is not positive.
  explicit PinholeCamera(const PinholeCameraParams& params);
  int width() const override { return params_.width; }
  int height() const override { return params_.height; }
  // Inline: the integrator calls it on the final type, once a pixel.
  bool generate_ray(double x, double y, Ray& ray) const override {
    const double aspect = static_cast<double>(params_.width) / static_cast<double>(params_.height);
    // Image plane at distance 1: x spans [-aspect, aspect]·tan, y spans [tan, -tan] top to bottom.
    const double sx = (2.0 * x / params_.width - 1.0) * aspect * tan_half_fov_;
    const double sy = (1.0 - 2.0 * y / params_.height) * tan_half_fov_;
    ray.origin = params_.position;
    ray.direction = glm::normalize(forward_ + sx * right_ + sy * up_);
    ray.tnear = 0.0;
    ray.tfar = std::numeric_limits<double>::infinity();
    return true;
  }
  glm::dvec3 view_plane_normal(const Ray&) const override { return forward_; }
  // The viewing pyramid: four planes through the position and the image's corner rays.
  std::optional<RayReach> primary_reach() const override;

  const PinholeCameraParams& params() const { return params_; }
  const glm::dvec3& forward() const { return forward_; }
  const glm::dvec3& right() const { return right_; }
  const glm::dvec3& up() const { return up_; }  // orthonormalised

 private:
  PinholeCameraParams params_;
  glm::dvec3 forward_, right_, up_;
  double tan_half_fov_ = 0.0;
};

}  // namespace colonray
