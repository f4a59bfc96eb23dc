// Lumen mask (connected air inside the body) and the exact Euclidean distance transform.
#include "features/lumen_mask.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <deque>
#include <limits>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "features/distance_transform.h"
#include "src/core/errors.h"
#include "src/core/random.h"

namespace colonray {
namespace {

constexpr float kAir = -1000.0f;
constexpr float kTissue = 40.0f;

VolumeGeometry geometry(glm::ivec3 dims, glm::dvec3 spacing = glm::dvec3(1.0),
                        glm::dvec3 origin = glm::dvec3(0.0)) {
  VolumeGeometry g;
  g.dims = dims;
  g.spacing = spacing;
  g.origin = origin;
  return g;
}

// Sets every voxel whose centre is within `radius_mm` of `centre` (world) to `value`.
void fill_ball(Volume& v, const glm::dvec3& centre, double radius_mm, float value) {
  const glm::ivec3 d = v.dims();
  for (int k = 0; k < d.z; ++k)
    for (int j = 0; j < d.y; ++j)
      for (int i = 0; i < d.x; ++i)
        if (glm::length(v.geometry().world_from_voxel(glm::dvec3(i, j, k)) - centre) <= radius_mm)
          v.at(i, j, k) = value;
}

// A body of tissue with outside air in a frame around it, and two air balls inside.
Volume two_balls(glm::dvec3 spacing = glm::dvec3(1.0)) {
  const glm::ivec3 dims(40, 30, 30);
  Volume v(geometry(dims, spacing), kTissue);
  for (int k = 0; k < dims.z; ++k)
    for (int j = 0; j < dims.y; ++j)
      for (int i = 0; i < dims.x; ++i)
        if (i < 2 || j < 2 || k < 2 || i >= dims.x - 2 || j >= dims.y - 2 || k >= dims.z - 2)
          v.at(i, j, k) = kAir;
  fill_ball(v, v.geometry().world_from_voxel({12, 15, 15}) , 6.0 * spacing.x, kAir);  // large
  fill_ball(v, v.geometry().world_from_voxel({30, 15, 15}), 3.0 * spacing.x, kAir);   // small
  return v;
}

// Reference labelling: breadth-first flood fill of every air voxel. Returns the voxel
// counts of the components that do not touch the border, and the label of each voxel
// (-1 for tissue).
struct ReferenceComponents {
  std::vector<std::size_t> inside_sizes;
  std::vector<int> label;
  std::vector<std::uint8_t> border;  // per label
  std::vector<std::size_t> sizes;    // per label
};

ReferenceComponents flood_fill(const Volume& v, float threshold, bool full) {
  const glm::ivec3 d = v.dims();
  ReferenceComponents out;
  out.label.assign(v.size(), -1);
  for (int k = 0; k < d.z; ++k)
    for (int j = 0; j < d.y; ++j)
      for (int i = 0; i < d.x; ++i) {
        const std::size_t start = v.index(i, j, k);
        if (!(v.at(i, j, k) < threshold) || out.label[start] >= 0) continue;
        const int id = static_cast<int>(out.sizes.size());
        out.sizes.push_back(0);
        out.border.push_back(0);
        std::deque<glm::ivec3> queue{{i, j, k}};
        out.label[start] = id;
        while (!queue.empty()) {
          const glm::ivec3 p = queue.front();
          queue.pop_front();
          ++out.sizes[static_cast<std::size_t>(id)];
          if (p.x == 0 || p.y == 0 || p.z == 0 || p.x == d.x - 1 || p.y == d.y - 1 || p.z == d.z - 1)
            out.border[static_cast<std::size_t>(id)] = 1;
          for (int dz = -1; dz <= 1; ++dz)
            for (int dy = -1; dy <= 1; ++dy)
              for (int dx = -1; dx <= 1; ++dx) {
                const int manhattan = std::abs(dx) + std::abs(dy) + std::abs(dz);
                if (manhattan == 0 || (!full && manhattan > 1)) continue;
                const glm::ivec3 q = p + glm::ivec3(dx, dy, dz);
                if (q.x < 0 || q.y < 0 || q.z < 0 || q.x >= d.x || q.y >= d.y || q.z >= d.z) continue;
                const std::size_t qi = v.index(q.x, q.y, q.z);
                if (!(v.at(q.x, q.y, q.z) < threshold) || out.label[qi] >= 0) continue;
                out.label[qi] = id;
                queue.push_back(q);
              }
        }
      }
  for (std::size_t c = 0; c < out.sizes.size(); ++c)
    if (!out.border[c]) out.inside_sizes.push_back(out.sizes[c]);
  std::sort(out.inside_sizes.rbegin(), out.inside_sizes.rend());
  return out;
}

TEST(LumenMask, PicksTheLargestInsideAirComponentAndCropsWithAMargin) {
  const Volume v = two_balls();
  const LumenMask m = extract_lumen_mask(v);
  ASSERT_EQ(m.components.size(), 2u);
  EXPECT_GT(m.components[0].voxels, m.components[1].voxels);
  EXPECT_EQ(m.chosen, 0u);
  EXPECT_EQ(m.lumen_voxels, m.components[0].voxels);
  // The 6 mm ball around voxel (12, 15, 15): bounding box 6..18, crop one voxel wider.
  EXPECT_EQ(m.offset, glm::ivec3(5, 8, 8));
  EXPECT_EQ(m.dims, glm::ivec3(15, 15, 15));
  std::size_t ones = 0;
  for (std::uint8_t b : m.voxels) ones += b;
  EXPECT_EQ(ones, m.lumen_voxels);
  // Every source voxel: in the mask iff it is air of the large ball.
  for (int k = 0; k < v.dims().z; ++k)
    for (int j = 0; j < v.dims().y; ++j)
      for (int i = 0; i < v.dims().x; ++i) {
        const bool expected = v.at(i, j, k) < -650.0f && glm::length(glm::dvec3(i - 12, j - 15, k - 15)) <= 6.0;
        ASSERT_EQ(m.contains_source_voxel({i, j, k}), expected) << "voxel " << i << " " << j << " " << k;
      }
  // The crop's margin is background.
  for (int k = 0; k < m.dims.z; ++k)
    for (int j = 0; j < m.dims.y; ++j)
      for (int i = 0; i < m.dims.x; ++i)
        if (i == 0 || j == 0 || k == 0 || i == m.dims.x - 1 || j == m.dims.y - 1 || k == m.dims.z - 1) {
          ASSERT_EQ(m.voxels[m.index(i, j, k)], 0) << i << " " << j << " " << k;
        }
  EXPECT_EQ(m.world_from_mask_voxel({0, 0, 0}), v.geometry().world_from_voxel({5, 8, 8}));
}

TEST(LumenMask, SeedSelectsItsComponentAndBadSeedsAreRejected) {
  const Volume v = two_balls(glm::dvec3(0.7, 0.7, 1.0));
  LumenMaskOptions o;
  o.seed_world = v.geometry().world_from_voxel({30.2, 15.0, 14.8});
  const LumenMask small = extract_lumen_mask(v, o);
  EXPECT_EQ(small.chosen, 1u);
  EXPECT_TRUE(small.contains_source_voxel({30, 15, 15}));
  EXPECT_FALSE(small.contains_source_voxel({12, 15, 15}));
  EXPECT_EQ(small.lumen_voxels, small.components[1].voxels);

  auto expect_rejected = [&](const glm::dvec3& seed, const std::string& word) {
    LumenMaskOptions bad;
    bad.seed_world = seed;
    try {
      (void)extract_lumen_mask(v, bad);
      ADD_FAILURE() << "seed (" << seed.x << ", " << seed.y << ", " << seed.z << ") accepted";
    } catch (const InvalidInput& e) {
      EXPECT_NE(std::string(e.what()).find(word), std::string::npos) << e.what();
    }
  };
  expect_rejected(v.geometry().world_from_voxel({20, 15, 15}), "not air");       // tissue
  expect_rejected(v.geometry().world_from_voxel({0, 0, 0}), "volume border");    // outside air
  expect_rejected(v.geometry().world_from_voxel({-5, 15, 15}), "outside the volume");
}

TEST(LumenMask, ConnectivitySixKeepsDiagonalNeighboursApart) {
  Volume v(geometry({8, 8, 8}), kTissue);
  v.at(3, 3, 3) = kAir;
  v.at(4, 4, 4) = kAir;  // touches (3, 3, 3) at a corner only
  v.at(4, 4, 3) = kTissue;
  LumenMaskOptions six;
  const LumenMask m6 = extract_lumen_mask(v, six);
  EXPECT_EQ(m6.components.size(), 2u);
  EXPECT_EQ(m6.lumen_voxels, 1u);
  LumenMaskOptions full;
  full.connectivity = VoxelConnectivity::k26;
  const LumenMask m26 = extract_lumen_mask(v, full);
  EXPECT_EQ(m26.components.size(), 1u);
  EXPECT_EQ(m26.lumen_voxels, 2u);
}

TEST(LumenMask, MatchesFloodFillOnRandomVolumes) {
  // Random air: many components of every shape, some touching the border. The fractions
  // sit below each connectivity's percolation threshold (site percolation: about 0.31 for
  // 6-, 0.10 for 26-connectivity), so inside components exist in every case; at 40 % and
  // 55 % air the 26-connected air is one border component and the comparison below never
  // ran. A plausible bug caught here (and missed before): one diagonal neighbour row,
  // (j + 1, k - 1), left out of the 26-connected union.
  struct Case {
    double fraction;
    bool full;
  };
  for (const Case tc : {Case{0.25, false}, Case{0.30, false}, Case{0.06, true}, Case{0.09, true}}) {
    const double fraction = tc.fraction;
    const bool full = tc.full;
    {
      Volume v(geometry({23, 19, 17}), kTissue);
      Rng rng(42, static_cast<std::uint64_t>(fraction * 100.0), full ? 1 : 0);
      for (float& s : v.samples()) s = rng.uniform() < fraction ? kAir : kTissue;
      // NaN is never air.
      v.at(5, 5, 5) = std::numeric_limits<float>::quiet_NaN();
      const ReferenceComponents ref = flood_fill(v, -650.0f, full);
      LumenMaskOptions o;
      o.connectivity = full ? VoxelConnectivity::k26 : VoxelConnectivity::k6;
      ASSERT_GE(ref.inside_sizes.size(), 2u) << "air fraction " << fraction << ", 26-connected " << full
                                             << ": the fixture must have inside components to compare";
      const LumenMask m = extract_lumen_mask(v, o);
      std::vector<std::size_t> sizes;
      for (const AirComponent& c : m.components) sizes.push_back(c.voxels);
      EXPECT_EQ(sizes, ref.inside_sizes) << "air fraction " << fraction << ", 26-connected " << full;
      // The mask is exactly the reference's first largest inside component (first met in
      // storage order among equals, as the reference's labels are numbered).
      int chosen = -1;
      for (std::size_t c = 0; c < ref.sizes.size(); ++c) {
        if (!ref.border[c] && ref.sizes[c] == ref.inside_sizes[0]) {
          chosen = static_cast<int>(c);
          break;
        }
      }
      for (int k = 0; k < v.dims().z; ++k)
        for (int j = 0; j < v.dims().y; ++j)
          for (int i = 0; i < v.dims().x; ++i)
            ASSERT_EQ(m.contains_source_voxel({i, j, k}), ref.label[v.index(i, j, k)] == chosen)
                << "voxel " << i << " " << j << " " << k << ", air fraction " << fraction
                << ", 26-connected " << full;
    }
  }
}

TEST(LumenMask, RejectsVolumesWithoutInsideAirAndBadThresholds) {
  Volume all_tissue(geometry({6, 6, 6}), kTissue);
  EXPECT_THROW((void)extract_lumen_mask(all_tissue), InvalidInput);
  Volume all_air(geometry({6, 6, 6}), kAir);
  try {
    (void)extract_lumen_mask(all_air);
    ADD_FAILURE() << "all-air volume accepted";
  } catch (const InvalidInput& e) {
    EXPECT_NE(std::string(e.what()).find("border"), std::string::npos) << e.what();
  }
  LumenMaskOptions o;
  o.threshold_hu = std::numeric_limits<float>::infinity();
  EXPECT_THROW((void)extract_lumen_mask(two_balls(), o), InvalidInput);
}

// ---------------------------------------------------------------------------------
// Distance transform

std::vector<float> brute_force_distance(const std::vector<std::uint8_t>& mask, glm::ivec3 d,
                                        glm::dvec3 h) {
  std::vector<glm::dvec3> background;
  for (int k = 0; k < d.z; ++k)
    for (int j = 0; j < d.y; ++j)
      for (int i = 0; i < d.x; ++i)
        if (!mask[static_cast<std::size_t>(i + d.x * (j + d.y * k))]) background.push_back(glm::dvec3(i, j, k) * h);
  std::vector<float> out(mask.size());
  for (int k = 0; k < d.z; ++k)
    for (int j = 0; j < d.y; ++j)
      for (int i = 0; i < d.x; ++i) {
        double best = std::numeric_limits<double>::infinity();
        const glm::dvec3 p = glm::dvec3(i, j, k) * h;
        for (const glm::dvec3& b : background) best = std::min(best, glm::length(p - b));
        out[static_cast<std::size_t>(i + d.x * (j + d.y * k))] = static_cast<float>(best);
      }
  return out;
}

TEST(DistanceTransform, EqualsBruteForceForAnisotropicSpacing) {
  const glm::ivec3 d(17, 13, 11);
  for (const glm::dvec3 h : {glm::dvec3(1.0), glm::dvec3(0.7, 0.7, 2.0), glm::dvec3(1.3, 0.4, 0.9)}) {
    for (const double density : {0.02, 0.3}) {
      std::vector<std::uint8_t> mask(static_cast<std::size_t>(d.x * d.y * d.z));
      Rng rng(7, static_cast<std::uint64_t>(density * 100), static_cast<std::uint64_t>(h.z * 10));
      for (auto& m : mask) m = rng.uniform() < density ? 0 : 1;
      mask[0] = 0;  // at least one background voxel
      const std::vector<float> fast = distance_to_background_mm(mask, d, h);
      const std::vector<float> slow = brute_force_distance(mask, d, h);
      for (std::size_t i = 0; i < mask.size(); ++i) {
        ASSERT_NEAR(fast[i], slow[i], 1e-5 * (1.0 + slow[i]))
            << "voxel " << i << ", spacing " << h.x << " " << h.y << " " << h.z << ", background "
            << density;
      }
    }
  }
}

TEST(DistanceTransform, SingleBackgroundVoxelGivesPhysicalDistanceAndNoneGivesInfinity) {
  const glm::ivec3 d(9, 7, 5);
  const glm::dvec3 h(0.7, 0.7, 2.0);
  std::vector<std::uint8_t> mask(static_cast<std::size_t>(d.x * d.y * d.z), 1);
  mask[static_cast<std::size_t>(2 + d.x * (3 + d.y * 1))] = 0;
  const std::vector<float> sq = squared_distance_to_background_mm2(mask, d, h);
  // Voxel (8, 0, 4): offsets (6, -3, 3) voxels.
  const double expected = std::pow(6 * 0.7, 2) + std::pow(3 * 0.7, 2) + std::pow(3 * 2.0, 2);
  EXPECT_NEAR(sq[static_cast<std::size_t>(8 + d.x * (0 + d.y * 4))], expected, 1e-4);
  EXPECT_EQ(sq[static_cast<std::size_t>(2 + d.x * (3 + d.y * 1))], 0.0f);
  std::fill(mask.begin(), mask.end(), 1);
  for (float v : distance_to_background_mm(mask, d, h)) ASSERT_TRUE(std::isinf(v));
}

TEST(DistanceTransform, RejectsBadSizesAndSpacings) {
  std::vector<std::uint8_t> mask(8, 1);
  EXPECT_THROW((void)distance_to_background_mm(mask, {2, 2, 3}, glm::dvec3(1.0)), InvalidInput);
  EXPECT_THROW((void)distance_to_background_mm(mask, {2, 2, 2}, {1.0, 0.0, 1.0}), InvalidInput);
  EXPECT_THROW((void)distance_to_background_mm(mask, {0, 2, 2}, glm::dvec3(1.0)), InvalidInput);
}

}  // namespace
}  // namespace colonray
