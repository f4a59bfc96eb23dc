#include "features/wall_masks.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "src/core/errors.h"
#include "src/core/parallel.h"

namespace colonray {
namespace {

constexpr float kAir = -1000.0f;
constexpr float kTissue = 40.0f;

std::string str(const glm::dvec3& v) { return concat("(", v.x, ", ", v.y, ", ", v.z, ")"); }

// An air cylinder of radius `radius_mm` along x through the middle of a tissue block; the
// cylinder runs through both x faces of the grid.
Volume cylinder_along_x(const glm::ivec3& dims, const glm::dvec3& spacing, double radius_mm) {
  VolumeGeometry g;
  g.dims = dims;
  g.spacing = spacing;
  Volume v(g, kTissue);
  const double cy = 0.5 * (dims.y - 1) * spacing.y, cz = 0.5 * (dims.z - 1) * spacing.z;
  for (int k = 0; k < dims.z; ++k)
    for (int j = 0; j < dims.y; ++j) {
      const double dy = j * spacing.y - cy, dz = k * spacing.z - cz;
      if (dy * dy + dz * dz < radius_mm * radius_mm) {
        for (int i = 0; i < dims.x; ++i) v.at(i, j, k) = kAir;
      }
    }
  return v;
}

// Support-function prediction of the cross-section area of n26 box steps and n6 diamond
// steps grown around a disc of radius R with in-plane spacings a (y) and b (z), mm²:
// area(K ⊕ B) − area(K) = R · ∫ h_B dθ + area(B) for a disc K (mixed areas), where
// ∫ h_box = 4 (a + b), ∫ h_diamond = 4 sqrt(a² + b²), area(n26 box ⊕ n6 diamond) =
// ab (4 n26² + 2 n6² + 8 n26 n6).
double predicted_layer_area(double R, double a, double b, int n26, int n6) {
  return R * (n26 * 4.0 * (a + b) + n6 * 4.0 * std::sqrt(a * a + b * b)) +
         a * b * (4.0 * n26 * n26 + 2.0 * n6 * n6 + 8.0 * n26 * n6);
}

// Voxel-step layers (the thesis read literally).
WallMaskParams open_tube_params(int layers) {
  WallMaskParams p;
  p.metric = WallMetric::kVoxelSteps;
  p.layers = layers;
  p.exclude_border_air = false;  // the test tube runs through the grid's faces
  return p;
}

TEST(WallMasks, EveryLayerIsOneVoxelThickAlongTheAxes) {
  // Anisotropic: 0.7 mm along y and 1.0 mm along z across the tube.
  const glm::dvec3 spacing(0.8, 0.7, 1.0);
  const glm::ivec3 dims(12, 61, 45);
  const double radius = 12.0;
  const Volume v = cylinder_along_x(dims, spacing, radius);
  const WallMasks m = layered_wall_masks(v, open_tube_params(6));
  ASSERT_EQ(m.layer_count, 6);
  const int i = dims.x / 2, jc = dims.y / 2, kc = dims.z / 2;
  // Walking out from the axis along ±y and ±z, the layers follow one another one voxel at
  // a time: layer L sits L - 1 voxels beyond the first non-lumen voxel.
  struct Ray {
    int dj, dk;
    double spacing_mm;
  };
  for (const Ray ray : {Ray{1, 0, spacing.y}, Ray{-1, 0, spacing.y}, Ray{0, 1, spacing.z},
                        Ray{0, -1, spacing.z}}) {
    int j = jc, k = kc;
    while (m.lumen[m.index(i, j, k)]) {
      j += ray.dj;
      k += ray.dk;
    }
    for (int L = 1; L <= 6; ++L) {
      EXPECT_EQ(m.layer[m.index(i, j, k)], L)
          << "ray (" << ray.dj << ", " << ray.dk << ") at voxel (" << i << ", " << j << ", " << k
          << "), spacing " << str(spacing);
      j += ray.dj;
      k += ray.dk;
    }
    EXPECT_EQ(m.layer[m.index(i, j, k)], 0) << "beyond the last layer";
    EXPECT_FALSE(m.lumen[m.index(i, j, k)]);
  }
  // Physical thickness per layer: one spacing along each axis, n spacings for n layers.
  const glm::dvec3 t = wall_layer_thickness_mm(v.geometry());
  EXPECT_DOUBLE_EQ(t.y, 0.7);
  EXPECT_DOUBLE_EQ(t.z, 1.0);
}

TEST(WallMasks, LayerAreasOnACylinderMatchTheSupportFunctionPrediction) {
  const glm::dvec3 spacing(1.0, 0.7, 1.0);
  const glm::ivec3 dims(6, 81, 61);
  const double radius = 14.0;
  const Volume v = cylinder_along_x(dims, spacing, radius);
  const WallMasks m = layered_wall_masks(v, open_tube_params(6));
  // The digital lumen's own area, to measure from the disc the grid actually holds.
  const double cell = spacing.y * spacing.z;
  const double lumen_area = static_cast<double>(m.lumen_voxels) / dims.x * cell;
  const double radius_digital = std::sqrt(lumen_area / std::numbers::pi);
  EXPECT_NEAR(radius_digital, radius, 0.1);
  double cumulative = 0.0;
  int n26 = 0, n6 = 0;
  for (int L = 1; L <= 6; ++L) {
    const Connectivity c = m.layer_connectivity[static_cast<std::size_t>(L - 1)];
    EXPECT_EQ(c, L % 2 == 1 ? Connectivity::k26 : Connectivity::k6) << "layer " << L;
    (c == Connectivity::k26 ? n26 : n6) += 1;
    const double area = static_cast<double>(m.layer_voxels[static_cast<std::size_t>(L - 1)]) / dims.x * cell;
    cumulative += area;
    const double predicted = predicted_layer_area(radius_digital, spacing.y, spacing.z, n26, n6);
    // Mean thickness of the layers so far (mm) against the prediction, within 3 %.
    const double perimeter = 2.0 * std::numbers::pi * radius_digital;
    EXPECT_NEAR(cumulative / perimeter, predicted / perimeter, 0.03 * predicted / perimeter)
        << "after " << L << " layers (" << n26 << " of 26, " << n6 << " of 6), radius " << radius
        << " mm, spacing " << str(spacing);
  }
  // The 26-steps are the thicker ones (their support function is the larger): the odd
  // layers hold more voxels than the even ones in the predicted proportion.
  double odd = 0.0, even = 0.0;
  for (int L = 1; L <= 6; ++L) {
    const int a26 = (L + 1) / 2, a6 = L / 2, b26 = L / 2, b6 = (L - 1) / 2;
    const double step = predicted_layer_area(radius_digital, spacing.y, spacing.z, a26, a6) -
                        predicted_layer_area(radius_digital, spacing.y, spacing.z, b26, b6);
    (L % 2 == 1 ? odd : even) += step;
  }
  const double ratio = static_cast<double>(m.layer_voxels[0] + m.layer_voxels[2] + m.layer_voxels[4]) /
                       static_cast<double>(m.layer_voxels[1] + m.layer_voxels[3] + m.layer_voxels[5]);
  EXPECT_GT(ratio, 1.2);
  EXPECT_NEAR(ratio, odd / even, 0.05) << "measured " << ratio << ", predicted " << odd / even;
}

TEST(WallMasks, StartingWithSixConnectivityAlternatesTheOtherWay) {
  const Volume v = cylinder_along_x({6, 41, 41}, {1.0, 1.0, 1.0}, 8.0);
  WallMaskParams p = open_tube_params(4);
  p.first_connectivity = Connectivity::k6;
  const WallMasks m = layered_wall_masks(v, p);
  ASSERT_EQ(m.layer_connectivity.size(), 4u);
  EXPECT_EQ(m.layer_connectivity[0], Connectivity::k6);
  EXPECT_EQ(m.layer_connectivity[1], Connectivity::k26);
  EXPECT_EQ(m.layer_connectivity[2], Connectivity::k6);
  EXPECT_EQ(m.layer_connectivity[3], Connectivity::k26);
  // With equal counts of each, the same 4 layers hold the same voxels in either order
  // (Minkowski sums commute) up to digitisation.
  const WallMasks m26 = layered_wall_masks(v, open_tube_params(4));
  EXPECT_NEAR(static_cast<double>(m.wall_voxels()), static_cast<double>(m26.wall_voxels()),
              0.02 * static_cast<double>(m26.wall_voxels()));
}

TEST(WallMasks, AirTouchingTheBorderIsNotLumen) {
  // A tissue block with an air margin around it, holding a closed air sphere.
  VolumeGeometry g;
  g.dims = {40, 40, 40};
  g.spacing = {0.7, 0.7, 1.0};
  Volume v(g, kAir);
  std::size_t sphere = 0, outside = 0;
  for (int k = 0; k < 40; ++k)
    for (int j = 0; j < 40; ++j)
      for (int i = 0; i < 40; ++i) {
        const bool block = i >= 4 && i < 36 && j >= 4 && j < 36 && k >= 4 && k < 36;
        const double dx = (i - 20) * 0.7, dy = (j - 20) * 0.7, dz = (k - 20) * 1.0;
        const bool in_sphere = dx * dx + dy * dy + dz * dz < 36.0;
        if (block && !in_sphere) v.at(i, j, k) = kTissue;
        if (block && in_sphere) ++sphere;
        if (!block) ++outside;
      }
  std::size_t removed = 0;
  const std::vector<std::uint8_t> lumen = threshold_lumen_mask(v, -650.0f, true, &removed);
  std::size_t count = 0;
  for (std::uint8_t b : lumen) count += b;
  EXPECT_EQ(count, sphere);
  EXPECT_EQ(removed, outside);
  const std::vector<std::uint8_t> all_air = threshold_lumen_mask(v, -650.0f, false);
  count = 0;
  for (std::uint8_t b : all_air) count += b;
  EXPECT_EQ(count, sphere + outside);

  const WallMasks m = layered_wall_masks(v, {});  // distance layers
  EXPECT_EQ(m.lumen_voxels, sphere);
  EXPECT_EQ(m.border_air_voxels, outside);
  // The layers grow around the sphere only: nothing next to the outer air is wall.
  EXPECT_EQ(m.layer[m.index(4, 4, 4)], 0);
  EXPECT_GT(m.wall_voxels(), 0u);
}

TEST(WallMasks, NanSamplesAreNotAirAndTheThresholdIsStrict) {
  VolumeGeometry g;
  g.dims = {5, 5, 5};
  Volume v(g, kTissue);
  v.at(2, 2, 2) = -650.0f;  // exactly the threshold: not lumen
  v.at(1, 1, 1) = std::numeric_limits<float>::quiet_NaN();
  v.at(3, 3, 3) = -650.5f;
  const std::vector<std::uint8_t> lumen = threshold_lumen_mask(v, -650.0f, true);
  EXPECT_EQ(lumen[v.index(2, 2, 2)], 0);
  EXPECT_EQ(lumen[v.index(1, 1, 1)], 0);
  EXPECT_EQ(lumen[v.index(3, 3, 3)], 1);
}

TEST(WallMasks, SameMasksOnOneThreadAndOnAll) {
  const Volume v = cylinder_along_x({20, 50, 40}, {0.7, 0.7, 1.0}, 9.0);
  WallMasks one;
  {
    const ThreadLimit limit(1);
    one = layered_wall_masks(v, open_tube_params(6));
  }
  const WallMasks all = layered_wall_masks(v, open_tube_params(6));
  EXPECT_EQ(one.layer, all.layer);
  EXPECT_EQ(one.lumen, all.lumen);
  EXPECT_EQ(one.layer_voxels, all.layer_voxels);
}

TEST(WallMasks, RejectsBadParametersAndVolumesWithoutLumen) {
  const Volume v = cylinder_along_x({6, 21, 21}, {1.0, 1.0, 1.0}, 5.0);
  WallMaskParams p = open_tube_params(0);
  EXPECT_THROW(layered_wall_masks(v, p), InvalidInput);
  p.layers = 256;
  EXPECT_THROW(layered_wall_masks(v, p), InvalidInput);
  p.layers = 3;
  p.lumen_threshold_hu = std::numeric_limits<float>::infinity();
  EXPECT_THROW(layered_wall_masks(v, p), InvalidInput);
  // The tube touches the border: with border air removed there is no lumen left.
  try {
    layered_wall_masks(v, WallMaskParams{});
    ADD_FAILURE() << "expected InvalidInput";
  } catch (const InvalidInput& e) {
    EXPECT_NE(std::string(e.what()).find("exclude_border_air"), std::string::npos) << e.what();
  }
  VolumeGeometry g;
  g.dims = {8, 8, 8};
  EXPECT_THROW(layered_wall_masks(Volume(g, kTissue), open_tube_params(2)), InvalidInput);
  // Distance layers: a depth and a thickness, positive, finite, at most 255 layers.
  WallMaskParams d;
  d.exclude_border_air = false;
  for (const auto& [depth, layer] : {std::pair{0.0, 0.78}, std::pair{4.0, 0.0}, std::pair{-1.0, 0.5},
                                     std::pair{std::nan(""), 0.5}, std::pair{300.0, 1.0}}) {
    d.depth_mm = depth;
    d.layer_mm = layer;
    EXPECT_THROW(layered_wall_masks(v, d), InvalidInput) << "depth " << depth << " mm, layer " << layer << " mm";
  }
}

// Distance layers on a grid of 0.6 x 0.9 x 2.5 mm: a lumen half-space below each axis in
// turn. The wall reaches the same 4.69 mm along every axis (floor(4.69 / s) samples: 7, 5
// and 1), and the sample j·s mm deep is layer ceil(j·s / 0.78). Voxel-step layers would put
// 6 samples in the wall along every axis, 15 mm deep along z.
TEST(WallMasks, TheWallDepthIsADistanceOnEveryAxis) {
  const glm::dvec3 spacing(0.6, 0.9, 2.5);
  const WallMaskParams p = [] {
    WallMaskParams q;
    q.exclude_border_air = false;  // the half-space lumen fills a face of the grid
    return q;
  }();
  for (int axis = 0; axis < 3; ++axis) {
    VolumeGeometry g;
    g.dims = glm::ivec3(12);
    g.dims[axis] = 24;
    g.spacing = spacing;
    Volume v(g, kTissue);
    const int air = 6;  // samples 0..5 along the axis are lumen
    for (int k = 0; k < g.dims.z; ++k)
      for (int j = 0; j < g.dims.y; ++j)
        for (int i = 0; i < g.dims.x; ++i)
          if (glm::ivec3(i, j, k)[axis] < air) v.at(i, j, k) = kAir;
    const WallMasks m = layered_wall_masks(v, p);
    EXPECT_EQ(m.layer_count, 6);
    const int expected_depth = static_cast<int>(std::floor(p.depth_mm / spacing[axis] + 1e-9));
    int depth = 0;
    for (int n = air; n < g.dims[axis]; ++n) {
      glm::ivec3 c(6);
      c[axis] = n;
      const int layer = m.layer[m.index(c.x, c.y, c.z)];
      const double mm = (n - air + 1) * spacing[axis];
      if (layer == 0) break;
      ++depth;
      EXPECT_EQ(layer, static_cast<int>(std::ceil(mm / p.layer_mm - 1e-9)))
          << "axis " << axis << ", " << mm << " mm deep";
    }
    EXPECT_EQ(depth, expected_depth) << "axis " << axis << ": samples in the wall along it, spacing "
                                     << spacing[axis] << " mm";
    EXPECT_LE(depth * spacing[axis], p.depth_mm + 1e-9);
    EXPECT_GT((depth + 1) * spacing[axis], p.depth_mm);
  }
}

// Distance layers around a tube on an anisotropic grid: every wall voxel lies within the
// depth of the lumen and every tissue voxel within it is wall, measured exactly (brute force
// over the lumen voxels), and the layers are the depth bands.
TEST(WallMasks, DistanceLayersAreTheDepthBandsAroundATube) {
  const glm::dvec3 spacing(0.8, 0.7, 1.6);
  const Volume v = cylinder_along_x({6, 41, 25}, spacing, 7.0);
  WallMaskParams p;
  p.exclude_border_air = false;
  p.depth_mm = 3.5;
  p.layer_mm = 0.7;
  const WallMasks m = layered_wall_masks(v, p);
  EXPECT_EQ(m.layer_count, 5);
  std::vector<glm::dvec3> lumen;
  const glm::ivec3 d = v.dims();
  for (int k = 0; k < d.z; ++k)
    for (int j = 0; j < d.y; ++j)
      if (m.lumen[m.index(3, j, k)]) lumen.emplace_back(0.0, j * spacing.y, k * spacing.z);
  ASSERT_FALSE(lumen.empty());
  std::vector<std::size_t> counted(5, 0);
  for (int k = 0; k < d.z; ++k)
    for (int j = 0; j < d.y; ++j) {
      if (m.lumen[m.index(3, j, k)]) continue;
      double best = 1e30;
      for (const glm::dvec3& q : lumen) best = std::min(best, glm::length(glm::dvec3(0.0, j * spacing.y, k * spacing.z) - q));
      const int layer = m.layer[m.index(3, j, k)];
      const int expected = best <= p.depth_mm + 1e-9 ? static_cast<int>(std::ceil(best / p.layer_mm - 1e-9)) : 0;
      ASSERT_EQ(layer, expected) << "voxel (3, " << j << ", " << k << "), " << best << " mm from the lumen";
    }
  for (int L = 1; L <= 5; ++L) EXPECT_GT(m.layer_voxels[static_cast<std::size_t>(L - 1)], 0u) << "layer " << L;
}

}  // namespace
}  // namespace colonray
