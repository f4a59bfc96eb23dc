// Lighting models (rim, three-point, tube light), hard shadows and their determinism,
// on both ray paths where a tracer is involved.
#include <algorithm>
#include <array>
#include <cmath>
#include <memory>
#include <vector>

#include <gtest/gtest.h>
#include <tbb/task_arena.h>

#include "render/camera.h"
#include "render/integrator.h"
#include "render/lights.h"
#include "render/phong_shader.h"
#include "render/polyline_nearest.h"
#include "src/core/errors.h"
#include "src/core/random.h"
#include "tests/lighting_fixtures.h"

namespace colonray {
namespace {

using testing::BothPaths;

const char* path_name(int i) { return i == 0 ? "mesh" : "implicit"; }

// ---- rim light ----------------------------------------------------------------------

TEST(RimLight, VariantsMatchTheirFormulasOnASphere) {
  const glm::dvec3 centre(0.0, 0.0, 0.0);
  const double radius = 8.0;
  const BothPaths sphere = testing::make_both_paths(glm::dvec3(-11.0), glm::dvec3(11.0), 0.5,
                                                    [&](const glm::dvec3& p) { return radius - glm::length(p - centre); });
  PinholeCameraParams cp;
  cp.position = glm::dvec3(3.0, -4.0, 30.0);
  cp.look_at = centre;
  cp.up = glm::dvec3(0.0, 1.0, 0.0);
  cp.fov_degrees = 50.0;
  cp.width = cp.height = 24;
  const PinholeCamera camera(cp);
  const glm::vec3 wall(0.8f, 0.6f, 0.4f);
  for (RimVariant variant :
       {RimVariant::kR, RimVariant::kRPrime, RimVariant::kRDoublePrime, RimVariant::kRDoublePrimePrinted}) {
    for (double exponent : {1.0, 2.5}) {
      PhongParams p;
      p.wall_color = wall;
      p.ambient_light = glm::vec3(0.0f);
      p.kd = glm::vec3(0.0f);
      p.rim = RimParams{true, variant, 0.3f, exponent};
      const PhongShader shader(p, {});
      for (int path = 0; path < 2; ++path) {
        int hits = 0;
        for (int y = 0; y < cp.height; ++y) {
          for (int x = 0; x < cp.width; ++x) {
            Ray ray;
            ASSERT_TRUE(camera.generate_ray(x + 0.5, y + 0.5, ray));
            SurfaceHit hit;
            sphere.path(path).intersect(std::span<const Ray>(&ray, 1), std::span<SurfaceHit>(&hit, 1));
            if (!hit.hit) continue;
            ++hits;
            const ShadingPoint point{ray, hit, camera.view_plane_normal(ray), x, y};
            const glm::vec3 c = shader.shade(point, ShadingServices{});
            // The formulas of §5.1.5 with I = -ray, N the shading normal, V = -forward.
            const glm::dvec3 i = -ray.direction, n = hit.normal, v = -camera.forward();
            double r = 0.0;
            if (variant == RimVariant::kR) r = 1.0 - std::abs(glm::dot(i, n));
            if (variant == RimVariant::kRPrime) r = 1.0 - std::abs(glm::dot(v, n));
            if (variant == RimVariant::kRDoublePrime) {
              r = std::clamp(std::abs(glm::dot(i, v)) - std::abs(glm::dot(i, n)), 0.0, 1.0);
            }
            if (variant == RimVariant::kRDoublePrimePrinted) {
              r = 1.0 - std::abs(glm::dot(i, n)) + 1.0 - std::abs(glm::dot(i, v));
            }
            for (int ch = 0; ch < 3; ++ch) {
              const double expected = std::min(1.0, 0.3 * std::pow(r, exponent) * wall[ch]);
              ASSERT_NEAR(c[ch], expected, 1e-6) << path_name(path) << " pixel " << x << "," << y << " r=" << r;
            }
          }
        }
        EXPECT_GT(hits, 100) << path_name(path);
      }
    }
  }
}

// The rim of each variant against the angle α between the pixel's ray and the view plane
// normal (thesis §5.1.5, figures 5.12/5.13), on the two fixtures of docs/lighting.md:
//  - a capped cylinder seen from outside along its axis: the visible cap is a disc facing
//    the camera (N = V, |I·N| = |I·V| = cos α): r = 1 − cos α brightens towards the
//    border, the printed r″ = 2(1 − cos α) doubles that, r″ = 0 removes it;
//  - a tube seen from inside along its axis (N ⊥ V, |I·N| = sin α): r = 1 − sin α, the
//    printed r″ = 2 − sin α − cos α, r″ = max(cos α − sin α, 0).
// The aim of r″ is a rim that does not brighten towards the border more than r does:
// r″ − r = −(1 − cos α) ≤ 0 on both (the printed form adds +(1 − cos α)).
struct RimSample {
  double alpha = 0.0;  // radians
  double rim = 0.0;    // the shader's rim term, strength 1
};

std::vector<RimSample> rim_along_axis(const SurfaceTracer& tracer, const PinholeCamera& camera, RimVariant variant) {
  PhongParams p;
  p.wall_color = glm::vec3(0.5f);  // rim · 0.5 stays below the colour clamp (printed r″ reaches 2)
  p.ambient_light = glm::vec3(0.0f);
  p.kd = glm::vec3(0.0f);
  p.rim = RimParams{true, variant, 1.0f, 1.0};
  const PhongShader shader(p, {});
  std::vector<RimSample> out;
  const int w = camera.width(), h = camera.height();
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      Ray ray;
      if (!camera.generate_ray(x + 0.5, y + 0.5, ray)) continue;
      SurfaceHit hit;
      tracer.intersect(std::span<const Ray>(&ray, 1), std::span<SurfaceHit>(&hit, 1));
      if (!hit.hit) continue;
      const ShadingPoint point{ray, hit, camera.view_plane_normal(ray), x, y};
      const double alpha = std::acos(std::clamp(glm::dot(ray.direction, camera.forward()), -1.0, 1.0));
      out.push_back({alpha, shader.shade(point, ShadingServices{}).g / 0.5});
    }
  }
  return out;
}

