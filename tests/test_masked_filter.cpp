#include "features/masked_filter.h"

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "src/core/errors.h"
#include "src/core/parallel.h"
#include "src/core/random.h"

namespace colonray {
namespace {

constexpr float kAir = -1000.0f;

// A planar wall: air below z = air_slices, tissue above, with Gaussian noise in the
// tissue (fixed seed). Layers are the planes z = air_slices + L - 1 (interior, away from
// the x and y faces the plane reaches anyway).
Volume planar_wall(const glm::ivec3& dims, int air_slices, double noise_hu, std::uint64_t seed) {
  VolumeGeometry g;
  g.dims = dims;
  g.spacing = {0.7, 0.7, 1.0};
  Volume v(g, 0.0f);
  for (int k = 0; k < dims.z; ++k)
    for (int j = 0; j < dims.y; ++j)
      for (int i = 0; i < dims.x; ++i) {
        Rng rng(seed, 0, v.index(i, j, k));
        v.at(i, j, k) = k < air_slices ? kAir : static_cast<float>(40.0 + noise_hu * rng.normal());
      }
  return v;
}

// Voxel-step layers: the planes z = air_slices + L - 1 are layer L.
WallMasks masks_for(const Volume& v, int layers = 4) {
  WallMaskParams p;
  p.metric = WallMetric::kVoxelSteps;
  p.layers = layers;
  p.exclude_border_air = false;  // the air half-space touches the grid's faces
  return layered_wall_masks(v, p);
}

TEST(MaskedFilter, TheLumenNeverLeaksIntoTheWall) {
  Volume v = planar_wall({24, 24, 20}, 8, 20.0, 3);
  const WallMasks m = masks_for(v);
  for (const MaskedFilterKind kind : {MaskedFilterKind::kMean, MaskedFilterKind::kGaussian}) {
    MaskedFilterParams p;
    p.kind = kind;
    const Volume before = masked_wall_filter(v, m, p);
    Volume planted = v;
    for (std::size_t i = 0; i < planted.size(); ++i)
      if (m.lumen[i]) planted.samples()[i] = 1.0e6f;
    const Volume after = masked_wall_filter(planted, m, p);
    std::size_t wall = 0;
    for (std::size_t i = 0; i < v.size(); ++i) {
      if (m.layer[i] == 0) continue;
      ++wall;
      ASSERT_EQ(before.samples()[i], after.samples()[i])
          << "wall voxel " << i << " (layer " << int(m.layer[i]) << ") read the lumen, kind "
          << int(kind);
    }
    EXPECT_EQ(wall, m.wall_voxels());
  }
}

TEST(MaskedFilter, OnlyTheVoxelsOwnLayerContributes) {
  Volume v = planar_wall({20, 20, 20}, 6, 0.0, 1);
  const WallMasks m = masks_for(v, 5);
  // Distinct constants per layer: every filtered value is its own layer's constant.
  for (std::size_t i = 0; i < v.size(); ++i)
    if (m.layer[i] != 0) v.samples()[i] = 100.0f * m.layer[i];
  const Volume f = masked_wall_filter(v, m, {});
  for (std::size_t i = 0; i < v.size(); ++i) {
    if (m.layer[i] == 0) {
      ASSERT_EQ(f.samples()[i], v.samples()[i]) << "non-wall voxel " << i << " changed";
    } else {
      ASSERT_FLOAT_EQ(f.samples()[i], 100.0f * m.layer[i]) << "voxel " << i;
    }
  }
}

TEST(MaskedFilter, MeanOfALinearFieldInAPlanarLayerIsTheCentreValue) {
  Volume v = planar_wall({30, 30, 16}, 5, 0.0, 1);
  const WallMasks m = masks_for(v, 3);
  // Linear in x and y inside the wall: a symmetric window returns the centre exactly.
  for (int k = 0; k < 16; ++k)
    for (int j = 0; j < 30; ++j)
      for (int i = 0; i < 30; ++i)
        if (m.layer[m.index(i, j, k)]) v.at(i, j, k) = static_cast<float>(3.0 * i - 2.0 * j + 50.0 * k);
  for (const MaskedFilterKind kind : {MaskedFilterKind::kMean, MaskedFilterKind::kGaussian}) {
    MaskedFilterParams p;
    p.kind = kind;
    const Volume f = masked_wall_filter(v, m, p);
    // Away from the faces by the window's reach (3 samples of 0.7 mm for 3.9 mm).
    for (int k = 5; k < 8; ++k)
      for (int j = 3; j < 27; ++j)
        for (int i = 3; i < 27; ++i)
          ASSERT_NEAR(f.at(i, j, k), v.at(i, j, k), 1e-3)
              << "voxel (" << i << ", " << j << ", " << k << "), kind " << int(kind);
  }
}

TEST(MaskedFilter, WeightsAreRenormalisedOverTheLayer) {
  Volume v = planar_wall({21, 21, 14}, 5, 0.0, 1);
  const WallMasks m = masks_for(v, 3);
  for (std::size_t i = 0; i < v.size(); ++i)
    if (m.layer[i]) v.samples()[i] = 0.0f;
  v.at(10, 10, 5) = 1000.0f;  // a spike in layer 1 (the plane z = 5)
  ASSERT_EQ(m.layer[m.index(10, 10, 5)], 1);

  // Mean over a 3.5 mm box, 5 x 5 samples of 0.7 mm in the layer's plane: a voxel of layer 1
  // within two voxels sees 25 layer-1 voxels of its window.
  MaskedFilterParams five;
  five.width_mm = 3.5;
  const Volume mean = masked_wall_filter(v, m, five);
  EXPECT_NEAR(mean.at(11, 9, 5), 1000.0 / 25.0, 1e-3);
  EXPECT_NEAR(mean.at(13, 10, 5), 0.0, 1e-6);  // out of reach
  EXPECT_NEAR(mean.at(10, 10, 6), 0.0, 1e-6);  // layer 2 ignores layer 1
  // At the x face the window is clipped: 3 x 5 voxels of the layer remain.
  v.at(10, 10, 5) = 0.0f;
  v.at(1, 10, 5) = 1000.0f;
  const Volume clipped = masked_wall_filter(v, m, five);
  EXPECT_NEAR(clipped.at(0, 10, 5), 1000.0 / 15.0, 1e-3);
  v.at(1, 10, 5) = 0.0f;
  v.at(10, 10, 5) = 1000.0f;

  // Gaussian (σ 1.4 mm, 2 samples of 0.7 mm): w(d) / Σ w over the layer's 5 x 5 window.
  MaskedFilterParams g = five;
  g.kind = MaskedFilterKind::kGaussian;
  g.sigma_mm = 1.4;
  const Volume gauss = masked_wall_filter(v, m, g);
  double sum = 0.0;
  for (int dy = -2; dy <= 2; ++dy)
    for (int dx = -2; dx <= 2; ++dx) sum += std::exp(-(dx * dx + dy * dy) / 8.0);
  EXPECT_NEAR(gauss.at(11, 9, 5), 1000.0 * std::exp(-2.0 / 8.0) / sum, 1e-3);
  EXPECT_NEAR(gauss.at(10, 10, 5), 1000.0 / sum, 1e-3);
}

TEST(MaskedFilter, MeanFilterReducesNoiseByTheWindowCount) {
  const Volume v = planar_wall({40, 40, 16}, 4, 20.0, 11);
  const WallMasks m = masks_for(v, 3);
  MaskedFilterParams five;
  five.width_mm = 3.5;  // 5 x 5 samples of 0.7 mm in the layer's plane
  const Volume f = masked_wall_filter(v, m, five);
  // Layer 2 (z = 5) voxels away from the faces average 25 independent samples of σ 20 HU.
  double sum = 0.0, sum2 = 0.0;
  int n = 0;
  for (int j = 2; j < 38; ++j)
    for (int i = 2; i < 38; ++i) {
      const double x = f.at(i, j, 5);
      sum += x;
      sum2 += x * x;
      ++n;
    }
  const double mean = sum / n;
  const double sd = std::sqrt(sum2 / n - mean * mean);
  EXPECT_NEAR(mean, 40.0, 1.0);
  // Neighbouring outputs share inputs, so the spread of the outputs is σ / 5 (4 HU) only in
  // expectation per output; the sample spread over the plane is close to it.
  EXPECT_NEAR(sd, 20.0 / 5.0, 0.8);
}

TEST(MaskedFilter, WallValuesAreTheFilteredWallVoxelsInRasterOrder) {
  const Volume v = planar_wall({26, 22, 18}, 6, 20.0, 9);
  const WallMasks m = masks_for(v, 4);
  MaskedFilterParams p;
  p.kind = MaskedFilterKind::kGaussian;
  const Volume full = masked_wall_filter(v, m, p);
  const std::vector<float> values = masked_wall_filter_values(v, m, p);
  ASSERT_EQ(values.size(), m.wall_voxels());
  std::size_t k = 0;
  for (std::size_t i = 0; i < v.size(); ++i) {
    if (m.layer[i] == 0) continue;
    ASSERT_EQ(values[k], full.samples()[i]) << "wall voxel " << k << " (voxel " << i << ")";
    ++k;
  }
}

TEST(MaskedFilter, SameResultOnOneThreadAndOnAll) {
  const Volume v = planar_wall({30, 30, 20}, 6, 20.0, 5);
  const WallMasks m = masks_for(v, 5);
  Volume one;
  {
    const ThreadLimit limit(1);
    one = masked_wall_filter(v, m, {});
  }
  const Volume all = masked_wall_filter(v, m, {});
  for (std::size_t i = 0; i < v.size(); ++i) ASSERT_EQ(one.samples()[i], all.samples()[i]) << i;
}

TEST(MaskedFilter, RejectsBadParameters) {
  const Volume v = planar_wall({10, 10, 10}, 3, 0.0, 1);
  const WallMasks m = masks_for(v, 2);
  MaskedFilterParams p;
  p.width_mm = 0.0;
  EXPECT_THROW(masked_wall_filter(v, m, p), InvalidInput);
  p.width_mm = std::nan("");
  EXPECT_THROW(masked_wall_filter(v, m, p), InvalidInput);
  p.width_mm = 23.0;  // 33 samples of 0.7 mm
  EXPECT_THROW(masked_wall_filter(v, m, p), InvalidInput);
  p.width_mm = 3.9;
  p.kind = MaskedFilterKind::kGaussian;
  p.sigma_mm = 0.0;
  EXPECT_THROW(masked_wall_filter(v, m, p), InvalidInput);
  const Volume other = planar_wall({10, 10, 12}, 3, 0.0, 1);
  EXPECT_THROW(masked_wall_filter(other, m, {}), InvalidInput);
}


// The window is a box of width_mm on every axis: each sample weighs the part of its cell
// inside the box, so the weights integrate to the width at any spacing (a voxel window of
// five samples would be 5 spacings wide), the thesis's 5 x 5 x 5 at its 0.78 mm.
TEST(MaskedFilter, TheWindowIsAPhysicalBoxOnEveryAxis) {
  const MaskedFilterParams p;  // 3.906 mm
  for (const double s : {0.5, 0.6, 0.7, 0.78125, 0.9, 1.0, 1.25, 2.5, 5.0}) {
    const std::vector<double> w = masked_filter_axis_weights(p, s);
    double sum = 0.0;
    const int r = static_cast<int>(w.size() / 2);
    for (int j = -r; j <= r; ++j) {
      sum += w[static_cast<std::size_t>(j + r)];
      EXPECT_DOUBLE_EQ(w[static_cast<std::size_t>(j + r)], w[static_cast<std::size_t>(r - j)]) << "spacing " << s;
    }
    EXPECT_NEAR(sum * s, p.width_mm, 1e-9) << "spacing " << s << " mm, " << w.size() << " samples";
  }
  const std::vector<double> thesis = masked_filter_axis_weights(p, kThesisSpacingMm.x);
  ASSERT_EQ(thesis.size(), 5u);
  for (const double w : thesis) EXPECT_NEAR(w, 1.0, 1e-9);
  const std::vector<double> slices = masked_filter_axis_weights(p, 2.5);
  ASSERT_EQ(slices.size(), 3u);  // the slice above and below count by the 0.70 mm they share
  EXPECT_NEAR(slices[0], (0.5 * p.width_mm - 1.25) / 2.5, 1e-12);
}

// A step of the wall's value inside one layer, at two anisotropic spacings: the filtered
// value at every voxel is the box's share of the step's far side, (W/2 − t)/W for a centre t
// mm before the step, whatever the spacing. A window of five voxels would average 3.5 mm
// at 0.7 mm and 2.5 mm at 0.5 mm and fail this.
TEST(MaskedFilter, AStepIsAveragedOverTheSameMillimetresAtEverySpacing) {
  const MaskedFilterParams p;
  const double w = p.width_mm;
  for (const glm::dvec3 spacing : {glm::dvec3(0.5, 0.7, 1.0), glm::dvec3(0.9, 0.6, 2.5)}) {
    VolumeGeometry g;
    g.dims = {24, 36, 12};
    g.spacing = spacing;
    Volume v(g, 0.0f);
    const int step = 18;  // samples y >= 18 hold 100 HU; the step lies at y = 17.5 cells
    for (int k = 0; k < g.dims.z; ++k)
      for (int j = 0; j < g.dims.y; ++j)
        for (int i = 0; i < g.dims.x; ++i) v.at(i, j, k) = k < 3 ? kAir : (j >= step ? 100.0f : 0.0f);
    WallMaskParams mp;  // layers by distance: the planes z = 3, 4, ... are their own layers
    mp.exclude_border_air = false;
    const WallMasks m = layered_wall_masks(v, mp);
    const Volume f = masked_wall_filter(v, m, p);
    for (int j = step - 6; j < step + 6; ++j) {
      const double t = (step - 0.5 - j) * spacing.y;  // centre to step, mm (negative beyond)
      const double expected = 100.0 * std::clamp((0.5 * w - t) / w, 0.0, 1.0);
      ASSERT_NEAR(f.at(12, j, 3), expected, 1e-3)
          << "sample y = " << j << ", " << t << " mm before the step, spacing " << spacing.x << " x "
          << spacing.y << " x " << spacing.z;
    }
  }
}

}  // namespace
}  // namespace colonray
