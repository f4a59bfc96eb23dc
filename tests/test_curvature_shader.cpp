#include "render/curvature_shader.h"

#include <cmath>
#include <memory>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "features/mesh_curvature.h"
#include "render/lights.h"
#include "render/mesh_tracer.h"
#include "src/core/errors.h"
#include "tests/curvature_fixtures.h"
#include "tests/mesh_fixtures.h"

namespace colonray {
namespace {

// A hit at `position` with normal `normal`, seen from `to_viewer`, with attributes.
struct Scene {
  Ray ray;
  SurfaceHit hit;
  glm::dvec3 view_plane_normal{0.0, 0.0, -1.0};
  ShadingPoint point() const { return ShadingPoint{ray, hit, view_plane_normal, 0, 0}; }
};

Scene make_scene(const glm::dvec3& normal, const glm::dvec3& to_viewer) {
  Scene s;
  s.ray.direction = -glm::normalize(to_viewer);
  s.ray.origin = -40.0 * s.ray.direction;
  s.hit.hit = true;
  s.hit.t = 40.0;
  s.hit.position = glm::dvec3(0.0);
  s.hit.normal = glm::normalize(normal);
  s.hit.geometric_normal = s.hit.normal;
  s.view_plane_normal = s.ray.direction;
  return s;
}

PhongParams test_phong() {
  PhongParams p;
  p.wall_color = {0.8f, 0.55f, 0.5f};
  p.ambient_light = {0.2f, 0.15f, 0.05f};
  p.ka = glm::vec3(1.0f);
  p.kd = glm::vec3(0.7f);
  p.ks = glm::vec3(0.3f, 0.25f, 0.2f);
  p.shininess = 16.0;
  p.background = {0.1f, 0.0f, 0.2f};
  return p;
}

std::vector<std::shared_ptr<const Light>> lights(float intensity) {
  DirectionalLightParams d;
  d.direction = glm::dvec3(0.3, -0.2, -1.0);
  d.intensity = glm::vec3(intensity, 0.9f * intensity, 0.8f * intensity);
  PointLightParams p;  // at the camera
  p.intensity = glm::vec3(0.3f * intensity);
  return {std::make_shared<DirectionalLight>(d), std::make_shared<PointLight>(p)};
}

// The reference: Phong itself with the wall colour replaced.
glm::vec3 phong_with(const glm::vec3& wall, float intensity, const ShadingPoint& point) {
  PhongParams p = test_phong();
  p.wall_color = wall;
  return PhongShader(p, lights(intensity)).shade(point, ShadingServices{});
}

const std::vector<std::pair<glm::dvec3, glm::dvec3>> kViews = {
    {{0, 0, 1}, {0, 0, 1}},                 // head-on
    {{0, 0, 1}, {0.6, 0.2, 0.77}},          // oblique
    {{0.3, -0.4, 0.87}, {-0.2, 0.1, 1.0}},  // oblique normal
    {{0, 0, -1}, {0, 0, 1}},                // back side: two-sided lighting
};

void expect_near(const glm::vec3& got, const glm::vec3& want, const std::string& what) {
  for (int c = 0; c < 3; ++c) EXPECT_NEAR(got[c], want[c], 2e-6f) << what << " channel " << c;
}

TEST(CurvatureShader, ShapeIndexModeIsPhongWithTheMappedWallColour) {
  for (const float intensity :
       {1.0f, 3.0f}) {  // 3: D near 3 per channel, past Phong's clamp for C = 1
    const CurvatureShader shader(CurvatureShaderParams{}, test_phong(), lights(intensity));
    EXPECT_EQ(shader.required_attributes(), AttributeMask{Attribute::kShapeIndex});
    const Colormap map = shape_index_colormap();
    for (const double si : {0.0, 0.25, 0.5, 0.8, 1.0}) {
      for (const auto& [normal, viewer] : kViews) {
        Scene s = make_scene(normal, viewer);
        s.hit.attributes.set(Attribute::kShapeIndex, static_cast<float>(si));
        const std::string what =
            "SI " + std::to_string(si) + ", intensity " + std::to_string(intensity);
        expect_near(shader.shade(s.point(), ShadingServices{}),
                    phong_with(map.linear_rgb(si), intensity, s.point()), what);
        expect_near(shader.surface_color(s.hit.attributes), map.linear_rgb(si), what);
      }
    }
    EXPECT_EQ(shader.background(), test_phong().background);
  }
}

TEST(CurvatureShader, CurvednessMode) {
  CurvatureShaderParams params;
  params.coloring = CurvatureColoring::kCurvedness;
  params.curvedness_max = 0.2;
  const CurvatureShader shader(params, test_phong(), lights(1.0f));
  EXPECT_EQ(shader.required_attributes(), AttributeMask{Attribute::kCurvedness});
  EXPECT_EQ(shader.colormap().hi(), 0.2);
  const Colormap map = curvedness_colormap(0.2);
  for (const double cv : {0.0, 0.05, 0.125, 0.2, 0.5}) {
    Scene s = make_scene({0.1, 0.2, 1.0}, {0.0, 0.3, 1.0});
    s.hit.attributes.set(Attribute::kCurvedness, static_cast<float>(cv));
    expect_near(shader.shade(s.point(), ShadingServices{}),
                phong_with(map.linear_rgb(cv), 1.0f, s.point()), "CV " + std::to_string(cv));
  }
}

TEST(CurvatureShader, PolypHighlightTintsOnlyTheSeedWindow) {
  CurvatureShaderParams params;
  params.coloring = CurvatureColoring::kPolypHighlight;
  const CurvatureShader shader(params, test_phong(), lights(1.0f));
  EXPECT_EQ(shader.required_attributes(), (AttributeMask{Attribute::kShapeIndex, Attribute::kCurvedness}));
  const PolypHighlightParams& h = params.highlight;
  EXPECT_EQ(h.si_min, 0.9);
  EXPECT_EQ(h.si_max, 1.0);
  EXPECT_EQ(h.cv_min, 0.08);
  EXPECT_EQ(h.cv_max, 0.20);
  const glm::vec3 wall = test_phong().wall_color;
  const glm::vec3 tinted = glm::mix(wall, h.color, h.strength);
  struct Case {
    double si, cv;
    bool candidate;
  };
  for (const Case c : {Case{0.95, 0.10, true}, Case{0.9, 0.08, true}, Case{1.0, 0.2, true},
                       Case{0.89, 0.10, false}, Case{0.95, 0.07, false}, Case{0.95, 0.21, false},
                       Case{0.5, 0.0, false}, Case{0.25, 0.03, false}}) {
    Scene s = make_scene({0.0, 0.0, 1.0}, {0.2, 0.1, 1.0});
    s.hit.attributes.set(Attribute::kShapeIndex, static_cast<float>(c.si));
    s.hit.attributes.set(Attribute::kCurvedness, static_cast<float>(c.cv));
    const std::string what = "SI " + std::to_string(c.si) + ", CV " + std::to_string(c.cv);
    EXPECT_EQ(is_polyp_candidate(c.si, c.cv, h), c.candidate) << what;
    EXPECT_EQ(is_polyp_candidate(static_cast<float>(c.si), static_cast<float>(c.cv), h),
              c.candidate)
        << what;
    expect_near(shader.shade(s.point(), ShadingServices{}),
                phong_with(c.candidate ? tinted : wall, 1.0f, s.point()), what);
  }
  // Thresholds are parameters.
  params.highlight.si_min = 0.8;
  params.highlight.cv_max = 0.25;
  const CurvatureShader wider(params, test_phong(), lights(1.0f));
  AttributeSet a;
  a.set(Attribute::kShapeIndex, 0.85f);
  a.set(Attribute::kCurvedness, 0.22f);
  expect_near(wider.surface_color(a), tinted, "growing window");
  expect_near(shader.surface_color(a), wall, "seed window");
}

TEST(CurvatureShader, ViewForumFactoryAndMissingAttributes) {
  CurvatureShaderParams params;
  params.coloring = CurvatureColoring::kPolypHighlight;
  const auto shader = make_viewforum_curvature_shader(params);
  const auto viewforum = make_viewforum_shader();
  Scene s = make_scene({0.0, 0.2, 1.0}, {0.0, 0.0, 1.0});
  s.hit.attributes.set(Attribute::kShapeIndex, 0.5f);
  s.hit.attributes.set(Attribute::kCurvedness, 0.01f);
  // Not a candidate: exactly the ViewForum look.
  expect_near(shader->shade(s.point(), ShadingServices{}),
              viewforum->shade(s.point(), ShadingServices{}), "plain wall");

  Scene bare = make_scene({0.0, 0.0, 1.0}, {0.0, 0.0, 1.0});
  bare.hit.attributes.set(Attribute::kShapeIndex, 0.95f);  // curvedness missing
  try {
    shader->shade(bare.point(), ShadingServices{});
    FAIL() << "a hit without curvedness was shaded";
  } catch (const InternalError& e) {
    EXPECT_NE(std::string(e.what()).find("curvedness"), std::string::npos) << e.what();
  }
}

TEST(CurvatureShader, RejectsBadParameters) {
  auto make = [](CurvatureShaderParams p) { CurvatureShader(p, test_phong(), lights(1.0f)); };
  CurvatureShaderParams p;
  p.curvedness_max = 0.0;
  EXPECT_THROW(make(p), InvalidInput);
  p = {};
  p.highlight.si_min = 0.95;
  p.highlight.si_max = 0.9;
  EXPECT_THROW(make(p), InvalidInput);
  p = {};
  p.highlight.cv_max = std::nan("");
  EXPECT_THROW(make(p), InvalidInput);
  p = {};
  p.highlight.strength = 1.5f;
  EXPECT_THROW(make(p), InvalidInput);
  p = {};
  p.highlight.color = glm::vec3(-0.1f, 0.5f, 0.5f);
  EXPECT_THROW(make(p), InvalidInput);
  PhongParams bad = test_phong();
  bad.shininess = -1.0;
  EXPECT_THROW(CurvatureShader(CurvatureShaderParams{}, bad, lights(1.0f)), InvalidInput);
}

// The implicit path's per-hit evaluation: a tissue sphere gives SI 1 and CV 1/r.
TEST(CurvatureShader, VolumetricAttributesPerHit) {
  const glm::dvec3 c(10.0, 20.0, 30.0);
  const double r = 9.0;
  const Volume v =
      testing::make_ct_volume(testing::grid_around(c, r + 7.0), testing::TissueSphere(c, r));
  const VolumetricCurvature curvature(v);
  const AttributeMask both{Attribute::kShapeIndex, Attribute::kCurvedness};
  SurfaceHit hit;
  hit.hit = true;
  hit.position = c + (r + 0.25) * glm::normalize(glm::dvec3(1.0, 2.0, -2.0));
  set_volumetric_curvature_attributes(curvature, both, hit);
  ASSERT_TRUE(hit.attributes.has(Attribute::kShapeIndex));
  ASSERT_TRUE(hit.attributes.has(Attribute::kCurvedness));
  EXPECT_NEAR(hit.attributes.get(Attribute::kShapeIndex), 1.0f, 0.01f);
  EXPECT_NEAR(hit.attributes.get(Attribute::kCurvedness), 1.0 / (r + 0.25), 0.01 / r);

  SurfaceHit only_si;
  only_si.hit = true;
  only_si.position = hit.position;
  set_volumetric_curvature_attributes(curvature, AttributeMask{Attribute::kShapeIndex},
                                      only_si);
  EXPECT_TRUE(only_si.attributes.has(Attribute::kShapeIndex));
  EXPECT_FALSE(only_si.attributes.has(Attribute::kCurvedness));

  SurfaceHit miss;
  set_volumetric_curvature_attributes(curvature, both, miss);
  EXPECT_TRUE(miss.attributes.valid.empty());

  const Volume flat(testing::grid_around(c, 5.0), -1000.0f);
  const VolumetricCurvature flat_curvature(flat);
  SurfaceHit nothing;
  nothing.hit = true;
  nothing.position = c;
  set_volumetric_curvature_attributes(flat_curvature, both, nothing);
  EXPECT_EQ(nothing.attributes.get(Attribute::kShapeIndex), 0.5f);
  EXPECT_EQ(nothing.attributes.get(Attribute::kCurvedness), 0.0f);
}

// The mesh path's wiring: vertex properties → MeshTracer bindings → hit attributes → colour.
TEST(CurvatureShader, MeshPathBindsTheVertexProperties) {
  SurfaceMesh sphere = testing::make_icosphere(glm::dvec3(0.0), 8.0, 4, testing::Lumen::kOutside);
  compute_mesh_curvature(sphere);
  CurvatureShaderParams params;
  params.coloring = CurvatureColoring::kPolypHighlight;
  const auto shader = make_viewforum_curvature_shader(params);
  MeshTracerOptions options;
  options.attributes = default_attribute_bindings(shader->required_attributes());
  const MeshTracer tracer(sphere, options);
  Ray ray;
  ray.origin = glm::dvec3(0.3, -0.2, 40.0);
  ray.direction = glm::dvec3(0.0, 0.0, -1.0);
  std::vector<SurfaceHit> hits(1);
  tracer.intersect(std::span<const Ray>(&ray, 1), hits);
  ASSERT_TRUE(hits[0].hit);
  const AttributeSet& a = hits[0].attributes;
  ASSERT_TRUE(a.has(Attribute::kShapeIndex) && a.has(Attribute::kCurvedness));
  EXPECT_NEAR(a.get(Attribute::kShapeIndex), 1.0f, 0.01f);
  EXPECT_NEAR(a.get(Attribute::kCurvedness), 1.0f / 8.0f, 0.005f);
  // An 8 mm cap is a polyp seed: tinted.
  const ShadingPoint point{ray, hits[0], ray.direction, 0, 0};
  const glm::vec3 plain = make_viewforum_shader()->shade(point, ShadingServices{});
  const glm::vec3 tinted = shader->shade(point, ShadingServices{});
  EXPECT_GT(tinted.g - plain.g, 0.1f) << "the highlight is green";
}

}  // namespace
}  // namespace colonray