PinholeCamera axis_camera(const glm::dvec3& position, const glm::dvec3& look_at) {
  PinholeCameraParams cp;
  cp.position = position;
  cp.look_at = look_at;
  cp.up = glm::dvec3(0.0, 1.0, 0.0);
  cp.fov_degrees = 60.0;
  cp.width = cp.height = 32;
  return PinholeCamera(cp);
}

TEST(RimLight, DoublePrimeRemovesTheBorderBiasOnADiscFacingTheCamera) {
  // Solid cylinder of radius 12 mm along z, capped at z = 0 (tissue below), seen from
  // z = 16 along −z: the cap fills the view (its rim at α = 36.9°, the 60° fov's corner
  // at 39.2° just misses the disc).
  const double radius = 12.0;
  const BothPaths cylinder = testing::make_both_paths(
      glm::dvec3(-14.0, -14.0, -6.0), glm::dvec3(14.0, 14.0, 3.0), 0.5,
      [&](const glm::dvec3& p) { return std::min(radius - std::hypot(p.x, p.y), -p.z); });
  const PinholeCamera camera = axis_camera(glm::dvec3(0.0, 0.0, 16.0), glm::dvec3(0.0));
  for (int path = 0; path < 2; ++path) {
    const auto r = rim_along_axis(cylinder.path(path), camera, RimVariant::kR);
    const auto r2 = rim_along_axis(cylinder.path(path), camera, RimVariant::kRDoublePrime);
    const auto printed = rim_along_axis(cylinder.path(path), camera, RimVariant::kRDoublePrimePrinted);
    ASSERT_EQ(r.size(), r2.size());
    ASSERT_GT(r.size(), 600u) << path_name(path);
    double max_alpha = 0.0, r_at_max = 0.0, r2_max = 0.0;
    for (std::size_t i = 0; i < r.size(); ++i) {
      const double a = r[i].alpha;
      if (std::tan(a) * 16.0 > radius - 1.0) continue;  // off the cap's rounded edge
      ASSERT_NEAR(r[i].rim, 1.0 - std::cos(a), 2e-3) << path_name(path) << " alpha " << a;
      ASSERT_NEAR(printed[i].rim, 2.0 * (1.0 - std::cos(a)), 4e-3) << path_name(path) << " alpha " << a;
      ASSERT_NEAR(r2[i].rim, 0.0, 2e-3) << path_name(path) << " alpha " << a;
      r2_max = std::max(r2_max, r2[i].rim);
      if (a > max_alpha) {
        max_alpha = a;
        r_at_max = r[i].rim;
      }
    }
    // r brightens towards the border by 1 − cos α (0.12 at the disc's usable edge); r″ not at all.
    EXPECT_GT(r_at_max, 0.1) << path_name(path);
    EXPECT_LT(r2_max, 2e-3) << path_name(path);
  }
}

