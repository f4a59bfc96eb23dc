#include "render/phong_shader.h"

#include <cmath>
#include <limits>
#include <memory>
#include <numbers>
#include <vector>

#include <gtest/gtest.h>

#include "render/camera.h"
#include "render/lights.h"
#include "src/core/errors.h"

namespace colonray {
namespace {

constexpr double kPi = std::numbers::pi;
double rad(double degrees) { return degrees * kPi / 180.0; }

// A hit at `position` with normal `normal` (both normals), seen along `ray_direction`.
struct Scene {
  Ray ray;
  SurfaceHit hit;
  glm::dvec3 view_plane_normal{0.0, 0.0, -1.0};
  ShadingPoint point() const { return ShadingPoint{ray, hit, view_plane_normal, 0, 0}; }
};

Scene make_scene(const glm::dvec3& position, const glm::dvec3& normal, const glm::dvec3& to_viewer,
                 double distance = 50.0) {
  Scene s;
  s.ray.direction = -glm::normalize(to_viewer);
  s.ray.origin = position - distance * s.ray.direction;
  s.hit.hit = true;
  s.hit.t = distance;
  s.hit.position = position;
  s.hit.normal = glm::normalize(normal);
  s.hit.geometric_normal = glm::normalize(normal);
  s.view_plane_normal = s.ray.direction;
  return s;
}

PhongParams test_params() {
  PhongParams p;
  p.wall_color = {0.8f, 0.6f, 0.5f};
  p.ambient_light = {0.2f, 0.1f, 0.05f};
  p.ka = {1.0f, 0.9f, 0.8f};
  p.kd = {0.6f, 0.6f, 0.6f};
  p.ks = {0.2f, 0.25f, 0.3f};
  p.shininess = 12.0;
  return p;
}

std::shared_ptr<const Light> directional(const glm::dvec3& travel, const glm::vec3& intensity) {
  DirectionalLightParams p;
  p.direction = travel;
  p.intensity = intensity;
  return std::make_shared<DirectionalLight>(p);
}

// The thesis formula written out per channel with the angles given directly:
// I = ka·Ia·C + Il·[kd·C·cos(N,L) + ks·cos(N,H)^ns].
glm::dvec3 formula(const PhongParams& p, const glm::dvec3& il, double cos_nl, double cos_nh) {
  glm::dvec3 out;
  for (int c = 0; c < 3; ++c) {
    out[c] = p.ka[c] * p.ambient_light[c] * p.wall_color[c];
    if (cos_nl > 0.0) {
      out[c] += il[c] * (p.kd[c] * p.wall_color[c] * cos_nl + p.ks[c] * std::pow(cos_nh, p.shininess));
    }
  }
  return out;
}

void expect_color(const glm::vec3& got, const glm::dvec3& expected, const char* what) {
  for (int c = 0; c < 3; ++c) {
    EXPECT_NEAR(got[c], expected[c], 1e-6) << what << " channel " << c << ": got (" << got.r << ", "
                                           << got.g << ", " << got.b << "), expected ("
                                           << expected.r << ", " << expected.g << ", "
                                           << expected.b << ")";
  }
}

TEST(Phong, HeadOnLightMatchesTheFormula) {
  const PhongParams p = test_params();
  const glm::vec3 il(0.5f, 0.45f, 0.4f);
  const PhongShader shader(p, {directional({0, 0, -1}, il)});
  const Scene s = make_scene({10, 20, 30}, {0, 0, 1}, {0, 0, 1});
  const glm::vec3 c = shader.shade(s.point(), ShadingServices{});
  expect_color(c, formula(p, glm::dvec3(il), 1.0, 1.0), "head-on");
}

TEST(Phong, ObliqueLightAndViewMatchTheFormula) {
  // In the y-z plane: N = +z, the viewer 30° to one side, the light 50° to the other;
  // the halfway vector is then 10° off the normal.
  const PhongParams p = test_params();
  const glm::vec3 il(0.7f, 0.6f, 0.5f);
  const glm::dvec3 to_light(0.0, -std::sin(rad(50)), std::cos(rad(50)));
  const PhongShader shader(p, {directional(-to_light, il)});
  const Scene s = make_scene({0, 0, 0}, {0, 0, 1}, {0.0, std::sin(rad(30)), std::cos(rad(30))});
  expect_color(shader.shade(s.point(), {}), formula(p, glm::dvec3(il), std::cos(rad(50)), std::cos(rad(10))),
               "oblique");
  // The same configuration rotated into an arbitrary frame gives the same colour.
  const glm::dvec3 n = glm::normalize(glm::dvec3(1, -2, 0.5));
  const glm::dvec3 t = glm::normalize(glm::cross(n, glm::dvec3(0, 0, 1)));
  const glm::dvec3 b = glm::cross(n, t);
  auto frame = [&](const glm::dvec3& v) { return v.x * b + v.y * t + v.z * n; };
  const PhongShader rotated(p, {directional(-frame(to_light), il)});
  const Scene r = make_scene({5, 5, 5}, n, frame({0.0, std::sin(rad(30)), std::cos(rad(30))}));
  expect_color(rotated.shade(r.point(), {}), formula(p, glm::dvec3(il), std::cos(rad(50)), std::cos(rad(10))),
               "oblique, rotated");
}

TEST(Phong, GrazingAndBehindLightsGiveOnlyWhatTheFormulaSays) {
  const PhongParams p = test_params();
  const glm::vec3 il(0.9f, 0.9f, 0.9f);
  const Scene s = make_scene({0, 0, 0}, {0, 0, 1}, {0.0, std::sin(rad(20)), std::cos(rad(20))});
  // Light at 89° from the normal, on the far side of the viewer: N·L = cos 89°, H at
  // (89 - 20) / 2 = 34.5° the other way.
  {
    const glm::dvec3 to_light(0.0, -std::sin(rad(89)), std::cos(rad(89)));
    const PhongShader shader(p, {directional(-to_light, il)});
    expect_color(shader.shade(s.point(), {}),
                 formula(p, glm::dvec3(il), std::cos(rad(89)), std::cos(rad(34.5))), "grazing 89°");
  }
  // Behind the surface: ambient only (no highlight either).
  for (double angle : {90.5, 120.0, 180.0}) {
    const glm::dvec3 to_light(0.0, -std::sin(rad(angle)), std::cos(rad(angle)));
    const PhongShader shader(p, {directional(-to_light, il)});
    expect_color(shader.shade(s.point(), {}), formula(p, glm::dvec3(il), 0.0, 0.0), "light behind");
  }
}

TEST(Phong, BackFacingSurfacesAreShadedWithTheFlippedNormal) {
  const PhongParams p = test_params();
  const glm::vec3 il(0.7f, 0.6f, 0.5f);
  const glm::dvec3 to_light(0.0, -std::sin(rad(40)), std::cos(rad(40)));
  const PhongShader shader(p, {directional(-to_light, il)});
  const glm::dvec3 to_viewer(0.0, std::sin(rad(30)), std::cos(rad(30)));
  const Scene front = make_scene({0, 0, 0}, {0, 0, 1}, to_viewer);
  Scene back = make_scene({0, 0, 0}, {0, 0, -1}, to_viewer);  // normals away from the viewer
  const glm::dvec3 expected = formula(p, glm::dvec3(il), std::cos(rad(40)), std::cos(rad(5)));
  expect_color(shader.shade(front.point(), {}), expected, "front");
  expect_color(shader.shade(back.point(), {}), expected, "back, flipped");
  // The side is decided by the geometric normal: a shading normal tilted past the
  // viewer on a front face is not flipped.
  Scene tilted = make_scene({0, 0, 0}, {0, 0, 1}, to_viewer);
  tilted.hit.normal = glm::normalize(glm::dvec3(0.0, -1.0, 0.2));
  const double cos_nl = glm::dot(tilted.hit.normal, to_light);
  const glm::dvec3 h = glm::normalize(to_light + to_viewer);
  expect_color(shader.shade(tilted.point(), {}),
               formula(p, glm::dvec3(il), cos_nl, std::max(0.0, glm::dot(tilted.hit.normal, h))),
               "tilted shading normal");
}

TEST(Phong, LightsAddUpAndTheResultIsClamped) {
  const PhongParams p = test_params();
  const glm::vec3 il1(0.3f, 0.2f, 0.1f);
  const glm::vec3 il2(0.1f, 0.2f, 0.3f);
  const Scene s = make_scene({0, 0, 0}, {0, 0, 1}, {0, 0, 1});
  PointLightParams point;
  point.position = glm::dvec3(0.0, 10.0, 10.0);  // 45° from the normal
  point.intensity = il2;
  const PhongShader shader(p, {directional({0, 0, -1}, il1), std::make_shared<PointLight>(point)});
  const glm::dvec3 expected = formula(p, glm::dvec3(il1), 1.0, 1.0) +
                              formula(p, glm::dvec3(il2), std::cos(rad(45)), std::cos(rad(22.5))) -
                              formula(p, glm::dvec3(0.0), 0.0, 0.0);  // ambient once
  expect_color(shader.shade(s.point(), {}), expected, "two lights");

  const PhongShader bright(p, {directional({0, 0, -1}, glm::vec3(10.0f))});
  const glm::vec3 c = bright.shade(s.point(), {});
  EXPECT_EQ(c, glm::vec3(1.0f)) << c.r << " " << c.g << " " << c.b;
}

TEST(Lights, PointLightAtTheCameraAndFalloff) {
  const Scene s = make_scene({1, 2, 3}, {0, 0, 1}, glm::normalize(glm::dvec3(1, 1, 1)), 40.0);
  PointLightParams at_camera;
  at_camera.intensity = {0.5f, 0.5f, 0.5f};
  const PointLight light(at_camera);
  EXPECT_TRUE(light.at_camera());
  const LightSample l = light.sample(s.point());
  EXPECT_NEAR(glm::length(l.direction - (-s.ray.direction)), 0.0, 1e-12);
  EXPECT_NEAR(l.distance, 40.0, 1e-12);
  EXPECT_EQ(l.intensity, at_camera.intensity);
  PointLightParams falloff = at_camera;
  falloff.falloff_distance_mm = 20.0;
  EXPECT_NEAR(PointLight(falloff).sample(s.point()).intensity.r, 0.5f * 0.25f, 1e-7);
  DirectionalLightParams fixed;
  fixed.direction = glm::dvec3(0.0, 0.0, -3.0);
  const LightSample d = DirectionalLight(fixed).sample(s.point());
  EXPECT_EQ(d.direction, glm::dvec3(0.0, 0.0, 1.0));
  EXPECT_TRUE(std::isinf(d.distance));
}

TEST(Lights, RejectBadParameters) {
  DirectionalLightParams d;
  d.direction = glm::dvec3(0.0);
  EXPECT_THROW(DirectionalLight{d}, InvalidInput);
  d.direction = glm::dvec3(0.0, 0.0, 1.0);
  d.intensity = {-1.0f, 0.0f, 0.0f};
  EXPECT_THROW(DirectionalLight{d}, InvalidInput);
  PointLightParams p;
  p.falloff_distance_mm = -1.0;
  EXPECT_THROW(PointLight{p}, InvalidInput);
  p.falloff_distance_mm = 0.0;
  p.position = glm::dvec3(std::numeric_limits<double>::infinity(), 0.0, 0.0);
  EXPECT_THROW(PointLight{p}, InvalidInput);
  PhongParams bad = test_params();
  bad.shininess = 0.0;
  EXPECT_THROW((PhongShader{bad, {}}), InvalidInput);
  EXPECT_THROW((PhongShader{test_params(), {nullptr}}), InvalidInput);
}

TEST(ViewForum, LightTravelsAlongTheCameraForwardForEveryPixel) {
  PinholeCameraParams cp;
  cp.position = {100.0, -50.0, 200.0};
  cp.look_at = {110.0, -40.0, 260.0};
  cp.up = {0.0, -1.0, 0.0};
  cp.fov_degrees = 90.0;
  cp.width = 64;
  cp.height = 48;
  const PinholeCamera camera(cp);
  const std::unique_ptr<PhongShader> shader = make_viewforum_shader();
  ASSERT_EQ(shader->lights().size(), 1u);
  const auto* light = dynamic_cast<const DirectionalLight*>(shader->lights()[0].get());
  ASSERT_NE(light, nullptr);
  EXPECT_TRUE(light->follows_view());
  for (const auto& [x, y] : {std::pair{0.5, 0.5}, std::pair{32.0, 24.0}, std::pair{63.5, 47.5}}) {
    Ray ray;
    camera.generate_ray(x, y, ray);
    SurfaceHit hit;
    hit.hit = true;
    hit.t = 30.0;
    hit.position = ray.origin + 30.0 * ray.direction;
    hit.normal = hit.geometric_normal = -ray.direction;
    const ShadingPoint point{ray, hit, camera.view_plane_normal(ray), 0, 0};
    const LightSample s = light->sample(point);
    // L points towards the light: the light travels along forward, whatever the pixel.
    EXPECT_NEAR(glm::length(s.direction + camera.forward()), 0.0, 1e-15) << "pixel " << x << ", " << y;
    EXPECT_TRUE(std::isinf(s.distance));
  }
}

TEST(ViewForum, DefaultsGiveAPinkishBeigeWallAndTheThesisTerms) {
  const ViewForumParams vf;
  // Dark yellow ambient: red >= green > blue, dim.
  EXPECT_GE(vf.ambient_light.r, vf.ambient_light.g);
  EXPECT_GT(vf.ambient_light.g, 2.0f * vf.ambient_light.b);
  EXPECT_LT(vf.ambient_light.r, 0.5f);
  // Slightly yellow light: blue a little below red and green; high intensity.
  EXPECT_GT(vf.light_color.b, 0.7f * vf.light_color.r);
  EXPECT_LT(vf.light_color.b, vf.light_color.g);
  EXPECT_GE(vf.light_intensity, 1.0f);
  const std::unique_ptr<PhongShader> shader = make_viewforum_shader(vf);
  // A wall at 60° to the view direction, lit by the head light.
  const Scene s = make_scene({0, 0, 0}, {0, 0, 1}, {0.0, std::sin(rad(60)), std::cos(rad(60))});
  const glm::vec3 c = shader->shade(s.point(), {});
  const PhongParams p = viewforum_phong_params(vf);
  expect_color(c, formula(p, glm::dvec3(vf.light_color * vf.light_intensity), std::cos(rad(60)), std::cos(rad(60))),
               "ViewForum wall");
  EXPECT_GT(c.r, c.g);
  EXPECT_GT(c.g, c.b);
  EXPECT_GT(c.b, 0.1f);
  EXPECT_LT(c.r, 1.0f);
  EXPECT_EQ(shader->background(), vf.background);
}

}  // namespace
}  // namespace colonray
