// Behind-the-wall probes and shaders (render/behind_wall.h), candidate visualization
// (render/candidate_shader.h) and their scene sections, against analytic answers on
// volumes built in code.
#include "render/behind_wall.h"

#include <sys/wait.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <memory>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include "tests/cli_runner.h"

#include "meshing/marching_cubes.h"
#include "render/camera.h"
#include "render/candidate_shader.h"
#include "render/film.h"
#include "render/implicit_tracer.h"
#include "render/integrator.h"
#include "render/lights.h"
#include "src/core/errors.h"
#include "src/pipeline/behind_wall_shading.h"
#include "src/pipeline/pipeline.h"
#include "render/image_metrics.h"
#include "src/scene/scene.h"
#include "tests/implicit_fixtures.h"
#include "tests/temp_dir.h"

namespace colonray {
namespace {

using testing::make_geometry;
using testing::sample_field;

// A hit at `position` with normal `normal` (into the lumen), the ray along `direction`.
struct HitFixture {
  Ray ray;
  SurfaceHit hit;
  ShadingPoint point(int px = 0, int py = 0) const { return ShadingPoint{ray, hit, ray.direction, px, py}; }
};

HitFixture make_hit(const glm::dvec3& position, const glm::dvec3& normal, const glm::dvec3& direction) {
  HitFixture f;
  f.ray.direction = glm::normalize(direction);
  f.ray.origin = position - 30.0 * f.ray.direction;
  f.hit.hit = true;
  f.hit.t = 30.0;
  f.hit.position = position;
  f.hit.normal = glm::normalize(normal);
  f.hit.geometric_normal = f.hit.normal;
  return f;
}

PhongShader test_base() {
  PhongParams p;
  p.wall_color = {0.8f, 0.55f, 0.5f};
  p.ambient_light = {0.2f, 0.15f, 0.05f};
  p.kd = glm::vec3(0.7f);
  p.ks = glm::vec3(0.3f, 0.25f, 0.2f);
  p.shininess = 16.0;
  p.background = {0.1f, 0.0f, 0.2f};
  DirectionalLightParams d;
  d.direction = glm::dvec3(0.3, -0.2, 1.0);
  d.intensity = glm::vec3(1.0f, 0.9f, 0.8f);
  PointLightParams pl;
  pl.intensity = glm::vec3(0.3f);
  return PhongShader(p, {std::make_shared<DirectionalLight>(d), std::make_shared<PointLight>(pl)});
}

void expect_rgb_near(const glm::vec3& got, const glm::vec3& want, float tol, const std::string& what) {
  for (int c = 0; c < 3; ++c) EXPECT_NEAR(got[c], want[c], tol) << what << " channel " << c;
}

// --- the two-slab volume of the compositing tests ----------------------------------------
// 1 mm voxels with centres at x = 0.5, 1.5, ...: 40 HU up to x = 3.5 and 200 HU from 4.5,
// so the trilinear value crosses 120 HU exactly at x = 4. The hit is at x = 0, the ray
// along +x.
std::shared_ptr<const Volume> two_slabs() {
  return sample_field(make_geometry({40, 4, 4}, glm::dvec3(1.0), glm::dvec3(0.5, -1.5, -1.5)),
                      [](const glm::dvec3& p) { return p.x < 4.0 ? 40.0 : 200.0; });
}

const glm::vec3 kC1{0.9f, 0.5f, 0.4f};
const glm::vec3 kC2{0.2f, 0.3f, 1.0f};

TransferFunction two_ranges(double a1, double a2) {
  return TransferFunction({{-100.0, 120.0, kC1, a1}, {120.0, 1000.0, kC2, a2}});
}

TEST(TransferFunction, FindsHalfOpenRangesAndRejectsOverlaps) {
  const TransferFunction tf = two_ranges(0.2, 0.5);
  EXPECT_EQ(tf.find(-100.0), &tf.ranges()[0]);
  EXPECT_EQ(tf.find(119.9), &tf.ranges()[0]);
  EXPECT_EQ(tf.find(120.0), &tf.ranges()[1]);
  EXPECT_EQ(tf.find(1000.0), nullptr);
  EXPECT_EQ(tf.find(-101.0), nullptr);
  EXPECT_EQ(tf.find(std::nan("")), nullptr);
  EXPECT_THROW(TransferFunction({{0, 10, kC1, 0.1}, {5, 20, kC2, 0.1}}), InvalidInput);
  EXPECT_THROW(TransferFunction({{0, 10, kC1, 1.5}}), InvalidInput);
  EXPECT_THROW(TransferFunction({{10, 10, kC1, 0.5}}), InvalidInput);
  EXPECT_THROW(TransferFunction({{0, 10, glm::vec3(-1.0f), 0.5}}), InvalidInput);
  EXPECT_NO_THROW(TransferFunction::default_scale());
}

// Figure 5.27 as the text describes it (§5.3.2): air transparent, fat and blood shown,
// the wall partly transparent, muscle (40 HU, §5.3.1) slightly opaque — more than the
// wall, well short of opaque — and contrast (above 100 HU, §6.5) opaque white.
TEST(TransferFunction, DefaultScaleFollowsTheTextOfFigure527) {
  const TransferFunction tf = TransferFunction::default_scale();
  for (double air : {-1000.0, -800.0, -650.0, -400.0}) EXPECT_EQ(tf.find(air), nullptr) << air << " HU";
  const TransferRange* fat = tf.find(-100.0);
  const TransferRange* wall = tf.find(20.0);
  const TransferRange* muscle = tf.find(40.0);
  const TransferRange* blood = tf.find(60.0);
  const TransferRange* contrast = tf.find(100.0);
  ASSERT_TRUE(fat && wall && muscle && blood && contrast);
  EXPECT_NE(fat, wall);
  EXPECT_NE(wall, muscle);
  EXPECT_EQ(muscle, blood) << "blood and muscle are too close in HU to separate (§5.3.2)";
  EXPECT_NE(blood, contrast);
  EXPECT_GT(fat->opacity, 0.0);
  EXPECT_LT(fat->opacity, wall->opacity);
  EXPECT_GT(muscle->opacity, wall->opacity);
  EXPECT_LE(muscle->opacity, 0.5);
  EXPECT_GE(contrast->opacity, 0.9);
  EXPECT_GT(muscle->color.r, 2.0f * muscle->color.g) << "muscle red";
  EXPECT_EQ(contrast->color, glm::vec3(1.0f)) << "contrast white, as on the scan (§2.2.1)";
  EXPECT_GT(fat->color.r, fat->color.b) << "fat yellow";
}

// Without falloff: T1 = (1 − α1)^L1 over the first slab (L1 = 4 mm), T2 = (1 − α2)^(D − L1)
// over the second up to the max depth D; C = c1(1 − T1) + T1 c2 (1 − T2), A = 1 − T1 T2,
// for every step dividing 4 mm.
TEST(Compositing, TwoSlabsGiveTheAnalyticCompositeWithoutFalloff) {
  const auto volume = two_slabs();
  const WorldSampler sampler(*volume);
  const double a1 = 0.2, a2 = 0.5, depth = 10.0;
  const double t1 = std::pow(1 - a1, 4.0), t2 = std::pow(1 - a2, depth - 4.0);
  const glm::dvec3 want = glm::dvec3(kC1) * (1 - t1) + t1 * glm::dvec3(kC2) * (1 - t2);
  for (double step : {1.0, 0.5, 0.25, 0.125}) {
    MarchParams m;
    m.step_mm = step;
    m.max_depth_mm = depth;
    m.termination_opacity = 1.0;
    const Composite c = composite_behind(sampler, two_ranges(a1, a2), glm::dvec3(0.0), {1, 0, 0}, {-1, 0, 0}, m,
                                         nullptr);
    expect_rgb_near(c.color, glm::vec3(want), 2e-6f, concat("step ", step));
    EXPECT_NEAR(c.opacity, 1.0 - t1 * t2, 2e-6) << "step " << step;
    EXPECT_EQ(c.samples, static_cast<int>(depth / step)) << "step " << step;
  }
}

// With the linear falloff f(d) = 1 − d/F (F = 8 mm) the opacity exponent is ∫ f over each
// slab (midpoint samples integrate a linear f exactly): ∫0^4 f = 3, ∫4^8 f = 1, and the
// march ends at F.
TEST(Compositing, TwoSlabsGiveTheAnalyticCompositeWithFalloff) {
  const auto volume = two_slabs();
  const WorldSampler sampler(*volume);
  const double a1 = 0.2, a2 = 0.5;
  const double t1 = std::pow(1 - a1, 3.0), t2 = std::pow(1 - a2, 1.0);
  const glm::dvec3 want = glm::dvec3(kC1) * (1 - t1) + t1 * glm::dvec3(kC2) * (1 - t2);
  for (double step : {0.5, 0.25, 0.1}) {
    MarchParams m;
    m.step_mm = step;
    m.max_depth_mm = 20.0;
    m.falloff_mm = 8.0;
    m.termination_opacity = 1.0;
    const Composite c = composite_behind(sampler, two_ranges(a1, a2), glm::dvec3(0.0), {1, 0, 0}, {-1, 0, 0}, m,
                                         nullptr);
    expect_rgb_near(c.color, glm::vec3(want), 1e-5f, concat("step ", step));
    EXPECT_NEAR(c.opacity, 1.0 - t1 * t2, 1e-5) << "step " << step;
  }
  // Falloff in voxels: 8 voxels of 1 mm is the same march.
  MarchParams v;
  v.step_vox = 0.25;
  v.falloff_vox = 8.0;
  v.max_depth_mm = 20.0;
  const MarchParams mm = march_in_mm(v, 1.0);
  EXPECT_DOUBLE_EQ(mm.step_mm, 0.25);
  EXPECT_DOUBLE_EQ(mm.falloff_mm, 8.0);
}

TEST(Compositing, EarlyRayTerminationStopsOnceOpaque) {
  const auto volume = two_slabs();
  const WorldSampler sampler(*volume);
  MarchParams m;
  m.step_mm = 0.25;
  m.max_depth_mm = 10.0;
  m.termination_opacity = 0.9;
  const Composite c = composite_behind(sampler, two_ranges(0.2, 0.5), glm::dvec3(0.0), {1, 0, 0}, {-1, 0, 0}, m,
                                       nullptr);
  EXPECT_GE(c.opacity, 0.9f);
  EXPECT_LT(c.opacity, 0.9f + 0.16f);  // one 0.25 mm step of α2 = 0.5 adds at most 1 − 0.5^0.25
  EXPECT_LT(c.samples, 40);
  // Opaque at the first sample: one sample, its colour.
  const Composite o = composite_behind(sampler, two_ranges(1.0, 1.0), glm::dvec3(0.0), {1, 0, 0}, {-1, 0, 0}, m,
                                       nullptr);
  EXPECT_EQ(o.samples, 1);
  EXPECT_FLOAT_EQ(o.opacity, 1.0f);
  expect_rgb_near(o.color, kC1, 1e-6f, "opaque");
}

TEST(Compositing, RejectsBadParameters) {
  MarchParams m;
  m.step_mm = 0.0;
  EXPECT_THROW(check_march_params(m), InvalidInput);
  m = {};
  m.termination_opacity = 0.0;
  EXPECT_THROW(check_march_params(m), InvalidInput);
  m = {};
  m.falloff_mm = -1.0;
  EXPECT_THROW(check_march_params(m), InvalidInput);
  m = {};
  m.step_mm = 1e-6;
  EXPECT_THROW(check_march_params(m), InvalidInput);
  m = {};
  m.step_vox = -1.0;
  EXPECT_THROW(check_march_params(m), InvalidInput);
}

// --- shaders over the lighting of the base look -------------------------------------------

const std::vector<std::pair<glm::dvec3, glm::dvec3>> kViews = {
    {{-1, 0, 0}, {1, 0, 0}},          // head-on
    {{-1, 0, 0}, {0.8, 0.3, -0.52}},  // oblique
    {{-0.8, 0.6, 0}, {0.6, -0.2, 0.77}},
};

TEST(TransparencyShader, OpaqueTransferFunctionEqualsTheSurfaceRender) {
  const auto volume = two_slabs();
  const PhongShader base = test_base();
  const TransferFunction opaque({{-1e4, 1e4, base.params().wall_color, 1.0}});
  ShadingServices services;
  services.volume = volume.get();
  for (TransparencyMode mode : {TransparencyMode::kTransparent, TransparencyMode::kColorMapping}) {
    TransparencyParams params;
    params.mode = mode;
    params.behind_color = {0.0f, 1.0f, 0.0f};
    const TransparencyShader shader(params, opaque, base);
    for (const auto& [normal, direction] : kViews) {
      const HitFixture f = make_hit({2.0, 0.0, 0.0}, normal, direction);
      expect_rgb_near(shader.shade(f.point(), services), base.shade(f.point(), services), 2e-6f,
                      concat("mode ", static_cast<int>(mode)));
    }
  }
}

TEST(TransparencyShader, TransparentVolumeShowsTheBehindColourOrTheWall) {
  const auto volume = two_slabs();
  const PhongShader base = test_base();
  const TransferFunction clear({{-1e4, 1e4, glm::vec3(1.0f), 0.0}});
  ShadingServices services;
  services.volume = volume.get();
  TransparencyParams params;
  params.behind_color = {0.1f, 0.6f, 0.3f};
  const HitFixture f = make_hit({2.0, 0.0, 0.0}, {-1, 0, 0}, {1, 0, 0});
  expect_rgb_near(TransparencyShader(params, clear, base).shade(f.point(), services), params.behind_color, 1e-7f,
                  "transparent");
  params.mode = TransparencyMode::kColorMapping;  // the remainder is the wall colour: the base look
  expect_rgb_near(TransparencyShader(params, clear, base).shade(f.point(), services), base.shade(f.point(), services),
                  2e-6f, "colour mapping");
}

TEST(TransparencyShader, ColourMappingIsPhongWithTheCompositeAsWallColour) {
  const auto volume = two_slabs();
  const PhongShader base = test_base();
  ShadingServices services;
  services.volume = volume.get();
  TransparencyParams params;
  params.mode = TransparencyMode::kColorMapping;
  params.march.max_depth_mm = 10.0;
  params.march.termination_opacity = 1.0;
  const TransparencyShader shader(params, two_ranges(0.2, 0.5), base);
  const HitFixture f = make_hit({0.0, 0.0, 0.0}, {-1, 0, 0}, {1, 0, 0});
  const double t1 = std::pow(0.8, 4.0), t2 = std::pow(0.5, 6.0);
  const glm::vec3 texture = glm::vec3(glm::dvec3(kC1) * (1 - t1) + t1 * glm::dvec3(kC2) * (1 - t2) +
                                      t1 * t2 * glm::dvec3(base.params().wall_color));
  PhongParams p = base.params();
  p.wall_color = texture;
  const PhongShader want(p, {base.lights().begin(), base.lights().end()});
  expect_rgb_near(shader.shade(f.point(), services), want.shade(f.point(), services), 1e-5f, "colour mapping");
}

TEST(TransparencyShader, NeedsTheVolume) {
  const PhongShader base = test_base();
  const TransparencyShader shader({}, TransferFunction::default_scale(), base);
  const HitFixture f = make_hit({0.0, 0.0, 0.0}, {-1, 0, 0}, {1, 0, 0});
  EXPECT_THROW((void)shader.shade(f.point(), ShadingServices{}), InternalError);
}

// --- threshold projection -------------------------------------------------------------------
// 0.5 mm voxels (centres at multiples of 0.5 mm); along x: air up to 5, a ramp to a 0 HU
// wall at 6, a planted layer ramping from 0 HU at 6 + D0 to 100 HU at 6.5 + D0. Piecewise
// linear with kinks at sample centres, so the trilinear field is exactly this profile:
// the surface (−650 HU) is at x = 5.35 and the 40 HU crossing at 6.2 + D0.
double layer_profile(double x, double d0) {
  if (x <= 5.0) return -1000.0;
  if (x <= 6.0) return -1000.0 + 1000.0 * (x - 5.0);
  if (x <= 6.0 + d0) return 0.0;
  if (x <= 6.5 + d0) return 200.0 * (x - 6.0 - d0);
  return 100.0;
}

TEST(ThresholdProjection, DepthMatchesAPlantedLayer) {
  for (double d0 : {1.0, 2.5, 4.0}) {
    const auto volume = sample_field(make_geometry({40, 4, 4}, glm::dvec3(0.5), glm::dvec3(0.0, -1.0, -1.0)),
                                     [d0](const glm::dvec3& p) { return layer_profile(p.x, d0); });
    const WorldSampler sampler(*volume);
    const glm::dvec3 surface(5.35, 0.0, 0.0);
    ASSERT_NEAR(sampler.at(surface), -650.0, 1e-3);
    const double want = 6.2 + d0 - 5.35;
    for (double step : {0.1, 0.25, 0.3, 0.7}) {
      const std::optional<double> depth = threshold_depth(sampler, surface, {1, 0, 0}, 40.0, 10.0, step);
      ASSERT_TRUE(depth.has_value()) << "d0 " << d0 << " step " << step;
      EXPECT_NEAR(*depth, want, step) << "d0 " << d0 << " step " << step;
    }
    // Too shallow a probe finds nothing.
    EXPECT_FALSE(threshold_depth(sampler, surface, {1, 0, 0}, 40.0, want - 0.3, 0.1).has_value());
  }
}

TEST(ThresholdProjection, ShaderTintsByTheDepthAndLeavesTheWallElsewhere) {
  const double d0 = 2.5;
  const auto volume = sample_field(make_geometry({40, 4, 4}, glm::dvec3(0.5), glm::dvec3(0.0, -1.0, -1.0)),
                                   [d0](const glm::dvec3& p) { return layer_profile(p.x, d0); });
  const PhongShader base = test_base();
  ThresholdProjectionParams params;
  params.max_depth_mm = 6.0;
  params.step_mm = 0.05;
  params.strength = 1.0f;
  const ThresholdProjectionShader shader(params, base);
  ShadingServices services;
  services.volume = volume.get();
  const HitFixture f = make_hit({5.35, 0.0, 0.0}, {-1, 0, 0}, {1, 0, 0});
  // The profile is linear between the samples around the crossing: the depth is exact.
  expect_rgb_near(shader.look(f.point(), services).color, shader.colormap().linear_rgb(6.2 + d0 - 5.35), 1e-4f,
                  "tinted");
  params.max_depth_mm = 2.0;  // shallower than the layer
  const ThresholdProjectionShader shallow(params, base);
  expect_rgb_near(shallow.shade(f.point(), services), base.shade(f.point(), services), 2e-6f, "no layer");
}

// --- wall thickness on a spherical shell ----------------------------------------------------
// Air inside R1 = 8 mm, a 40 HU wall to R2 = 11 mm, fat (−100 HU) beyond, with logistic
// edges of width w = 0.4 mm: f(r) = −1000 + 1040 s((r − R1)/w) − 140 s((r − R2)/w).
constexpr double kR1 = 8.0, kR2 = 11.0, kW = 0.4;
double logistic(double x) { return 1.0 / (1.0 + std::exp(-x)); }
double shell(double r) { return -1000.0 + 1040.0 * logistic((r - kR1) / kW) - 140.0 * logistic((r - kR2) / kW); }
// The radius in [lo, hi] where shell(r) = level (bisection; shell is monotone there).
double shell_crossing(double level, double lo, double hi) {
  const bool rising = shell(hi) > shell(lo);
  for (int i = 0; i < 200; ++i) {
    const double mid = 0.5 * (lo + hi);
    ((shell(mid) < level) == rising ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

TEST(WallThickness, ProbeOnAShellOfKnownThickness) {
  const double h = 0.3;
  const int n = 97;
  const glm::dvec3 origin(-0.5 * (n - 1) * h);
  const auto volume = sample_field(make_geometry(glm::ivec3(n), glm::dvec3(h), origin),
                                   [](const glm::dvec3& p) { return shell(glm::length(p)); });
  const WorldSampler sampler(*volume);
  const double r_surface = shell_crossing(-650.0, kR1 - 2.0, kR1 + 1.5);
  const double r_exit = shell_crossing(-30.0, kR2 - 1.5, kR2 + 2.0);
  const double want = r_exit - r_surface;  // about 3.28 mm
  for (const glm::dvec3& dir : {glm::dvec3(1, 0, 0), glm::dvec3(0.3, -0.5, 0.81), glm::dvec3(-0.6, 0.7, -0.2)}) {
    const glm::dvec3 u = glm::normalize(dir);
    const std::optional<double> t = wall_thickness_depth(sampler, r_surface * u, u, -30.0, 15.0, 0.05);
    ASSERT_TRUE(t.has_value());
    EXPECT_NEAR(*t, want, 0.06) << "direction " << u.x << " " << u.y << " " << u.z;
  }
  // The shader maps it: normal into the lumen (towards the centre).
  WallThicknessParams params;
  params.step_mm = 0.05;
  params.strength = 1.0f;
  const PhongShader base = test_base();
  const WallThicknessShader shader(params, base);
  ShadingServices services;
  services.volume = volume.get();
  const HitFixture f = make_hit(glm::dvec3(r_surface, 0, 0), {-1, 0, 0}, {1, 0.2, 0});
  const glm::vec3 got = shader.look(f.point(), services).color;
  const glm::vec3 lo = shader.colormap().linear_rgb(want - 0.06), hi = shader.colormap().linear_rgb(want + 0.06);
  for (int c = 0; c < 3; ++c) {
    EXPECT_GE(got[c], std::min(lo[c], hi[c]) - 1e-5f) << c;
    EXPECT_LE(got[c], std::max(lo[c], hi[c]) + 1e-5f) << c;
  }
  // No exit within the probe: the top of the map.
  EXPECT_FALSE(wall_thickness_depth(sampler, r_surface * glm::dvec3(1, 0, 0), {1, 0, 0}, -30.0, 2.0, 0.05));
}

// The same probe per vertex of the extracted inner surface: every vertex carries the
// shell's thickness (the mesh's vertices lie on the trilinear −650 HU surface, within a
// few hundredths of a millimetre of the analytic sphere at this spacing).
TEST(WallThickness, EveryVertexOfTheShellCarriesItsThickness) {
  const double h = 0.3;
  const int n = 97;
  const glm::dvec3 origin(-0.5 * (n - 1) * h);
  const auto volume = sample_field(make_geometry(glm::ivec3(n), glm::dvec3(h), origin),
                                   [](const glm::dvec3& p) { return shell(glm::length(p)); });
  const double want = shell_crossing(-30.0, kR2 - 1.5, kR2 + 2.0) - shell_crossing(-650.0, kR1 - 2.0, kR1 + 1.5);
  MarchingCubesOptions mc;
  mc.iso = -650.0f;
  SurfaceMesh mesh = to_surface_mesh(marching_cubes(*volume, mc));
  ASSERT_GT(mesh.n_vertices(), 1000u);
  WallThicknessParams params;
  params.step_mm = 0.05;
  EXPECT_EQ(compute_wall_thickness(*volume, mesh, params), 0u) << "every probe leaves the wall";
  const auto handle = find_vertex_property<float>(mesh, vertex_property::kWallThickness);
  ASSERT_TRUE(handle.has_value());
  double worst = 0.0;
  for (const auto vh : mesh.vertices()) worst = std::max(worst, std::abs(mesh.property(*handle, vh) - want));
  EXPECT_LT(worst, 0.1) << "thickness " << want << " mm";
  // No exit within max_depth: the vertex gets max_depth, as the shader's colour does.
  params.max_depth_mm = 2.0;
  EXPECT_EQ(compute_wall_thickness(*volume, mesh, params), mesh.n_vertices());
  for (const auto vh : mesh.vertices()) ASSERT_EQ(mesh.property(*handle, vh), 2.0f);
  params.step_mm = 0.0;
  EXPECT_THROW(compute_wall_thickness(*volume, mesh, params), InvalidInput);
}

// --- wall-parallel filters ------------------------------------------------------------------

TEST(WallParallelFilter, KernelsAreNormalisedAsTheThesisDefines) {
  const WallParallelKernel mean(WallFilter::kMean3, 0.7);
  const WallParallelKernel gauss(WallFilter::kGaussian5, 0.7, 2.0);
  EXPECT_EQ(mean.size(), 3);
  EXPECT_EQ(gauss.size(), 5);
  double sm = 0.0, sg = 0.0;
  for (int b = -2; b <= 2; ++b) {
    for (int a = -2; a <= 2; ++a) {
      sm += mean.weight(a, b);
      sg += gauss.weight(a, b);
      if (std::abs(a) <= 1 && std::abs(b) <= 1) {
        EXPECT_DOUBLE_EQ(mean.weight(a, b), 1.0 / 9.0);
      }
    }
  }
  EXPECT_NEAR(sm, 1.0, 1e-12);
  EXPECT_NEAR(sg, 1.0, 1e-12);
  // exp(−r²/(2σ²)) relative to the centre.
  EXPECT_NEAR(gauss.weight(2, 1) / gauss.weight(0, 0), std::exp(-5.0 / 8.0), 1e-12);
  EXPECT_NEAR(gauss.weight(-2, -2) / gauss.weight(0, 0), std::exp(-1.0), 1e-12);
  EXPECT_THROW(WallParallelKernel(WallFilter::kMean3, 0.0), InvalidInput);
  EXPECT_THROW(WallParallelKernel(WallFilter::kGaussian5, 1.0, -2.0), InvalidInput);
}

TEST(WallParallelFilter, NeverSamplesAlongTheNormal) {
  const WallParallelKernel gauss(WallFilter::kGaussian5, 0.7, 2.0);
  const glm::dvec3 p(1.0, -2.0, 3.0);
  for (const glm::dvec3& dir : {glm::dvec3(0, 0, 1), glm::dvec3(0, 0, -1), glm::dvec3(0.3, -0.5, 0.81),
                                glm::dvec3(1, 0, 0), glm::dvec3(-0.6, 0.7, -0.2)}) {
    const glm::dvec3 n = glm::normalize(dir);
    glm::dvec3 u, v;
    plane_basis(n, u, v);
    EXPECT_NEAR(glm::dot(u, n), 0.0, 1e-12);
    EXPECT_NEAR(glm::dot(v, n), 0.0, 1e-12);
    EXPECT_NEAR(glm::dot(u, v), 0.0, 1e-12);
    EXPECT_NEAR(glm::length(u), 1.0, 1e-12);
    EXPECT_NEAR(glm::length(v), 1.0, 1e-12);
    int taps = 0;
    double max_radius = 0.0;
    gauss.apply(
        [&](const glm::dvec3& q) {
          ++taps;
          EXPECT_NEAR(glm::dot(q - p, n), 0.0, 1e-12);
          max_radius = std::max(max_radius, glm::length(q - p));
          return 0.0f;
        },
        p, u, v);
    EXPECT_EQ(taps, 25);
    EXPECT_NEAR(max_radius, 2.0 * std::sqrt(2.0) * 0.7, 1e-12);
    // A field that varies only along the normal filters to its centre value.
    const double at_p = glm::dot(p, n);
    EXPECT_NEAR(gauss.apply([&](const glm::dvec3& q) { return glm::dot(q, n); }, p, u, v), at_p, 1e-12);
  }
}

TEST(WallParallelFilter, ConstantFieldIsTheConstant) {
  const auto volume = sample_field(make_geometry(glm::ivec3(20), glm::dvec3(0.7, 0.7, 1.0), glm::dvec3(-7.0)),
                                   [](const glm::dvec3&) { return 37.5; });
  const WorldSampler sampler(*volume);
  const auto sample = [&](const glm::dvec3& q) { return sampler.at(q); };
  for (WallFilter filter : {WallFilter::kNone, WallFilter::kMean3, WallFilter::kGaussian5}) {
    const WallParallelKernel k(filter, 0.7);
    glm::dvec3 u, v;
    plane_basis(glm::normalize(glm::dvec3(0.2, 0.4, -0.9)), u, v);
    EXPECT_NEAR(k.apply(sample, glm::dvec3(0.3, 1.1, -0.4), u, v), 37.5, 1e-5);
  }
  // The composite through a filter of a constant field is the unfiltered one.
  MarchParams m;
  m.step_mm = 0.3;
  m.max_depth_mm = 3.0;
  const TransferFunction tf({{0.0, 100.0, kC1, 0.3}});
  const WallParallelKernel k(WallFilter::kGaussian5, 0.7);
  const Composite a = composite_behind(sampler, tf, glm::dvec3(0.0), {0, 0, 1}, {0, 0, -1}, m, nullptr);
  const Composite b = composite_behind(sampler, tf, glm::dvec3(0.0), {0, 0, 1}, {0, 0, -1}, m, &k);
  expect_rgb_near(a.color, b.color, 1e-6f, "filtered");
  EXPECT_NEAR(a.opacity, b.opacity, 1e-6);
}

TEST(WallParallelFilter, CompositeOfAFieldAlongTheNormalIsUnfiltered) {
  // f = 60 HU/mm · (p · n): linear, so trilinear sampling is exact, and it varies only
  // along n: every filter tap in the plane orthogonal to n sees the centre value.
  const glm::dvec3 n = glm::normalize(glm::dvec3(0.3, -0.5, 0.81));
  const auto volume = sample_field(make_geometry(glm::ivec3(40), glm::dvec3(0.7, 0.7, 1.0), glm::dvec3(-14.0)),
                                   [n](const glm::dvec3& p) { return 60.0 * glm::dot(p, n); });
  const WorldSampler sampler(*volume);
  const TransferFunction tf({{-400.0, -100.0, kC1, 0.2}, {-100.0, 0.0, kC2, 0.4}, {0.0, 400.0, kC1, 0.7}});
  MarchParams m;
  m.step_mm = 0.2;
  m.max_depth_mm = 6.0;
  m.termination_opacity = 1.0;
  const glm::dvec3 origin = -3.0 * n;
  const glm::dvec3 direction = glm::normalize(n + glm::dvec3(0.2, 0.1, 0.0));  // oblique into the tissue
  for (WallFilter filter : {WallFilter::kMean3, WallFilter::kGaussian5}) {
    const WallParallelKernel k(filter, 0.7);
    const Composite a = composite_behind(sampler, tf, origin, direction, -n, m, nullptr);
    const Composite b = composite_behind(sampler, tf, origin, direction, -n, m, &k);
    EXPECT_GT(a.opacity, 0.5f);
    expect_rgb_near(b.color, a.color, 1e-6f, "filtered along the normal");
    EXPECT_NEAR(b.opacity, a.opacity, 1e-6);
  }
}

TEST(WallParallelFilter, SmoothsInPlaneNoise) {
  // A checkerboard of ±100 HU across x and y (1 voxel period), constant along z: a 3 × 3
  // mean in the x-y plane (normal along z) takes it to ±100/9.
  const auto volume = sample_field(make_geometry(glm::ivec3(12), glm::dvec3(1.0), glm::dvec3(-5.5)),
                                   [](const glm::dvec3& p) {
                                     const int i = static_cast<int>(std::lround(p.x + 5.5));
                                     const int j = static_cast<int>(std::lround(p.y + 5.5));
                                     return ((i + j) % 2 == 0) ? 100.0 : -100.0;
                                   });
  const WorldSampler sampler(*volume);
  const WallParallelKernel mean(WallFilter::kMean3, 1.0);
  glm::dvec3 u, v;
  plane_basis({0, 0, 1}, u, v);
  const glm::dvec3 p(0.5, 0.5, 0.0);  // a sample centre
  const double centre = sampler.at(p);
  EXPECT_NEAR(std::abs(centre), 100.0, 1e-4);
  EXPECT_NEAR(mean.apply([&](const glm::dvec3& q) { return sampler.at(q); }, p, u, v), centre / 9.0, 1e-3);
}

// --- magic lens -----------------------------------------------------------------------------

TEST(MagicLens, PixelsOutsideTheDiscAreThePlainRender) {
  // A wall at x = 10 (air below, 40 HU above) seen head-on by a 48 × 40 pinhole camera.
  const auto volume = sample_field(make_geometry({32, 32, 32}, glm::dvec3(1.0), glm::dvec3(0.0, -15.5, -15.5)),
                                   [](const glm::dvec3& p) { return p.x < 10.0 ? -1000.0 : 40.0; });
  const ImplicitTracer tracer(volume, -650.0f);
  PinholeCameraParams cp;
  cp.position = {2.0, 0.0, 0.0};
  cp.look_at = {10.0, 0.0, 0.0};
  cp.up = {0.0, 0.0, 1.0};
  cp.fov_degrees = 90.0;
  cp.width = 48;
  cp.height = 40;
  const PinholeCamera camera(cp);
  ShadingServices services;
  services.tracer = &tracer;
  services.volume = volume.get();
  const PhongShader base = test_base();
  MagicLensParams lens;
  lens.center_px = {20.0, 18.0};
  lens.radius_px = 9.0;
  TransparencyParams tp;
  tp.behind_color = {0.0f, 0.0f, 1.0f};
  const TransferFunction tf({{0.0, 100.0, {0.0f, 1.0f, 0.0f}, 0.3}});
  const MagicLensShader shader(lens, std::make_unique<TransparencyShader>(tp, tf, base),
                               std::make_unique<PhongShader>(base));
  Film plain(cp.width, cp.height), lensed(cp.width, cp.height);
  render_frame(camera, tracer, base, services, plain, RenderSettings{});
  render_frame(camera, tracer, shader, services, lensed, RenderSettings{});
  int inside = 0, changed = 0;
  for (int y = 0; y < cp.height; ++y) {
    for (int x = 0; x < cp.width; ++x) {
      const glm::vec3 a = plain.color()[plain.pixel_index(x, y)], b = lensed.color()[lensed.pixel_index(x, y)];
      const double dx = x + 0.5 - lens.center_px.x, dy = y + 0.5 - lens.center_px.y;
      if (dx * dx + dy * dy < lens.radius_px * lens.radius_px) {
        ++inside;
        if (a != b) ++changed;
      } else {
        ASSERT_EQ(a, b) << "pixel " << x << ", " << y;
      }
    }
  }
  EXPECT_GT(inside, 200);
  EXPECT_EQ(changed, inside);
}

TEST(MagicLens, WorldSphereSelectsHits) {
  const PhongShader base = test_base();
  MagicLensParams lens;
  lens.shape = MagicLensParams::Shape::kSphere;
  lens.center = {0.0, 0.0, 0.0};
  lens.radius_mm = 5.0;
  const MagicLensShader shader(lens, std::make_unique<PhongShader>(base), std::make_unique<PhongShader>(base));
  EXPECT_TRUE(shader.in_lens(make_hit({4.9, 0, 0}, {-1, 0, 0}, {1, 0, 0}).point()));
  EXPECT_FALSE(shader.in_lens(make_hit({0, 5.1, 0}, {-1, 0, 0}, {1, 0, 0}).point()));
  lens.radius_mm = 0.0;
  EXPECT_THROW(MagicLensShader(lens, std::make_unique<PhongShader>(base), std::make_unique<PhongShader>(base)),
               InvalidInput);
}

// --- candidate visualization ----------------------------------------------------------------

std::vector<Candidate> two_candidates() {
  Candidate a;
  a.center = {0.0, 0.0, 0.0};
  a.score = 1.0;
  Candidate b;
  b.center = {30.0, 0.0, 0.0};
  b.score = 0.5;
  return {a, b};
}

TEST(CandidateShader, TintIsZeroBeyondTheRadiusAndScaledByTheScore) {
  const PhongShader base = test_base();
  CandidateVisualParams p;
  p.style = CandidateStyle::kMeta;
  p.radius_mm = 5.0;
  p.edge_mm = 1.5;
  const CandidateShader shader(p, two_candidates(), std::make_unique<WallColorShader>(base), base);
  EXPECT_DOUBLE_EQ(shader.weight({0, 0, 0}), 1.0);
  EXPECT_DOUBLE_EQ(shader.weight({3.5, 0, 0}), 1.0);     // inside radius − edge
  EXPECT_DOUBLE_EQ(shader.weight({30, 3.0, 0}), 0.5);    // the second candidate's score
  EXPECT_GT(shader.weight({0, 4.5, 0}), 0.0);
  EXPECT_LT(shader.weight({0, 4.5, 0}), 1.0);
  const ShadingServices services;
  for (const glm::dvec3& q : {glm::dvec3(5.0, 0, 0), glm::dvec3(0, 0, -5.01), glm::dvec3(15, 0, 0),
                              glm::dvec3(30, 0, 5.2), glm::dvec3(100, 0, 0)}) {
    EXPECT_EQ(shader.weight(q), 0.0) << q.x << " " << q.y << " " << q.z;
    const HitFixture f = make_hit(q, {-1, 0, 0}, {1, 0, 0});
    EXPECT_EQ(shader.look(f.point(), services).color, base.params().wall_color);
    expect_rgb_near(shader.shade(f.point(), services), base.shade(f.point(), services), 2e-6f, "beyond the radius");
  }
  // At a full-weight point the meta style is the meta colour.
  expect_rgb_near(shader.look(make_hit({1, 0, 0}, {-1, 0, 0}, {1, 0, 0}).point(), services).color, p.meta_color,
                  1e-6f, "meta");
}

TEST(CandidateShader, VeinsAndLightingStyles) {
  const PhongShader base = test_base();
  const ShadingServices services;
  CandidateVisualParams p;
  p.style = CandidateStyle::kVeins;
  const CandidateShader veins(p, two_candidates(), std::make_unique<WallColorShader>(base), base);
  // Within the full-weight core the colour lies between the polyp and the vein colour,
  // and varies with the noise.
  double lo = 1.0, hi = 0.0;
  for (int i = 0; i < 50; ++i) {
    const glm::vec3 c = veins.look(make_hit({0.07 * i - 1.7, 0.05 * i - 1.2, 0.5}, {-1, 0, 0}, {1, 0, 0}).point(),
                                   services).color;
    for (int k = 0; k < 3; ++k) {
      EXPECT_GE(c[k], std::min(p.polyp_color[k], p.vein_color[k]) - 1e-6f);
      EXPECT_LE(c[k], std::max(p.polyp_color[k], p.vein_color[k]) + 1e-6f);
    }
    lo = std::min(lo, static_cast<double>(c.r));
    hi = std::max(hi, static_cast<double>(c.r));
  }
  EXPECT_GT(hi - lo, 0.05);
  p.style = CandidateStyle::kLighting;
  const CandidateShader light(p, two_candidates(), std::make_unique<WallColorShader>(base), base);
  const WallLook l = light.look(make_hit({0, 0, 0}, {-1, 0, 0}, {1, 0, 0}).point(), services);
  EXPECT_EQ(l.color, base.params().wall_color);
  EXPECT_FLOAT_EQ(l.light_gain, 1.0f + p.lighting_gain);
  EXPECT_FLOAT_EQ(light.look(make_hit({30, 0, 0}, {-1, 0, 0}, {1, 0, 0}).point(), services).light_gain,
                  1.0f + 0.5f * p.lighting_gain);
  p.edge_mm = 6.0;  // wider than the radius
  EXPECT_THROW(CandidateShader(p, two_candidates(), std::make_unique<WallColorShader>(base), base), InvalidInput);
}

TEST(CandidateShader, DefaultVeinsAreTheThesisOneMinusAbsP) {
  // §6.1.1: the vein intensity is c = 1 − |p| itself (exponent 1), so at a full-weight
  // point the colour is mix(polyp, vein, 1 − |p|) exactly, with p the fractal noise there.
  const PhongShader base = test_base();
  const ShadingServices services;
  const CandidateVisualParams p;
  EXPECT_EQ(p.vein_sharpness, 1.0);
  const CandidateShader veins(p, two_candidates(), std::make_unique<WallColorShader>(base), base);
  const PerlinNoise noise(p.seed);
  int mid_veins = 0;
  for (int i = 0; i < 40; ++i) {
    const glm::dvec3 q(0.06 * i - 1.2, 0.04 * i - 0.8, 0.3);
    const double c = 1.0 - std::abs(noise.fractal(q, p.octaves, p.frequency));
    const glm::vec3 expected = glm::mix(p.polyp_color, p.vein_color, static_cast<float>(c));
    expect_rgb_near(veins.look(make_hit(q, {-1, 0, 0}, {1, 0, 0}).point(), services).color, expected, 1e-5f, "veins");
    mid_veins += c - c * c * c > 0.1;  // where the old default c³ differs by more than 0.1
  }
  EXPECT_GT(mid_veins, 5);
}

TEST(CandidateShader, MinScoreDropsWeakCandidates) {
  const PhongShader base = test_base();
  CandidateVisualParams p;
  p.min_score = 0.6;
  const CandidateShader shader(p, two_candidates(), std::make_unique<WallColorShader>(base), base);
  EXPECT_EQ(shader.candidate_count(), 1u);
  EXPECT_EQ(shader.weight({30, 0, 0}), 0.0);
}

// --- scene sections --------------------------------------------------------------------------

constexpr const char* kVolume = "[volume.phantom]\nsize = \"small\"\n[camera]\nposition = [0, 0, 0]\n"
                                "look_at = [1, 0, 0]\nup = [0, 0, 1]\nwidth = 64\nheight = 48\n";

Scene parse(const std::string& body, const std::vector<std::string>& sets = {}) {
  return parse_scene(std::string(kVolume) + body, "test.toml", "/scenes", sets);
}

TEST(BehindWallScene, ParsesSectionsAndBuildsTheShaders) {
  const Scene s = parse(
      "[shading]\nmodel = \"transparency_color\"\n"
      "[transparency]\nstep_vox = 0.5\nfalloff_vox = 5.0\nfilter = \"gaussian5\"\n"
      "transfer = [ { hu = [-30.0, 50.0], color = [0.8, 0.5, 0.5], opacity = 0.1 },\n"
      "             { hu = [50.0, 150.0], color = [0.9, 0.1, 0.1], opacity = 0.6 } ]\n"
      "[magic_lens]\nradius_px = 20.0\n");
  const TransparencySpec& t = s.behind_wall.transparency;
  EXPECT_EQ(t.params.mode, TransparencyMode::kColorMapping);
  EXPECT_DOUBLE_EQ(t.params.march.step_vox, 0.5);
  EXPECT_DOUBLE_EQ(t.params.march.falloff_vox, 5.0);
  EXPECT_EQ(t.params.march.filter, WallFilter::kGaussian5);
  ASSERT_EQ(t.transfer.size(), 2u);
  EXPECT_DOUBLE_EQ(t.transfer[1].hu_lo, 50.0);
  EXPECT_DOUBLE_EQ(t.transfer[1].opacity, 0.6);
  EXPECT_TRUE(s.behind_wall.magic_lens.enabled);
  EXPECT_FALSE(s.behind_wall.magic_lens.center_px_given);
  const std::unique_ptr<Shader> shader = make_behind_wall_shader(s, test_base(), 64, 48);
  ASSERT_NE(shader, nullptr);
  const auto* lens = dynamic_cast<const MagicLensShader*>(shader.get());
  ASSERT_NE(lens, nullptr);
  // The default disc is centred on the image.
  const PhongShader base = test_base();
  const HitFixture f = make_hit({0, 0, 0}, {-1, 0, 0}, {1, 0, 0});
  EXPECT_TRUE(lens->in_lens(f.point(32, 24)));
  EXPECT_FALSE(lens->in_lens(f.point(0, 0)));
  EXPECT_EQ(make_behind_wall_shader(parse(""), test_base(), 64, 48), nullptr);  // viewforum: not ours
}

TEST(BehindWallScene, StepIsSweepableWithSet) {
  const Scene s = parse("[shading]\nmodel = \"transparency\"\n", {"transparency.step=0.125"});
  EXPECT_DOUBLE_EQ(s.behind_wall.transparency.params.march.step_mm, 0.125);
  const Scene t = parse("[shading]\nmodel = \"threshold_projection\"\n",
                        {"threshold_projection.threshold=60", "wall_thickness.step=0.2"});
  EXPECT_DOUBLE_EQ(t.behind_wall.threshold_projection.threshold_hu, 60.0);
  EXPECT_DOUBLE_EQ(t.behind_wall.wall_thickness.step_mm, 0.2);
  EXPECT_TRUE(behind_wall_legend(t).has_value());
  EXPECT_FALSE(behind_wall_legend(s).has_value());
}

void expect_scene_error(const std::string& body, const std::string& fragment) {
  try {
    (void)parse(body);
    ADD_FAILURE() << "no error for:\n" << body;
  } catch (const SceneError& e) {
    EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("test.toml:"), std::string::npos) << e.what();
  }
}

TEST(BehindWallScene, ErrorsNameTheKey) {
  expect_scene_error("[transparency]\nstep = 0.0\n", "transparency.step");
  expect_scene_error("[transparency]\nstep = 0.1\nstep_vox = 0.5\n", "transparency.step_vox");
  expect_scene_error("[transparency]\nfilter = \"median\"\n", "transparency.filter");
  expect_scene_error("[transparency]\ntransfer = [ { hu = [10.0, 0.0], color = [1, 1, 1], opacity = 0.5 } ]\n",
                     "transparency.transfer[0].hu");
  expect_scene_error("[transparency]\ntransfer = [ { hu = [0.0, 10.0], color = [1, 1, 1], opacity = 0.5 },\n"
                     "  { hu = [5.0, 20.0], color = [1, 1, 1], opacity = 0.5 } ]\n",
                     "transparency.transfer[1].hu");
  expect_scene_error("[transparency]\ntransfer = [ { hu = [0.0, 10.0], color = [1, 1, 1] } ]\n",
                     "transparency.transfer[0].opacity");
  expect_scene_error("[transparency]\ntransfer = [ { hu = [0.0, 10.0], color = [1, 1, 1], opacity = 0.5, x = 1 } ]\n",
                     "transparency.transfer[0].x");
  expect_scene_error("[wall_thickness]\nthickness = 3.0\n", "wall_thickness.thickness");
  expect_scene_error("[magic_lens]\nradius_px = 10.0\n", "magic_lens");  // needs a behind-the-wall model
  expect_scene_error("[shading]\nmodel = \"transparency\"\n[magic_lens]\nshape = \"sphere\"\n", "magic_lens.center");
  expect_scene_error("[shading]\nmodel = \"transparency\"\n[candidates]\npath = \"c.json\"\n", "candidates.path");
  expect_scene_error("[candidates]\nstyle = \"meta\"\n", "candidates.path");
  expect_scene_error("[candidates]\npath = \"c.json\"\nstyle = \"glow\"\n", "candidates.style");
}

TEST(BehindWallScene, CandidatePathIsRelativeToTheScene) {
  const Scene s = parse("[candidates]\npath = \"cands.json\"\nstyle = \"lighting\"\nradius = 4.0\n");
  EXPECT_EQ(s.behind_wall.candidates.path, std::filesystem::path("/scenes/cands.json"));
  EXPECT_EQ(s.behind_wall.candidates.params.style, CandidateStyle::kLighting);
  EXPECT_DOUBLE_EQ(s.behind_wall.candidates.params.radius_mm, 4.0);
  EXPECT_THROW((void)make_behind_wall_shader(s, test_base(), 64, 48), Error);  // the file does not exist
}

// --- end to end on a small phantom: both paths, every camera ----------------------------

Scene small_phantom(const std::vector<std::string>& sets) {
  return parse_scene(R"(
[volume.phantom]
size = "small"
seed = 2
[camera]
position = [0.0, 0.0, -20.0]
look_at = [0.0, 0.0, 20.0]
width = 40
height = 40
face_size = 12
[transparency]
falloff_vox = 5.0
)",
                     "small-phantom.toml", ".", sets);
}

TEST(BehindWallPipeline, EveryModelRendersOnBothPathsAndEveryCamera) {
  StageCache cache;
  Timings timings;
  Film plain = Pipeline(small_phantom({}), cache, timings).render(RenderPath::kMesh);
  for (const char* model : {"threshold_projection", "transparency", "transparency_color", "wall_thickness"}) {
    for (const char* camera : {"pinhole", "unfolded_cube"}) {
      const std::vector<std::string> sets = {concat("shading.model=\"", model, "\""),
                                             concat("camera.type=\"", camera, "\"")};
      Pipeline pipeline(small_phantom(sets), cache, timings);
      const Film mesh = pipeline.render(RenderPath::kMesh);
      const Film implicit = pipeline.render(RenderPath::kImplicit);
      for (const glm::vec3& c : mesh.color()) {
        for (int k = 0; k < 3; ++k) ASSERT_TRUE(c[k] >= 0.0f && c[k] <= 1.0f) << model << " " << camera;
      }
      // The paths differ only where their surfaces do (sub-voxel), so the probes agree
      // (measured: RMSE 0.007-0.037, the noisy threshold projection highest).
      const ImageErrorMetrics e = compare_images(mesh, implicit);
      EXPECT_LT(e.rmse, 0.06) << model << " " << camera;
      if (std::string(camera) == "pinhole") {
        // ... and the model changes the picture (measured: RMSE 0.013-0.48).
        EXPECT_GT(compare_images(mesh, plain).rmse, 0.005) << model;
      }
    }
  }
}

// --- the command line: legend beside the image, bad input leaves nothing --------------------

TEST(BehindWallCli, RenderWritesTheLegendAndRejectsBadSections) {
  TempDir dir;
  const std::string scene = R"([volume.phantom]
size = "small"
seed = 2
[camera]
position = [0.0, 0.0, -20.0]
look_at = [0.0, 0.0, 20.0]
width = 24
height = 24
[shading]
model = "wall_thickness"
[output]
image = "out/wt.png"
)";
  std::ofstream(dir.path() / "wt.toml") << scene;
  const CliResult ok = run_colonray("render wt.toml --path implicit", dir.path());
  ASSERT_EQ(ok.exit_code, 0) << ok.output;
  EXPECT_TRUE(std::filesystem::exists(dir.path() / "out/wt.png")) << ok.output;
  EXPECT_TRUE(std::filesystem::exists(dir.path() / "out/wt.legend.png")) << ok.output;
  EXPECT_NE(ok.output.find("legend out/wt.legend.png: wall thickness (mm), ticks 0 mm 2 mm"), std::string::npos) << ok.output;

  std::ofstream(dir.path() / "bad.toml") << scene << "[transparency]\nfilter = \"median\"\n";
  const CliResult bad = run_colonray("render bad.toml -o out/bad.png", dir.path());
  EXPECT_NE(bad.exit_code, 0);
  EXPECT_NE(bad.output.find("bad.toml:14:10"), std::string::npos) << bad.output;
  EXPECT_NE(bad.output.find("transparency.filter"), std::string::npos) << bad.output;
  EXPECT_FALSE(std::filesystem::exists(dir.path() / "out/bad.png"));
}

}  // namespace
}  // namespace colonray