TEST(RimLight, DoublePrimeAddsNoBorderBrighteningInATubeSeenAlongItsAxis) {
  // Air tube of radius 8 mm along z (tissue outside), camera on the axis looking along +z.
  const double radius = 8.0;
  const BothPaths tube = testing::make_both_paths(glm::dvec3(-11.0, -11.0, -3.0), glm::dvec3(11.0, 11.0, 70.0), 0.5,
                                                  [&](const glm::dvec3& p) { return std::hypot(p.x, p.y) - radius; });
  const PinholeCamera camera = axis_camera(glm::dvec3(0.0, 0.0, 2.0), glm::dvec3(0.0, 0.0, 50.0));
  for (int path = 0; path < 2; ++path) {
    const auto r = rim_along_axis(tube.path(path), camera, RimVariant::kR);
    const auto r1 = rim_along_axis(tube.path(path), camera, RimVariant::kRPrime);
    const auto r2 = rim_along_axis(tube.path(path), camera, RimVariant::kRDoublePrime);
    const auto printed = rim_along_axis(tube.path(path), camera, RimVariant::kRDoublePrimePrinted);
    ASSERT_EQ(r.size(), printed.size());
    ASSERT_GT(r.size(), 600u) << path_name(path);
    for (std::size_t i = 0; i < r.size(); ++i) {
      const double a = r[i].alpha, s = std::sin(a), c = std::cos(a);
      ASSERT_NEAR(r[i].rim, 1.0 - s, 5e-3) << path_name(path) << " alpha " << a;
      ASSERT_NEAR(r1[i].rim, 1.0, 5e-3) << path_name(path) << " alpha " << a;
      ASSERT_NEAR(r2[i].rim, std::max(c - s, 0.0), 5e-3) << path_name(path) << " alpha " << a;
      ASSERT_NEAR(printed[i].rim, 2.0 - s - c, 5e-3) << path_name(path) << " alpha " << a;
      // The aim: no more brightening towards the border than r; the printed form adds 1 − cos α.
      ASSERT_LE(r2[i].rim, r[i].rim + 5e-3) << path_name(path) << " alpha " << a;
      if (a > 0.3) {
        ASSERT_GT(printed[i].rim - r[i].rim, 0.04) << path_name(path) << " alpha " << a;
      }
    }
  }
}

// ---- three-point lighting -----------------------------------------------------------

