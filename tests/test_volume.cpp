#include "src/core/volume.h"

#include <cmath>

#include <glm/gtc/matrix_transform.hpp>
#include <gtest/gtest.h>

#include "src/core/errors.h"

namespace colonray {
namespace {

VolumeGeometry oblique_geometry() {
  VolumeGeometry g;
  g.dims = {7, 5, 4};
  g.spacing = {0.7, 0.8, 1.25};
  g.origin = {-12.5, 30.0, 4.0};
  // A rotation of 30 degrees about an oblique axis.
  const glm::dmat4 r = glm::rotate(glm::dmat4(1.0), glm::radians(30.0), glm::normalize(glm::dvec3(1, 2, 3)));
  g.direction = glm::dmat3(r);
  return g;
}

// A volume holding f(world) = a · world + b, which trilinear interpolation and central
// differences reproduce exactly.
Volume linear_field(const VolumeGeometry& g, const glm::dvec3& a, double b) {
  Volume v(g, 0.0f);
  for (int k = 0; k < g.dims.z; ++k)
    for (int j = 0; j < g.dims.y; ++j)
      for (int i = 0; i < g.dims.x; ++i)
        v.at(i, j, k) = static_cast<float>(glm::dot(a, g.world_from_voxel(glm::dvec3(i, j, k))) + b);
  return v;
}

TEST(VolumeGeometry, WorldAndVoxelAreInverse) {
  const VolumeGeometry g = oblique_geometry();
  const glm::dvec3 index(2.25, -1.5, 3.75);
  const glm::dvec3 back = g.voxel_from_world(g.world_from_voxel(index));
  EXPECT_NEAR(back.x, index.x, 1e-12);
  EXPECT_NEAR(back.y, index.y, 1e-12);
  EXPECT_NEAR(back.z, index.z, 1e-12);
}

TEST(VolumeGeometry, FollowsDicomConvention) {
  VolumeGeometry g;
  g.dims = {4, 4, 4};
  g.spacing = {0.5, 2.0, 3.0};
  g.origin = {10, 20, 30};
  g.direction = glm::dmat3(glm::dvec3(0, 1, 0), glm::dvec3(-1, 0, 0), glm::dvec3(0, 0, 1));
  // world = origin + direction · (spacing ⊙ index); column 0 is the x axis' direction.
  const glm::dvec3 w = g.world_from_voxel({1, 1, 1});
  EXPECT_DOUBLE_EQ(w.x, 10 - 2.0);
  EXPECT_DOUBLE_EQ(w.y, 20 + 0.5);
  EXPECT_DOUBLE_EQ(w.z, 30 + 3.0);
}

TEST(VolumeGeometry, RejectsBadSpacingAndDims) {
  VolumeGeometry g;
  g.dims = {2, 2, 2};
  g.spacing = {1, 0, 1};
  EXPECT_THROW(g.validate("x"), InvalidInput);
  g.spacing = {1, NAN, 1};
  EXPECT_THROW(g.validate("x"), InvalidInput);
  g.spacing = {1, -1, 1};
  EXPECT_THROW(g.validate("x"), InvalidInput);
  g.spacing = {1, 1, 1};
  g.dims = {2, 0, 2};
  EXPECT_THROW(g.validate("x"), InvalidInput);
  g.dims = {2, 2, 2};
  g.direction = glm::dmat3(0.0);
  EXPECT_THROW(g.validate("x"), InvalidInput);
  try {
    g.validate("scan.nii");
    FAIL();
  } catch (const InvalidInput& e) {
    EXPECT_NE(std::string(e.what()).find("scan.nii"), std::string::npos) << e.what();
  }
}

TEST(Volume, TrilinearReproducesLinearField) {
  const VolumeGeometry g = oblique_geometry();
  const glm::dvec3 a(3.0, -2.0, 0.5);
  const Volume v = linear_field(g, a, 40.0);
  for (const glm::dvec3 index : {glm::dvec3(0.5, 0.5, 0.5), glm::dvec3(5.9, 3.1, 2.2), glm::dvec3(6, 4, 3)}) {
    const double expected = glm::dot(a, g.world_from_voxel(index)) + 40.0;
    EXPECT_NEAR(v.sample_trilinear(index), expected, 1e-3) << index.x << "," << index.y << "," << index.z;
  }
}

TEST(Volume, TrilinearClampsOutsideAndIsExactAtSamples) {
  VolumeGeometry g;
  g.dims = {3, 3, 3};
  Volume v(g, 0.0f);
  for (std::size_t n = 0; n < v.size(); ++n) v.samples()[n] = static_cast<float>(n);
  EXPECT_EQ(v.sample_trilinear({1, 2, 1}), v.at(1, 2, 1));
  EXPECT_EQ(v.sample_trilinear({-5, -5, -5}), v.at(0, 0, 0));
  EXPECT_EQ(v.sample_trilinear({9, 9, 9}), v.at(2, 2, 2));
  EXPECT_EQ(v.sample_trilinear({NAN, 0, 0}), v.at(0, 0, 0));
  EXPECT_EQ(v.sample_nearest({1.4, 1.6, -3}), v.at(1, 2, 0));
}

TEST(Volume, GradientIsPhysicalForObliqueAnisotropicGrid) {
  const VolumeGeometry g = oblique_geometry();
  const glm::dvec3 a(3.0, -2.0, 0.5);
  const Volume v = linear_field(g, a, 0.0);
  // Central and one-sided differences are exact on a linear field.
  for (const glm::ivec3 c : {glm::ivec3(3, 2, 1), glm::ivec3(0, 0, 0), glm::ivec3(6, 4, 3)}) {
    const glm::dvec3 grad = v.gradient_at_voxel(c.x, c.y, c.z);
    EXPECT_NEAR(grad.x, a.x, 1e-4);
    EXPECT_NEAR(grad.y, a.y, 1e-4);
    EXPECT_NEAR(grad.z, a.z, 1e-4);
  }
  const glm::dvec3 gi = v.gradient_trilinear({2.5, 1.25, 0.75});
  EXPECT_NEAR(glm::length(gi - a), 0.0, 1e-4);
}

TEST(Volume, GradientOfSingleSampleAxisIsZero) {
  VolumeGeometry g;
  g.dims = {3, 1, 1};
  Volume v(g, std::vector<float>{0.0f, 1.0f, 4.0f});
  const glm::dvec3 grad = v.gradient_at_voxel(1, 0, 0);
  EXPECT_DOUBLE_EQ(grad.x, 2.0);
  EXPECT_DOUBLE_EQ(grad.y, 0.0);
  EXPECT_DOUBLE_EQ(grad.z, 0.0);
  EXPECT_DOUBLE_EQ(v.gradient_at_voxel(0, 0, 0).x, 1.0);
  EXPECT_DOUBLE_EQ(v.gradient_at_voxel(2, 0, 0).x, 3.0);
}

TEST(Volume, ValueRangeIgnoresNaN) {
  VolumeGeometry g;
  g.dims = {4, 1, 1};
  Volume v(g, std::vector<float>{NAN, -1000.0f, 40.0f, NAN});
  const auto [lo, hi] = v.value_range();
  EXPECT_EQ(lo, -1000.0f);
  EXPECT_EQ(hi, 40.0f);
}

TEST(Volume, RejectsWrongSampleCount) {
  VolumeGeometry g;
  g.dims = {2, 2, 2};
  EXPECT_THROW(Volume(g, std::vector<float>(7)), InvalidInput);
}

}  // namespace
}  // namespace colonray
