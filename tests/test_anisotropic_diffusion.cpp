// Anisotropic diffusion as a volume pre-filter (thesis §2.2.2): noise in tissue goes
// down while the lumen edge stays where it was, the curvature of a noisy sphere is less
// noisy after it, and the pipeline applies it to every stage when the scene asks.
#include <cmath>
#include <memory>
#include <numbers>
#include <vector>

#include <gtest/gtest.h>

#include "features/shape_index.h"
#include "src/core/errors.h"
#include "src/core/random.h"
#include "src/pipeline/pipeline.h"
#include "src/prefilter/anisotropic_diffusion.h"
#include "src/scene/scene.h"
#include "tests/implicit_fixtures.h"

namespace colonray {
namespace {

constexpr double kRadius = 6.0;      // mm, tissue sphere in air
constexpr double kSpacing = 0.7;     // mm
constexpr double kNoiseHu = 40.0;    // white noise, as CT (the phantom's default is 20)

// Air (−1000 HU) around a tissue sphere (40 HU) with a CT-like edge (an erf profile of
// 0.5 mm), plus seeded Gaussian white noise of `noise` HU.
std::shared_ptr<const Volume> noisy_sphere(double noise) {
  const glm::ivec3 dims(28);
  const glm::dvec3 origin(-0.5 * kSpacing * (dims.x - 1));
  auto clean = testing::sample_field(testing::make_geometry(dims, glm::dvec3(kSpacing), origin),
                                     [](const glm::dvec3& p) {
                                       const double d = kRadius - glm::length(p);  // > 0 inside
                                       return -480.0 + 520.0 * std::erf(d / (0.5 * std::sqrt(2.0)));
                                     });
  auto v = std::make_shared<Volume>(*clean);
  Rng rng(7);
  for (float& s : v->samples()) s += static_cast<float>(noise * rng.normal());
  return v;
}

double rms_inside(const Volume& v, const Volume& reference, double max_r) {
  double sum = 0.0;
  int n = 0;
  const glm::ivec3 d = v.dims();
  for (int k = 0; k < d.z; ++k) {
    for (int j = 0; j < d.y; ++j) {
      for (int i = 0; i < d.x; ++i) {
        if (glm::length(v.geometry().world_from_voxel(glm::dvec3(i, j, k))) > max_r) continue;
        const double e = v.at(i, j, k) - reference.at(i, j, k);
        sum += e * e;
        ++n;
      }
    }
  }
  return std::sqrt(sum / n);
}

// Where the −650 HU crossing lies along a ray from the centre (trilinear, bisection).
double edge_radius(const Volume& v, const glm::dvec3& dir) {
  double lo = kRadius - 2.0, hi = kRadius + 2.0;
  for (int it = 0; it < 40; ++it) {
    const double mid = 0.5 * (lo + hi);
    const double f = v.sample_trilinear(v.geometry().voxel_from_world(mid * dir));
    (f > -650.0 ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

std::vector<glm::dvec3> fibonacci(int n) {
  std::vector<glm::dvec3> out;
  const double golden = std::numbers::pi * (3.0 - std::sqrt(5.0));
  for (int i = 0; i < n; ++i) {
    const double z = 1.0 - 2.0 * (i + 0.5) / n, r = std::sqrt(1.0 - z * z);
    out.emplace_back(r * std::cos(golden * i), r * std::sin(golden * i), z);
  }
  return out;
}

TEST(AnisotropicDiffusion, TissueNoiseDropsAndTheLumenEdgeStays) {
  const auto clean = noisy_sphere(0.0);
  const auto noisy = noisy_sphere(kNoiseHu);
  for (DiffusionMethod method : {DiffusionMethod::kGradient, DiffusionMethod::kCurvature}) {
    AnisotropicDiffusionParams p;
    p.method = method;
    p.iterations = 10;
    p.conductance = 3.0;
    const Volume out = anisotropic_diffusion(*noisy, p);
    ASSERT_EQ(out.dims(), noisy->dims());
    EXPECT_EQ(out.geometry().spacing, noisy->geometry().spacing);
    for (float s : out.samples()) ASSERT_TRUE(std::isfinite(s));
    // Inside the tissue (2 mm from the edge): the noise falls to under half.
    const double before = rms_inside(*noisy, *clean, kRadius - 2.0);
    const double after = rms_inside(out, *clean, kRadius - 2.0);
    EXPECT_NEAR(before, kNoiseHu, 3.0);
    EXPECT_LT(after, 0.5 * before) << to_string(method);
    // The edge: the −650 HU crossing moves by less than a fifth of a voxel on average.
    double shift = 0.0;
    const std::vector<glm::dvec3> dirs = fibonacci(100);
    for (const glm::dvec3& d : dirs) shift += std::abs(edge_radius(out, d) - edge_radius(*clean, d));
    EXPECT_LT(shift / dirs.size(), 0.2 * kSpacing) << to_string(method);
  }
}

TEST(AnisotropicDiffusion, CurvednessOfANoisySphereIsLessNoisy) {
  // σ = 0.7 mm: the finest curvature scale the spacing allows; there the noise shows.
  // Measured: 0.0185 mm⁻¹ RMS raw, 0.0102 after 10 iterations at conductance 3 (0.0173
  // after the gentler defaults, 5 at 1).
  const auto noisy = noisy_sphere(kNoiseHu);
  AnisotropicDiffusionParams p;
  p.iterations = 10;
  p.conductance = 3.0;
  const Volume out = anisotropic_diffusion(*noisy, p);
  VolumetricCurvatureOptions o;
  o.sigma_mm = 0.7;
  const VolumetricCurvature raw(*noisy, o), filtered(out, o);
  double e_raw = 0.0, e_filtered = 0.0;
  const std::vector<glm::dvec3> dirs = fibonacci(300);
  for (const glm::dvec3& d : dirs) {
    const glm::dvec3 q = kRadius * d;
    e_raw += std::pow(raw.at(q).curvedness - 1.0 / kRadius, 2);
    e_filtered += std::pow(filtered.at(q).curvedness - 1.0 / kRadius, 2);
  }
  e_raw = std::sqrt(e_raw / dirs.size());
  e_filtered = std::sqrt(e_filtered / dirs.size());
  EXPECT_LT(e_filtered, 0.7 * e_raw) << "RMS curvedness error, mm^-1: raw " << e_raw << ", diffused " << e_filtered;
}

TEST(AnisotropicDiffusion, RejectsBadParameters) {
  const auto v = noisy_sphere(0.0);
  AnisotropicDiffusionParams p;
  p.iterations = 0;
  EXPECT_THROW(anisotropic_diffusion(*v, p), InvalidInput);
  p.iterations = 2;
  p.conductance = 0.0;
  EXPECT_THROW(anisotropic_diffusion(*v, p), InvalidInput);
  p.conductance = 1.0;
  p.time_step_mm = kSpacing / 8.0;  // twice the stable limit
  EXPECT_THROW(anisotropic_diffusion(*v, p), InvalidInput);
  p.time_step_mm = 0.0;
  EXPECT_DOUBLE_EQ(diffusion_time_step(p, v->geometry()), kSpacing / 16.0);
}

Scene prefilter_scene(const std::vector<std::string>& overrides) {
  return parse_scene(R"(
[volume.phantom]
size = "small"
seed = 3
[camera]
position = [0.0, 0.0, -20.0]
look_at = [0.0, 0.0, 20.0]
width = 16
height = 16
)",
                     "prefilter-test.toml", ".", overrides);
}

TEST(PrefilterScene, ThePipelineDiffusesTheVolumeWhenTheSceneAsks) {
  StageCache cache;
  Timings timings;
  Pipeline plain(prefilter_scene({}), cache, timings);
  Pipeline diffused(prefilter_scene({"volume.prefilter.method=\"curvature_anisotropic\"",
                                     "volume.prefilter.iterations=2"}),
                    cache, timings);
  const auto a = plain.volume();
  const auto b = diffused.volume();
  ASSERT_NE(a.get(), b.get());
  ASSERT_EQ(a->dims(), b->dims());
  double diff = 0.0;
  for (std::size_t i = 0; i < a->size(); ++i) diff += std::abs(a->samples()[i] - b->samples()[i]);
  EXPECT_GT(diff / a->size(), 1.0) << "mean |change| in HU";
  EXPECT_EQ(diffused.volume().get(), b.get()) << "cached";
  const Scene s = prefilter_scene({"volume.prefilter.iterations=3", "volume.prefilter.conductance=2"});
  ASSERT_TRUE(s.volume.prefilter);
  EXPECT_EQ(s.volume.prefilter->method, DiffusionMethod::kGradient);
  EXPECT_EQ(s.volume.prefilter->iterations, 3);
  EXPECT_EQ(s.volume.prefilter->conductance, 2.0);
  for (const char* bad : {"volume.prefilter.method=\"median\"", "volume.prefilter.iterations=0",
                          "volume.prefilter.conductance=0", "volume.prefilter.bogus=1"}) {
    try {
      prefilter_scene({bad});
      FAIL() << bad << " was accepted";
    } catch (const SceneError& e) {
      const std::string key = std::string(bad).substr(0, std::string(bad).find('='));
      EXPECT_NE(std::string(e.what()).find(key), std::string::npos) << bad << ": " << e.what();
    }
  }
  const Scene file = load_scene(concat(COLONRAY_SOURCE_DIR, "/scenes/anisotropic_diffusion.toml"));
  ASSERT_TRUE(file.volume.prefilter);
  EXPECT_EQ(file.volume.prefilter->iterations, AnisotropicDiffusionParams{}.iterations);
  Pipeline unstable(prefilter_scene({"volume.prefilter.time_step=0.5"}), cache, timings);
  EXPECT_THROW(unstable.volume(), SceneError);
}

}  // namespace
}  // namespace colonray