TEST(ThreePointLighting, KeyAndFillCarryTheSingleLightAndTheBackLightIsSeparate) {
  ThreePointParams p;
  p.camera_position = glm::dvec3(10.0, -5.0, 3.0);
  p.forward = glm::normalize(glm::dvec3(1.0, 1.0, 0.0));
  p.up = glm::dvec3(0.0, 0.0, 1.0);
  p.light_distance_mm = 4.0;
  p.intensity = glm::vec3(1.0f, 0.95f, 0.8f) * 1.1f;
  p.key_share = 2.0;  // the key and fill shares are normalised
  p.fill_share = 1.0;
  p.back_intensity = 0.3;
  const auto lights = make_three_point_lights(p);
  ASSERT_EQ(lights.size(), 3u);
  // A point in front of the camera; the key and fill sample intensities (no falloff) sum
  // to the single light (§5.1.4: "the total intensity of the two lights equals the light
  // emitted by the single light"), the back light adds back_intensity on top.
  Ray ray;
  ray.origin = p.camera_position;
  ray.direction = p.forward;
  SurfaceHit hit;
  hit.hit = true;
  hit.position = p.camera_position + 20.0 * p.forward;
  hit.normal = -p.forward;
  const ShadingPoint point{ray, hit, p.forward, 0, 0};
  std::vector<LightSample> s;
  for (const auto& l : lights) s.push_back(l->sample(point));
  for (int c = 0; c < 3; ++c) {
    EXPECT_NEAR(s[0].intensity[c] + s[1].intensity[c], p.intensity[c], 1e-6);
    EXPECT_NEAR(s[0].intensity[c], 2.0 / 3.0 * p.intensity[c], 1e-6);
    EXPECT_NEAR(s[2].intensity[c], 0.3 * p.intensity[c], 1e-6);
  }
  // Key and fill at the light distance from the camera, on opposite sides of it.
  const glm::dvec3 key = hit.position + s[0].direction * s[0].distance;
  const glm::dvec3 fill = hit.position + s[1].direction * s[1].distance;
  EXPECT_NEAR(glm::length(key - p.camera_position), 4.0, 1e-9);
  EXPECT_NEAR(glm::length(fill - p.camera_position), 4.0, 1e-9);
  EXPECT_NEAR(glm::length((key + fill) / 2.0 - p.camera_position), 0.0, 1e-9);
  const glm::dvec3 right = glm::normalize(glm::cross(p.forward, p.up));
  EXPECT_LT(glm::dot(key - p.camera_position, right), 0.0) << "key on the left";
  EXPECT_GT(glm::dot(key - p.camera_position, p.up), 0.0) << "key above";
  // The directional back light shines from ahead towards the camera.
  EXPECT_NEAR(glm::dot(s[2].direction, p.forward), 1.0, 1e-12);
  EXPECT_TRUE(std::isinf(s[2].distance));

  // The point back light: on the view axis back_distance ahead, same intensity.
  p.back_light = BackLight::kPoint;
  p.back_distance_mm = 30.0;
  const auto with_point = make_three_point_lights(p);
  const LightSample b = with_point[2]->sample(point);
  const glm::dvec3 back = hit.position + b.direction * b.distance;
  EXPECT_NEAR(glm::length(back - (p.camera_position + 30.0 * p.forward)), 0.0, 1e-9);
  EXPECT_NEAR(b.distance, 10.0, 1e-9);
  for (int c = 0; c < 3; ++c) EXPECT_NEAR(b.intensity[c], 0.3 * p.intensity[c], 1e-6);

  p.back_distance_mm = 0.0;
  EXPECT_THROW(make_three_point_lights(p), InvalidInput);
  p.back_distance_mm = 30.0;
  p.back_intensity = -1.0;
  EXPECT_THROW(make_three_point_lights(p), InvalidInput);
  p.back_intensity = 0.2;
  p.light_distance_mm = 0.0;
  EXPECT_THROW(make_three_point_lights(p), InvalidInput);
}

// ---- tube light and the nearest-point index ------------------------------------------

std::vector<glm::dvec3> helix(int n) {
  std::vector<glm::dvec3> points;
  for (int i = 0; i < n; ++i) {
    const double t = 0.05 * i;
    points.emplace_back(30.0 * std::cos(t), 30.0 * std::sin(t), 4.0 * t + 0.3 * std::sin(7.0 * t));
  }
  return points;
}

glm::dvec3 brute_force_nearest(const std::vector<glm::dvec3>& pts, const glm::dvec3& q) {
  double best = 1e300;
  glm::dvec3 result(0.0);
  for (std::size_t i = 0; i + 1 < pts.size(); ++i) {
    const glm::dvec3 ab = pts[i + 1] - pts[i];
    const double t = std::clamp(glm::dot(q - pts[i], ab) / glm::dot(ab, ab), 0.0, 1.0);
    const glm::dvec3 p = pts[i] + t * ab;
    if (glm::length(q - p) < best) best = glm::length(q - p), result = p;
  }
  return result;
}

