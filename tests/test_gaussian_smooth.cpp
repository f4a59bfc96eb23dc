#include "features/gaussian_smooth.h"

#include <cmath>
#include <numeric>

#include <gtest/gtest.h>

#include "src/core/errors.h"

namespace colonray {
namespace {

TEST(GaussianSmooth, KernelIsNormalisedAndFollowsSpacing) {
  const std::vector<double> fine = gaussian_kernel(1.0, 0.5);
  const std::vector<double> coarse = gaussian_kernel(1.0, 2.0);
  EXPECT_NEAR(std::accumulate(fine.begin(), fine.end(), 0.0), 1.0, 1e-12);
  EXPECT_NEAR(std::accumulate(coarse.begin(), coarse.end(), 0.0), 1.0, 1e-12);
  EXPECT_EQ(fine.size(), 2u * 6u + 1u);   // 3 sigma = 6 voxels of 0.5 mm
  EXPECT_EQ(coarse.size(), 2u * 2u + 1u); // ceil(1.5) = 2 voxels of 2 mm
  EXPECT_THROW(gaussian_kernel(-1.0, 1.0), InvalidInput);
  EXPECT_THROW(gaussian_kernel(NAN, 1.0), InvalidInput);
}

TEST(GaussianSmooth, ConstantStaysConstantAndImpulseSpreadsInMillimetres) {
  VolumeGeometry g;
  g.dims = {41, 41, 21};
  g.spacing = {0.5, 0.5, 1.0};
  Volume flat(g, 40.0f);
  const Volume flat_s = gaussian_smooth(flat, 1.5);
  for (float v : flat_s.samples()) ASSERT_NEAR(v, 40.0f, 1e-4f);

  Volume impulse(g, 0.0f);
  impulse.at(20, 20, 10) = 1000.0f;
  const Volume s = gaussian_smooth(impulse, 1.0);
  double sum = 0.0, var_x = 0.0, var_z = 0.0;
  for (int k = 0; k < g.dims.z; ++k)
    for (int j = 0; j < g.dims.y; ++j)
      for (int i = 0; i < g.dims.x; ++i) {
        const double w = s.at(i, j, k);
        sum += w;
        var_x += w * std::pow((i - 20) * 0.5, 2);
        var_z += w * std::pow((k - 10) * 1.0, 2);
      }
  EXPECT_NEAR(sum, 1000.0, 1e-2);
  // The spread is 1 mm along x (0.5 mm voxels) and along z (1 mm voxels) alike,
  // up to the discretisation of the truncated kernel.
  EXPECT_NEAR(std::sqrt(var_x / sum), 1.0, 0.03);
  EXPECT_NEAR(std::sqrt(var_z / sum), 1.0, 0.06);
}

}  // namespace
}  // namespace colonray
