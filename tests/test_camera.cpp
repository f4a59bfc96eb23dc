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

TEST(RayReach, PinholePyramidHoldsEveryPixelRayAndExcludesWhatLiesBehindOrBeside) {
  PinholeCameraParams p;
  p.position = {10.0, -5.0, 3.0};
  p.look_at = {40.0, 20.0, -7.0};
  p.up = {0.0, 0.0, 1.0};
  p.fov_degrees = 60.0;
  p.width = 40;
  p.height = 24;  // not square: the horizontal extent differs from the vertical one
  const PinholeCamera camera(p);
  const std::optional<RayReach> reach = camera.primary_reach();
  ASSERT_TRUE(reach.has_value());
  ASSERT_EQ(reach->planes.size(), 4u);
  // Points along every pixel's ray (corners of the image included) are inside: a box of
  // zero size there is not excluded.
  for (int y = 0; y <= p.height; y += 4) {
    for (int x = 0; x <= p.width; x += 5) {
      Ray ray;
      ASSERT_TRUE(camera.generate_ray(x, y, ray));
      for (const double t : {0.0, 0.5, 10.0, 1000.0}) {
        const glm::dvec3 q = ray.origin + t * ray.direction;
        EXPECT_FALSE(reach->excludes_box(q, q)) << "pixel (" << x << ", " << y << ") at t = " << t;
      }
    }
  }
  // Behind the camera, and beside the image at 2 margins out, are excluded.
  const glm::dvec3 behind = p.position - 50.0 * camera.forward();
  EXPECT_TRUE(reach->excludes_box(behind - 1.0, behind + 1.0));
  Ray corner;
  camera.generate_ray(0.0, 0.0, corner);
  const glm::dvec3 beside = p.position + 100.0 * corner.direction - (2.0 * kRayReachMarginMm + 5.0) * camera.right();
  EXPECT_TRUE(reach->excludes_box(beside, beside));
  // A box that straddles the pyramid's edge is kept.
  const glm::dvec3 on_edge = p.position + 100.0 * corner.direction;
  EXPECT_FALSE(reach->excludes_box(on_edge - 10.0, on_edge + 10.0));
}

TEST(RayReach, IncludeAndDilateGrowEveryHalfSpaceJustEnough) {
  RayReach reach;
  reach.planes.push_back({{1.0, 0.0, 0.0}, 2.0});   // x <= 2
  reach.planes.push_back({{0.0, -1.0, 0.0}, 0.0});  // y >= 0
  EXPECT_TRUE(reach.excludes_box({2.5, 1.0, 0.0}, {3.0, 2.0, 0.0}));
  reach.include({5.0, -3.0, 0.0});  // x <= 5, y >= -3
  EXPECT_DOUBLE_EQ(reach.planes[0].offset, 5.0);
  EXPECT_DOUBLE_EQ(reach.planes[1].offset, 3.0);
  EXPECT_FALSE(reach.excludes_box({2.5, 1.0, 0.0}, {3.0, 2.0, 0.0}));
  reach.include({0.0, 1.0, 0.0});  // already inside: nothing moves
  EXPECT_DOUBLE_EQ(reach.planes[0].offset, 5.0);
  EXPECT_DOUBLE_EQ(reach.planes[1].offset, 3.0);
  reach.dilate(1.5);
  EXPECT_FALSE(reach.excludes_box({6.4, 0.0, 0.0}, {6.4, 0.0, 0.0}));
  EXPECT_TRUE(reach.excludes_box({6.6, 0.0, 0.0}, {7.0, 0.0, 0.0}));
  EXPECT_TRUE(reach.excludes_box({0.0, -4.6, 0.0}, {0.0, -4.6, 0.0}));
  EXPECT_NE(reach.key(), RayReach{}.key());
}

}  // namespace
}  // namespace colonray