TEST(TubeLight, DirectionIsTowardsTheNearestCenterlinePoint) {
  const std::vector<glm::dvec3> pts = helix(400);
  auto index = std::make_shared<const PolylineNearest>(pts);
  const TubeLight light(index, glm::vec3(1.0f));
  Rng rng(42);
  for (int k = 0; k < 2000; ++k) {
    const glm::dvec3 q(rng.uniform(-50, 50), rng.uniform(-50, 50), rng.uniform(-10, 90));
    const glm::dvec3 expected = brute_force_nearest(pts, q);
    const PolylinePoint near = index->nearest(q);
    ASSERT_NEAR(glm::length(near.position - expected), 0.0, 1e-9) << "query " << q.x << "," << q.y << "," << q.z;
    Ray ray;
    SurfaceHit hit;
    hit.hit = true;
    hit.position = q;
    const ShadingPoint point{ray, hit, glm::dvec3(0, 0, 1), 0, 0};
    const LightSample s = light.sample(point);
    EXPECT_NEAR(glm::length(s.direction - glm::normalize(expected - q)), 0.0, 1e-9);
    EXPECT_NEAR(s.distance, glm::length(expected - q), 1e-9);
    // The arc length of the nearest point locates it on the polyline.
    EXPECT_NEAR(glm::length(index->position_at(near.arc_length_mm) - near.position), 0.0, 1e-9);
  }
  EXPECT_THROW(TubeLight(nullptr, glm::vec3(1.0f)), InvalidInput);
  EXPECT_THROW(PolylineNearest(std::vector<glm::dvec3>{}), InvalidInput);
}

// ---- hard shadows --------------------------------------------------------------------

// A floor point (x, y, 0) seen from above and to the side.
struct FloorPoint {
  Ray ray;
  SurfaceHit hit;
  ShadingPoint point() const { return ShadingPoint{ray, hit, ray.direction, 0, 0}; }
};
FloorPoint floor_point(double x, double y) {
  FloorPoint f;
  f.hit.hit = true;
  f.hit.position = glm::dvec3(x, y, 0.0);
  f.hit.normal = f.hit.geometric_normal = glm::dvec3(0.0, 0.0, 1.0);
  f.ray.direction = glm::normalize(glm::dvec3(0.2, 0.1, -1.0));
  f.ray.origin = f.hit.position - 40.0 * f.ray.direction;
  f.hit.t = 40.0;
  return f;
}

PhongParams shadow_phong() {
  PhongParams p;
  p.wall_color = glm::vec3(0.8f, 0.7f, 0.6f);
  p.ambient_light = glm::vec3(0.2f);
  p.kd = glm::vec3(0.7f);
  p.ks = glm::vec3(0.2f);
  return p;
}

std::shared_ptr<const Light> point_light(const glm::dvec3& at) {
  PointLightParams l;
  l.position = at;
  return std::make_shared<PointLight>(l);
}

// ---- the closed light set -------------------------------------------------------------

// A light of a kind LightSet does not list.
class UnlistedLight final : public Light {
 public:
  LightSample sample(const ShadingPoint&) const override { return {}; }
};

