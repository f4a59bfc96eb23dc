// Unfolded cube camera: a bijection between directions and the cross of six faces.
#include "render/unfolded_cube_camera.h"

#include <cmath>
#include <numbers>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "src/core/errors.h"
#include "src/core/random.h"

namespace colonray {
namespace {

constexpr double kPi = std::numbers::pi;

double angle_between(const glm::dvec3& a, const glm::dvec3& b) {
  return std::atan2(glm::length(glm::cross(a, b)), glm::dot(a, b));
}

UnfoldedCubeCameraParams oblique_params(int face_size) {
  UnfoldedCubeCameraParams p;
  p.position = {12.0, -40.0, 250.0};
  p.look_at = p.position + glm::dvec3(0.3, -0.5, 0.8);
  p.up = {0.2, 1.0, 0.1};
  p.face_size = face_size;
  return p;
}

glm::dvec3 random_direction(Rng& rng) {
  while (true) {
    const glm::dvec3 d(rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-1, 1));
    const double l = glm::length(d);
    if (l > 1e-3 && l <= 1.0) return d / l;
  }
}

TEST(UnfoldedCube, LayoutIsAHorizontalCross) {
  const UnfoldedCubeCamera cam(oblique_params(8));
  EXPECT_EQ(cam.width(), 32);
  EXPECT_EQ(cam.height(), 24);
  EXPECT_EQ(cam.face_origin(CubeFace::kLeft), glm::ivec2(0, 8));
  EXPECT_EQ(cam.face_origin(CubeFace::kForward), glm::ivec2(8, 8));
  EXPECT_EQ(cam.face_origin(CubeFace::kRight), glm::ivec2(16, 8));
  EXPECT_EQ(cam.face_origin(CubeFace::kBack), glm::ivec2(24, 8));
  EXPECT_EQ(cam.face_origin(CubeFace::kUp), glm::ivec2(8, 0));
  EXPECT_EQ(cam.face_origin(CubeFace::kDown), glm::ivec2(8, 16));
  // The forward face's centre looks at look_at; the up face's centre along the camera's up.
  Ray ray;
  ASSERT_TRUE(cam.generate_ray(12.0, 12.0, ray));
  EXPECT_LT(angle_between(ray.direction, glm::dvec3(0.3, -0.5, 0.8)), 1e-12);
  EXPECT_EQ(ray.origin, oblique_params(8).position);
  ASSERT_TRUE(cam.generate_ray(12.0, 4.0, ray));
  EXPECT_LT(angle_between(ray.direction, cam.basis(CubeFace::kForward).up), 1e-12);
  // Each face's basis is orthonormal with right = axis × up, and the axes are ±f, ±r, ±u.
  const CubeFaceBasis& fw = cam.basis(CubeFace::kForward);
  for (int i = 0; i < kCubeFaceCount; ++i) {
    const CubeFaceBasis& b = cam.basis(static_cast<CubeFace>(i));
    EXPECT_LT(glm::length(b.right - glm::cross(b.axis, b.up)), 1e-12) << cube_face_name(static_cast<CubeFace>(i));
    EXPECT_NEAR(glm::length(b.axis), 1.0, 1e-12);
  }
  EXPECT_LT(glm::length(cam.basis(CubeFace::kBack).axis + fw.axis), 1e-12);
  EXPECT_LT(glm::length(cam.basis(CubeFace::kRight).axis - fw.right), 1e-12);
  EXPECT_LT(glm::length(cam.basis(CubeFace::kLeft).axis + fw.right), 1e-12);
  EXPECT_LT(glm::length(cam.basis(CubeFace::kUp).axis - fw.up), 1e-12);
  EXPECT_LT(glm::length(cam.basis(CubeFace::kDown).axis + fw.up), 1e-12);
}

TEST(UnfoldedCube, UnusedSquaresHaveNoRays) {
  const int f = 16;
  const UnfoldedCubeCamera cam(oblique_params(f));
  int valid = 0;
  Ray ray;
  for (int y = 0; y < cam.height(); ++y) {
    for (int x = 0; x < cam.width(); ++x) {
      const bool in_cross = (y / f == 1) || (x / f == 1);
      const bool ok = cam.generate_ray(x + 0.5, y + 0.5, ray);
      ASSERT_EQ(ok, in_cross) << "pixel " << x << ", " << y;
      ASSERT_EQ(cam.face_at(x + 0.5, y + 0.5).has_value(), in_cross) << "pixel " << x << ", " << y;
      valid += ok;
    }
  }
  EXPECT_EQ(valid, 6 * f * f);
  EXPECT_FALSE(cam.generate_ray(-0.5, 20.0, ray));
  EXPECT_FALSE(cam.generate_ray(cam.width() + 0.5, 20.0, ray));
  EXPECT_FALSE(cam.generate_ray(20.0, cam.height(), ray));
}

TEST(UnfoldedCube, EveryPixelRayMapsBackToItsPixel) {
  const int f = 24;
  const UnfoldedCubeCamera cam(oblique_params(f));
  Ray ray;
  for (int y = 0; y < cam.height(); ++y) {
    for (int x = 0; x < cam.width(); ++x) {
      if (!cam.generate_ray(x + 0.5, y + 0.5, ray)) continue;
      ASSERT_NEAR(glm::length(ray.direction), 1.0, 1e-12);
      const glm::dvec2 back = cam.image_position(ray.direction);
      ASSERT_NEAR(back.x, x + 0.5, 1e-9) << "pixel " << x << ", " << y;
      ASSERT_NEAR(back.y, y + 0.5, 1e-9) << "pixel " << x << ", " << y;
      const CubeFace face = *cam.face_at(x + 0.5, y + 0.5);
      ASSERT_EQ(cam.face_of(ray.direction), face) << "pixel " << x << ", " << y;
      // The view plane normal is the face's axis, the nearest of the six to the ray.
      ASSERT_EQ(cam.view_plane_normal(ray), cam.basis(face).axis);
      ASSERT_GT(glm::dot(ray.direction, cam.basis(face).axis), 1.0 / std::sqrt(3.0) - 1e-12);
    }
  }
}

TEST(UnfoldedCube, EveryDirectionMapsToOnePixelAndBack) {
  const int f = 64;
  const UnfoldedCubeCamera cam(oblique_params(f));
  Rng rng(2024);
  std::vector<int> hits(static_cast<std::size_t>(kCubeFaceCount), 0);
  for (int n = 0; n < 20000; ++n) {
    const glm::dvec3 d = random_direction(rng);
    const glm::dvec2 pos = cam.image_position(d);
    // The continuous position reproduces the direction exactly ...
    Ray ray;
    ASSERT_TRUE(cam.generate_ray(pos.x, pos.y, ray)) << "direction " << d.x << " " << d.y << " " << d.z;
    ASSERT_LT(angle_between(ray.direction, d), 1e-12) << "direction " << d.x << " " << d.y << " " << d.z;
    // ... its pixel is inside the cross, on the face the direction belongs to ...
    const int px = static_cast<int>(std::floor(pos.x)), py = static_cast<int>(std::floor(pos.y));
    const std::optional<CubeFace> face = cam.face_at(px + 0.5, py + 0.5);
    ASSERT_TRUE(face.has_value()) << "pixel " << px << ", " << py;
    ASSERT_EQ(*face, cam.face_of(d));
    ++hits[static_cast<std::size_t>(*face)];
    // ... and the pixel centre's ray is within half a pixel diagonal of it: a pixel spans
    // at most 2/F radians (at the face centre, where the tangent plane is closest).
    ASSERT_TRUE(cam.generate_ray(px + 0.5, py + 0.5, ray));
    ASSERT_LE(angle_between(ray.direction, d), std::sqrt(2.0) / f + 1e-12)
        << "direction " << d.x << " " << d.y << " " << d.z << " at pixel " << px << ", " << py;
  }
  // Uniform directions: each face sees a sixth of the sphere.
  for (int i = 0; i < kCubeFaceCount; ++i) {
    EXPECT_NEAR(hits[static_cast<std::size_t>(i)], 20000 / 6.0, 200) << cube_face_name(static_cast<CubeFace>(i));
  }
}

TEST(UnfoldedCube, FacesShareTheirEdgesContinuously) {
  const int f = 32;
  const UnfoldedCubeCamera cam(oblique_params(f));
  const double eps = 1e-7;
  // Squares that touch in the cross: the ray just either side of the shared edge is
  // the same direction (to first order in eps).
  struct Edge {
    CubeFace a, b;
    bool vertical;  // a left of b (true) or a above b (false)
  };
  const std::vector<Edge> edges = {
      {CubeFace::kLeft, CubeFace::kForward, true},  {CubeFace::kForward, CubeFace::kRight, true},
      {CubeFace::kRight, CubeFace::kBack, true},    {CubeFace::kUp, CubeFace::kForward, false},
      {CubeFace::kForward, CubeFace::kDown, false}};
  Ray ra, rb;
  for (const Edge& e : edges) {
    const glm::ivec2 ob = cam.face_origin(e.b);
    for (int k = 0; k <= 32; ++k) {
      const double t = f * (k + 0.5) / 33.0;
      const glm::dvec2 pb = e.vertical ? glm::dvec2(ob.x + eps, ob.y + t) : glm::dvec2(ob.x + t, ob.y + eps);
      const glm::dvec2 pa = e.vertical ? glm::dvec2(ob.x - eps, ob.y + t) : glm::dvec2(ob.x + t, ob.y - eps);
      ASSERT_TRUE(cam.generate_ray(pa.x, pa.y, ra));
      ASSERT_TRUE(cam.generate_ray(pb.x, pb.y, rb));
      ASSERT_EQ(*cam.face_at(pa.x, pa.y), e.a);
      ASSERT_EQ(*cam.face_at(pb.x, pb.y), e.b);
      EXPECT_LT(angle_between(ra.direction, rb.direction), 10.0 * eps / f)
          << cube_face_name(e.a) << " / " << cube_face_name(e.b) << " at " << t;
    }
  }
  // Edges that the cross cuts open (up's left edge is left's top edge, back's right edge
  // is left's left edge, ...): every direction on a cube edge, nudged either way,
  // lands on the two faces that share it, at the matching border positions.
  const CubeFaceBasis& fw = cam.basis(CubeFace::kForward);
  const glm::dvec3 axes[3] = {fw.axis, fw.right, fw.up};
  int checked = 0;
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) {
      if (i == j) continue;
      for (const double si : {-1.0, 1.0}) {
        for (const double sj : {-1.0, 1.0}) {
          const int k = 3 - i - j;
          for (int m = -3; m <= 3; ++m) {
            const double w = 0.3 * m;
            const glm::dvec3 edge = si * axes[i] + sj * axes[j] + w * axes[k];
            const glm::dvec3 da = glm::normalize(edge + 1e-9 * si * axes[i]);
            const glm::dvec3 db = glm::normalize(edge + 1e-9 * sj * axes[j]);
            const CubeFace fa = cam.face_of(da), fb = cam.face_of(db);
            ASSERT_NE(fa, fb);
            // Both image positions lie on their face's border.
            for (const auto& [dir, face] : {std::pair{da, fa}, std::pair{db, fb}}) {
              const glm::dvec2 p = cam.image_position(dir);
              const glm::dvec2 local = p - glm::dvec2(cam.face_origin(face));
              const double border = std::min({local.x, local.y, f - local.x, f - local.y});
              ASSERT_LT(border, 1e-6) << cube_face_name(face);
            }
            ++checked;
          }
        }
      }
    }
  }
  EXPECT_EQ(checked, 6 * 4 * 7);
}

TEST(UnfoldedCube, RejectsBadParameters) {
  UnfoldedCubeCameraParams p = oblique_params(8);
  p.face_size = 0;
  EXPECT_THROW(UnfoldedCubeCamera{p}, InvalidInput);
  p = oblique_params(8);
  p.look_at = p.position;
  EXPECT_THROW(UnfoldedCubeCamera{p}, InvalidInput);
  p = oblique_params(8);
  p.up = p.look_at - p.position;
  EXPECT_THROW(UnfoldedCubeCamera{p}, InvalidInput);
  p = oblique_params(8);
  p.position.x = std::nan("");
  EXPECT_THROW(UnfoldedCubeCamera{p}, InvalidInput);
}

}  // namespace
}  // namespace colonray
