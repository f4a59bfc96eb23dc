// Improved Perlin noise (render/perlin_noise.h): reference value, determinism, range,
// variation, continuity and the vein intensity of thesis §6.1.1.
#include "render/perlin_noise.h"

#include <cmath>

#include <gtest/gtest.h>

#include "src/core/errors.h"
#include "src/core/random.h"

namespace colonray {
namespace {

TEST(PerlinNoise, SeedZeroIsPerlinsReferenceImplementation) {
  // Perlin's ImprovedNoise.java gives noise(3.14, 42, 7) = 0.13691995878400012.
  const PerlinNoise reference(0);
  EXPECT_NEAR(reference.noise({3.14, 42.0, 7.0}), 0.13691995878400012, 1e-12);
}

TEST(PerlinNoise, ZeroAtLatticePoints) {
  const PerlinNoise n(7);
  for (int i = -3; i <= 3; ++i) EXPECT_EQ(n.noise({i, 2 * i, -i + 5}), 0.0) << i;
}

TEST(PerlinNoise, DeterministicPerSeedAndDifferentAcrossSeeds) {
  const PerlinNoise a(42), b(42), c(43);
  Rng rng(5);
  int differ = 0;
  for (int i = 0; i < 1000; ++i) {
    const glm::dvec3 p(rng.uniform(-50, 50), rng.uniform(-50, 50), rng.uniform(-50, 50));
    EXPECT_EQ(a.noise(p), b.noise(p)) << p.x << " " << p.y << " " << p.z;
    EXPECT_EQ(a.fractal(p, 4, 0.8), b.fractal(p, 4, 0.8));
    if (std::abs(a.noise(p) - c.noise(p)) > 1e-3) ++differ;
  }
  EXPECT_GT(differ, 900);
}

TEST(PerlinNoise, WithinMinusOneOneAndVaries) {
  const PerlinNoise n(3);
  Rng rng(11);
  double sum = 0.0, sum2 = 0.0, lo = 1.0, hi = -1.0;
  const int count = 200000;
  for (int i = 0; i < count; ++i) {
    const glm::dvec3 p(rng.uniform(-300, 300), rng.uniform(-300, 300), rng.uniform(-300, 300));
    const double v = n.noise(p);
    const double f = n.fractal(p, 5, 0.37);
    ASSERT_GE(v, -1.0);
    ASSERT_LE(v, 1.0);
    ASSERT_GE(f, -1.0);
    ASSERT_LE(f, 1.0);
    const double c = vein_intensity(f);
    ASSERT_GE(c, 0.0);
    ASSERT_LE(c, 1.0);
    sum += v;
    sum2 += v * v;
    lo = std::min(lo, v);
    hi = std::max(hi, v);
  }
  const double mean = sum / count, sd = std::sqrt(sum2 / count - mean * mean);
  EXPECT_NEAR(mean, 0.0, 0.01);
  EXPECT_GT(sd, 0.15);   // improved 3D noise: about 0.2
  EXPECT_LT(lo, -0.6);
  EXPECT_GT(hi, 0.6);
}

TEST(PerlinNoise, ContinuousAndSmooth) {
  const PerlinNoise n(9);
  Rng rng(2);
  for (int i = 0; i < 1000; ++i) {
    const glm::dvec3 p(rng.uniform(-20, 20), rng.uniform(-20, 20), rng.uniform(-20, 20));
    // |∇noise| is bounded (by about 3 per unit): a step of 1e-4 changes it by < 1e-3.
    EXPECT_LT(std::abs(n.noise(p + glm::dvec3(1e-4, -1e-4, 1e-4)) - n.noise(p)), 1e-3);
  }
}

TEST(PerlinNoise, VeinIntensityIsOneMinusAbs) {
  EXPECT_EQ(vein_intensity(0.0), 1.0);
  EXPECT_DOUBLE_EQ(vein_intensity(0.25), 0.75);
  EXPECT_DOUBLE_EQ(vein_intensity(-0.25), 0.75);
  EXPECT_EQ(vein_intensity(1.0), 0.0);
  EXPECT_EQ(vein_intensity(-1.0), 0.0);
}

TEST(PerlinNoise, FractalRejectsBadParameters) {
  const PerlinNoise n(1);
  EXPECT_THROW((void)n.fractal({0, 0, 0}, 0, 1.0), InvalidInput);
  EXPECT_THROW((void)n.fractal({0, 0, 0}, 17, 1.0), InvalidInput);
  EXPECT_THROW((void)n.fractal({0, 0, 0}, 3, 0.0), InvalidInput);
  EXPECT_THROW((void)n.fractal({0, 0, 0}, 3, 1.0, 0.5), InvalidInput);
  EXPECT_THROW((void)n.fractal({0, 0, 0}, 3, 1.0, 2.0, 0.0), InvalidInput);
  EXPECT_THROW((void)n.fractal({0, 0, 0}, 3, std::nan("")), InvalidInput);
}

TEST(PerlinNoise, FractalOfOneOctaveIsTheNoise) {
  const PerlinNoise n(4);
  const glm::dvec3 p(1.3, -2.7, 0.45);
  EXPECT_DOUBLE_EQ(n.fractal(p, 1, 2.0), n.noise(p * 2.0));
}

}  // namespace
}  // namespace colonray