TEST(LightSet, SamplesEqualEachLightsOwnSampleBitForBit) {
  DirectionalLightParams along_view;
  along_view.intensity = glm::vec3(1.0f, 0.9f, 0.7f);
  DirectionalLightParams fixed;
  fixed.direction = glm::dvec3(0.3, -1.0, 0.2);
  PointLightParams at_camera;
  PointLightParams placed;
  placed.position = glm::dvec3(4.0, -7.0, 21.0);
  placed.falloff_distance_mm = 12.5;
  const std::vector<std::shared_ptr<const Light>> lights{
      std::make_shared<DirectionalLight>(along_view), std::make_shared<DirectionalLight>(fixed),
      std::make_shared<PointLight>(at_camera), std::make_shared<PointLight>(placed),
      std::make_shared<TubeLight>(std::make_shared<const PolylineNearest>(helix(200)), glm::vec3(0.5f), 8.0)};
  const LightSet set(lights);
  ASSERT_EQ(set.size(), lights.size());
  // A block of 16 points with different positions, rays and view-plane normals.
  Rng rng(7);
  std::array<Ray, 16> rays;
  std::array<SurfaceHit, 16> hits;
  std::vector<ShadingPoint> points;
  for (std::size_t p = 0; p < 16; ++p) {
    rays[p].origin = glm::dvec3(rng.uniform(-5, 5), rng.uniform(-5, 5), rng.uniform(-5, 5));
    rays[p].direction = glm::normalize(glm::dvec3(rng.uniform(-1, 1), rng.uniform(-1, 1), 1.0));
    hits[p].hit = true;
    hits[p].position = glm::dvec3(rng.uniform(-40, 40), rng.uniform(-40, 40), rng.uniform(0, 80));
    points.push_back(ShadingPoint{rays[p], hits[p], glm::normalize(glm::dvec3(0.1 * rng.uniform(-1, 1), 0.0, 1.0)),
                                  static_cast<int>(p), 0});
  }
  std::vector<const ShadingPoint*> block;
  for (const ShadingPoint& point : points) block.push_back(&point);
  for (std::size_t i = 0; i < lights.size(); ++i) {
    std::array<LightSample, 16> samples;
    set.sample_block(i, block, samples.data());
    for (std::size_t p = 0; p < block.size(); ++p) {
      const LightSample want = lights[i]->sample(*block[p]);
      EXPECT_EQ(samples[p].direction, want.direction) << "light " << i << " point " << p;
      EXPECT_EQ(samples[p].distance, want.distance) << "light " << i << " point " << p;
      EXPECT_EQ(samples[p].intensity, want.intensity) << "light " << i << " point " << p;
    }
  }
}

TEST(LightSet, RejectsNullAndUnlistedLights) {
  EXPECT_THROW(LightSet(std::vector<std::shared_ptr<const Light>>{nullptr}), InvalidInput);
  EXPECT_THROW(LightSet(std::vector<std::shared_ptr<const Light>>{std::make_shared<UnlistedLight>()}), InvalidInput);
  EXPECT_THROW(PhongShader(PhongParams{}, {std::make_shared<UnlistedLight>()}), InvalidInput);
}

TEST(HardShadows, NoAcneOnAPlane) {
  const BothPaths floor = testing::make_floor(20.0, 0.5, 6.0);
  const auto light = point_light(glm::dvec3(3.0, -2.0, 40.0));
  PhongOcclusion shadows;
  shadows.shadows = true;
  const PhongShader shadowed(shadow_phong(), {light}, shadows);
  const PhongShader plain(shadow_phong(), {light});
  for (int path = 0; path < 2; ++path) {
    ShadingServices services;
    services.tracer = &floor.path(path);
    Rng rng(3);
    for (int k = 0; k < 2000; ++k) {
      const FloorPoint f = floor_point(rng.uniform(-18, 18), rng.uniform(-18, 18));
      ASSERT_EQ(shadowed.shade(f.point(), services), plain.shade(f.point(), services))
          << path_name(path) << " at " << f.hit.position.x << "," << f.hit.position.y;
    }
  }
}

