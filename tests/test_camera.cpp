#include "render/camera.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <string>

#include <gtest/gtest.h>

#include "src/core/errors.h"

namespace colonray {
namespace {

constexpr double kPi = std::numbers::pi;

double degrees_between(const glm::dvec3& a, const glm::dvec3& b) {
  return std::acos(std::clamp(glm::dot(glm::normalize(a), glm::normalize(b)), -1.0, 1.0)) * 180.0 / kPi;
}

void expect_near(const glm::dvec3& a, const glm::dvec3& b, double tol, const char* what) {
  EXPECT_NEAR(a.x, b.x, tol) << what;
  EXPECT_NEAR(a.y, b.y, tol) << what;
  EXPECT_NEAR(a.z, b.z, tol) << what;
}

PinholeCameraParams oblique_params() {
  PinholeCameraParams p;
  p.position = {120.0, -80.0, 300.0};
  p.look_at = {150.0, -60.0, 340.0};
  p.up = {0.3, -1.0, 0.2};  // not orthogonal to the view, not unit
  p.fov_degrees = 70.0;
  p.width = 320;
  p.height = 200;
  return p;
}

TEST(PinholeCamera, BasisIsOrthonormalWithRightEqualForwardCrossUp) {
  const PinholeCameraParams p = oblique_params();
  const PinholeCamera camera(p);
  const glm::dvec3 expected_forward = glm::normalize(p.look_at - p.position);
  expect_near(camera.forward(), expected_forward, 1e-14, "forward");
  expect_near(camera.right(), glm::cross(camera.forward(), camera.up()), 1e-14, "right = f x up");
  // The orthonormalised up stays in the plane of forward and the given up, on its side.
  EXPECT_GT(glm::dot(camera.up(), p.up), 0.0);
  EXPECT_NEAR(glm::dot(camera.right(), p.up), 0.0, 1e-12);
  EXPECT_NEAR(glm::length(camera.up()), 1.0, 1e-14);
  EXPECT_NEAR(glm::length(camera.right()), 1.0, 1e-14);
  EXPECT_NEAR(glm::dot(camera.up(), camera.forward()), 0.0, 1e-14);
  expect_near(camera.view_plane_normal(Ray{}), camera.forward(), 0.0, "view plane normal");
}

TEST(PinholeCamera, LpsDefaultHasRightAlongPlusX) {
  // Looking along +z (feet to head... superior) with up = -y (anterior): right = f x up = +x.
  PinholeCameraParams p;
  const PinholeCamera camera(p);
  expect_near(camera.right(), {1.0, 0.0, 0.0}, 1e-15, "right");
  expect_near(camera.up(), {0.0, -1.0, 0.0}, 1e-15, "up");
}

TEST(PinholeCamera, CentreRayIsForwardFromThePosition) {
  const PinholeCameraParams p = oblique_params();
  const PinholeCamera camera(p);
  Ray ray;
  ASSERT_TRUE(camera.generate_ray(p.width / 2.0, p.height / 2.0, ray));
  expect_near(ray.origin, p.position, 0.0, "origin");
  expect_near(ray.direction, camera.forward(), 1e-14, "centre direction");
  EXPECT_EQ(ray.tnear, 0.0);
  EXPECT_TRUE(std::isinf(ray.tfar));
}

TEST(PinholeCamera, EdgeRaysSpanTheVerticalFovAndTheAspectScaledHorizontalAngle) {
  const PinholeCameraParams p = oblique_params();
  const PinholeCamera camera(p);
  const double half_v = p.fov_degrees / 2.0;
  const double aspect = static_cast<double>(p.width) / p.height;
  const double half_h = std::atan(aspect * std::tan(half_v * kPi / 180.0)) * 180.0 / kPi;
  Ray top, bottom, left, right, corner;
  camera.generate_ray(p.width / 2.0, 0.0, top);
  camera.generate_ray(p.width / 2.0, p.height, bottom);
  camera.generate_ray(0.0, p.height / 2.0, left);
  camera.generate_ray(p.width, p.height / 2.0, right);
  camera.generate_ray(0.0, 0.0, corner);
  EXPECT_NEAR(degrees_between(top.direction, camera.forward()), half_v, 1e-10);
  EXPECT_NEAR(degrees_between(bottom.direction, camera.forward()), half_v, 1e-10);
  EXPECT_NEAR(degrees_between(left.direction, camera.forward()), half_h, 1e-10);
  EXPECT_NEAR(degrees_between(right.direction, camera.forward()), half_h, 1e-10);
  // Row 0 is the top: the top edge ray leans towards up, the left edge ray away from right.
  EXPECT_GT(glm::dot(top.direction, camera.up()), 0.0);
  EXPECT_LT(glm::dot(bottom.direction, camera.up()), 0.0);
  EXPECT_LT(glm::dot(left.direction, camera.right()), 0.0);
  EXPECT_GT(glm::dot(right.direction, camera.right()), 0.0);
  // The top-left corner: both tangents at once.
  const glm::dvec3 d = corner.direction / glm::dot(corner.direction, camera.forward());
  EXPECT_NEAR(glm::dot(d, camera.up()), std::tan(half_v * kPi / 180.0), 1e-12);
  EXPECT_NEAR(glm::dot(d, camera.right()), -aspect * std::tan(half_v * kPi / 180.0), 1e-12);
}

TEST(PinholeCamera, PixelCentresAreEquallySpacedOnTheImagePlane) {
  PinholeCameraParams p = oblique_params();
  p.width = 4;
  p.height = 2;
  p.fov_degrees = 90.0;  // tan(45°) = 1: the image plane at distance 1 spans [-1, 1] vertically
  const PinholeCamera camera(p);
  for (int y = 0; y < p.height; ++y) {
    for (int x = 0; x < p.width; ++x) {
      Ray ray;
      ASSERT_TRUE(camera.generate_ray(x + 0.5, y + 0.5, ray));
      EXPECT_NEAR(glm::length(ray.direction), 1.0, 1e-14);
      const glm::dvec3 d = ray.direction / glm::dot(ray.direction, camera.forward());
      // Plane coordinates of pixel centres: x in {-1.5, -0.5, 0.5, 1.5}, y in {0.5, -0.5}.
      EXPECT_NEAR(glm::dot(d, camera.right()), -1.5 + x, 1e-12) << "pixel " << x << ", " << y;
      EXPECT_NEAR(glm::dot(d, camera.up()), 0.5 - y, 1e-12) << "pixel " << x << ", " << y;
    }
  }
}

TEST(PinholeCamera, RejectsBadParameters) {
  PinholeCameraParams p;
  p.look_at = p.position;
  EXPECT_THROW(PinholeCamera{p}, InvalidInput);
  p = PinholeCameraParams{};
  p.up = {0.0, 0.0, 2.0};  // along the view direction
  EXPECT_THROW(PinholeCamera{p}, InvalidInput);
  p.up = {0.0, 0.0, 0.0};
  EXPECT_THROW(PinholeCamera{p}, InvalidInput);
  p = PinholeCameraParams{};
  for (double fov : {0.0, -10.0, 180.0, 200.0, std::nan("")}) {
    p.fov_degrees = fov;
    EXPECT_THROW(PinholeCamera{p}, InvalidInput) << "fov " << fov;
  }
  p = PinholeCameraParams{};
  p.width = 0;
  EXPECT_THROW(PinholeCamera{p}, InvalidInput);
  p = PinholeCameraParams{};
  p.position.x = std::numeric_limits<double>::infinity();
  EXPECT_THROW(PinholeCamera{p}, InvalidInput);
  p = PinholeCameraParams{};
  p.up = {0.0, 0.0, 1.0};
  try {
    PinholeCamera camera(p);
    FAIL() << "up parallel to the view accepted";
  } catch (const InvalidInput& e) {
    EXPECT_NE(std::string(e.what()).find("up"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace colonray