TEST(HardShadows, NoLightLeaksThroughAThinPlate) {
  // Plate |x|, |y| <= 5 mm, 1 mm thick at height 10 mm, light at (0, 0, 30): a floor
  // point is in its shadow iff max(|x|, |y|)·(1 − 10.5/30) < 5, i.e. within 7.69 mm.
  const BothPaths plate = testing::make_plate_over_floor(16.0, 0.25, 5.0, 1.0, 10.0);
  const auto light = point_light(glm::dvec3(0.0, 0.0, 30.0));
  PhongOcclusion shadows;
  shadows.shadows = true;
  const PhongParams params = shadow_phong();
  const PhongShader shader(params, {light}, shadows);
  const glm::vec3 ambient_only = params.ambient_light * params.wall_color;
  const double edge = 5.0 / (1.0 - 10.5 / 30.0);
  for (int path = 0; path < 2; ++path) {
    ShadingServices services;
    services.tracer = &plate.path(path);
    int shadowed = 0, lit = 0;
    for (double y = -14.0; y <= 14.0; y += 0.37) {
      for (double x = -14.0; x <= 14.0; x += 0.37) {
        const double m = std::max(std::abs(x), std::abs(y));
        if (std::abs(m - edge) < 0.3) continue;  // the penumbra of the sampled plate's edge
        const FloorPoint f = floor_point(x, y);
        const glm::vec3 c = shader.shade(f.point(), services);
        if (m < edge) {
          ++shadowed;
          for (int ch = 0; ch < 3; ++ch) ASSERT_NEAR(c[ch], ambient_only[ch], 1e-6) << path_name(path) << " " << x << "," << y;
        } else {
          ++lit;
          ASSERT_GT(c.g, ambient_only.g + 0.1f) << path_name(path) << " " << x << "," << y;
        }
      }
    }
    EXPECT_GT(shadowed, 1000) << path_name(path);
    EXPECT_GT(lit, 1000) << path_name(path);
  }
}

TEST(HardShadows, ASpheresShadowFallsWhereGeometrySays) {
  const glm::dvec3 centre(0.0, 0.0, 8.0);
  const double r = 3.0;
  const glm::dvec3 light_at(6.0, 2.0, 30.0);
  const BothPaths scene = testing::make_sphere_over_floor(16.0, 0.25, centre, r);
  PhongOcclusion shadows;
  shadows.shadows = true;
  const PhongParams params = shadow_phong();
  const PhongShader shader(params, {point_light(light_at)}, shadows);
  const glm::vec3 ambient_only = params.ambient_light * params.wall_color;
  for (int path = 0; path < 2; ++path) {
    ShadingServices services;
    services.tracer = &scene.path(path);
    int shadowed = 0, lit = 0;
    for (double y = -12.0; y <= 12.0; y += 0.31) {
      for (double x = -12.0; x <= 12.0; x += 0.31) {
        const FloorPoint f = floor_point(x, y);
        // Distance from the sphere's centre to the segment floor point → light.
        const glm::dvec3 p = f.hit.position, d = light_at - p;
        const double t = std::clamp(glm::dot(centre - p, d) / glm::dot(d, d), 0.0, 1.0);
        const double miss = glm::length(p + t * d - centre) - r;
        if (std::abs(miss) < 0.15) continue;  // the sampled sphere's outline
        const glm::vec3 c = shader.shade(f.point(), services);
        if (miss < 0.0) {
          ++shadowed;
          for (int ch = 0; ch < 3; ++ch) ASSERT_NEAR(c[ch], ambient_only[ch], 1e-6) << path_name(path) << " " << x << "," << y;
        } else {
          ++lit;
          ASSERT_GT(c.g, ambient_only.g + 0.1f) << path_name(path) << " " << x << "," << y;
        }
      }
    }
    EXPECT_GT(shadowed, 200) << path_name(path);
    EXPECT_GT(lit, 1000) << path_name(path);
  }
}

// ---- determinism and the AO channel ---------------------------------------------------

Film render_with_threads(int threads, const SurfaceTracer& tracer, const Shader& shader) {
  PinholeCameraParams cp;
  cp.position = glm::dvec3(-10.0, -12.0, 20.0);
  cp.look_at = glm::dvec3(0.0, 0.0, 4.0);
  cp.up = glm::dvec3(0.0, 0.0, 1.0);
  cp.width = cp.height = 40;
  const PinholeCamera camera(cp);
  Film film(cp.width, cp.height);
  film.add_aov("ao");
  ShadingServices services;
  services.tracer = &tracer;
  services.seed = 99;
  tbb::task_arena arena(threads);
  arena.execute([&] { render_frame(camera, tracer, shader, services, film, RenderSettings{}); });
  return film;
}

TEST(LightingDeterminism, ShadowedAoRendersAreIdenticalForOneAndTwoThreads) {
  const BothPaths scene = testing::make_sphere_over_floor(16.0, 0.5, glm::dvec3(0.0, 0.0, 6.0), 4.0);
  for (AoSequence seq : {AoSequence::kRandom, AoSequence::kSobol}) {
    AoParams ao;
    ao.enabled = true;
    ao.samples = 16;
    ao.sequence = seq;
    PhongOcclusion occlusion;
    occlusion.shadows = true;
    occlusion.ao = std::make_shared<const AoSampler>(ao, 10.0);
    PhongParams p = shadow_phong();
    p.rim = RimParams{true, RimVariant::kRDoublePrime, 0.2f, 1.0};
    const PhongShader shader(p, {point_light(glm::dvec3(5.0, 3.0, 25.0))}, occlusion);
    for (int path = 0; path < 2; ++path) {
      const Film one = render_with_threads(1, scene.path(path), shader);
      const Film two = render_with_threads(2, scene.path(path), shader);
      ASSERT_EQ(one.color(), two.color()) << path_name(path);
      const auto& ao1 = one.channel(one.find_channel("ao")).data;
      ASSERT_EQ(ao1, two.channel(two.find_channel("ao")).data) << path_name(path);
      // Some pixels are occluded (the sphere over the floor), none outside [0, 1].
      int occluded = 0;
      for (float a : ao1) {
        ASSERT_TRUE(a >= 0.0f && a <= 1.0f);
        occluded += a < 1.0f;
      }
      EXPECT_GT(occluded, 20) << path_name(path);
    }
  }
}

TEST(LightingDeterminism, BlockShadingEqualsShadingPointByPoint) {
  // render_frame shades 4 x 4 blocks through shade_block (one shadow batch a block);
  // the result must be shade() of each pixel.
  const BothPaths scene = testing::make_sphere_over_floor(16.0, 0.5, glm::dvec3(0.0, 0.0, 6.0), 4.0);
  PhongOcclusion occlusion;
  occlusion.shadows = true;
  PhongParams p = shadow_phong();
  const PhongShader shader(p, {point_light(glm::dvec3(5.0, 3.0, 25.0)), point_light(glm::dvec3(-9.0, 1.0, 14.0))},
                           occlusion);
  for (int path = 0; path < 2; ++path) {
    const Film film = render_with_threads(2, scene.path(path), shader);
    PinholeCameraParams cp;
    cp.position = glm::dvec3(-10.0, -12.0, 20.0);
    cp.look_at = glm::dvec3(0.0, 0.0, 4.0);
    cp.up = glm::dvec3(0.0, 0.0, 1.0);
    cp.width = cp.height = 40;
    const PinholeCamera camera(cp);
    ShadingServices services;
    services.tracer = &scene.path(path);
    services.seed = 99;
    int shadowed = 0;
    for (int y = 0; y < cp.height; ++y) {
      for (int x = 0; x < cp.width; ++x) {
        Ray ray;
        camera.generate_ray(x + 0.5, y + 0.5, ray);
        SurfaceHit hit;
        scene.path(path).intersect(std::span<const Ray>(&ray, 1), std::span<SurfaceHit>(&hit, 1));
        if (!hit.hit) continue;
        const glm::vec3 c = shader.shade(ShadingPoint{ray, hit, camera.view_plane_normal(ray), x, y}, services);
        ASSERT_EQ(c, film.color()[film.pixel_index(x, y)]) << path_name(path) << " " << x << "," << y;
        shadowed += c == p.ambient_light * p.wall_color;
      }
    }
    EXPECT_GT(shadowed, 10) << path_name(path) << ": the sphere shadows part of the floor from both lights";
  }
}

TEST(LightingDeterminism, AoChannelIsOneOnAnOpenFloorWithoutAo) {
  const BothPaths floor = testing::make_floor(40.0, 1.0);
  const PhongShader shader(shadow_phong(), {point_light(glm::dvec3(0.0, 0.0, 30.0))});
  const Film film = render_with_threads(2, *floor.mesh, shader);
  const auto& ao = film.channel(film.find_channel("ao")).data;
  int ones = 0;
  for (float a : ao) ones += a == 1.0f;
  EXPECT_GT(ones, 1000);
}

}  // namespace
}  // namespace colonray
