// The lighting sections of a scene ([lighting], [lighting.rim], [shadows], [ao]) through
// the pipeline on a small phantom: every model renders on both paths, baked AO is a
// stage of its own that lighting changes re-use, and bad keys name their place.
#include <cmath>

#include <gtest/gtest.h>

#include "render/lights.h"
#include "render/phong_shader.h"
#include "src/core/errors.h"
#include "src/pipeline/pipeline.h"

namespace colonray {
namespace {

Scene small_scene(const std::vector<std::string>& overrides = {}) {
  return parse_scene(R"(
[volume.phantom]
size = "small"
seed = 2
[camera]
position = [0.0, 0.0, -20.0]
look_at = [0.0, 0.0, 20.0]
width = 24
height = 24
)",
                     "lighting-test.toml", ".", overrides);
}

double mean_luminance(const Film& film) {
  double sum = 0.0;
  for (const glm::vec3& c : film.color()) sum += c.r + c.g + c.b;
  return sum / (3.0 * static_cast<double>(film.pixel_count()));
}

TEST(LightingPipeline, EveryModelRendersOnBothPaths) {
  StageCache cache;
  Timings timings;
  for (const char* model : {"viewforum", "point", "directional", "tube", "three_point"}) {
    for (const char* path : {"mesh", "implicit"}) {
      Pipeline pipeline(small_scene({concat("lighting.model=\"", model, "\""), concat("render.path=\"", path, "\""),
                                     "lighting.rim.variant=\"r2\"", "ao.samples=4", "ao.max_distance=5",
                                     "ao.unit=\"voxels\"", "output.aovs=[\"ao\"]"}),
                        cache, timings);
      const Film film = pipeline.render();
      const double m = mean_luminance(film);
      EXPECT_GT(m, 0.02) << model << " " << path;
      EXPECT_LT(m, 1.0) << model << " " << path;
      EXPECT_GE(film.find_channel("ao"), 0);
    }
  }
  // The centerline was extracted once for all tube and three-point renders.
  EXPECT_EQ(cache.computed(stage::kCenterline), 1);
}

TEST(LightingPipeline, ShadowsAndAoDarkenTheFrameAndAoImageChannelIsAdded) {
  StageCache cache;
  Timings timings;
  const double plain = mean_luminance(Pipeline(small_scene(), cache, timings).render());
  Pipeline shadowed(small_scene({"shadows.enabled=true", "shadows.distance_ahead=15"}), cache, timings);
  const Film s = shadowed.render();
  Pipeline ao(small_scene({"ao.enabled=true", "ao.samples=16", "ao.max_distance=10", "output.ao_image=\"x.png\""}),
              cache, timings);
  const Film a = ao.render();
  EXPECT_GT(mean_luminance(s), 0.0);
  EXPECT_LT(mean_luminance(a), plain) << "ambient scaled by the unoccluded fraction";
  const int channel = a.find_channel("ao");
  ASSERT_GE(channel, 0);
  double sum = 0.0;
  for (float v : a.channel(channel).data) sum += v;
  EXPECT_LT(sum / static_cast<double>(a.pixel_count()), 1.0);
  EXPECT_GT(sum, 0.0);
}

// Per pixel, with one point light 30 mm ahead of the camera (about 1 % of the frame lies
// behind folds as seen from it): a shadow never brightens, some pixels are
// in shadow, and a shadowed pixel is exactly the ambient-only colour (§5.2.1: shadowed
// points get ambient only). A plausible bug a mean > 0 check missed: shadow rays that
// start inside the surface (every pixel dark), or a shadowed point that keeps the
// specular term.
TEST(LightingPipeline, ShadowedPixelsAreExactlyTheAmbientOnlyColour) {
  StageCache cache;
  Timings timings;
  const std::vector<std::string> light = {"lighting.model=\"point\"", "lighting.position=[0.0, 0.0, 10.0]",
                                          "camera.width=48", "camera.height=48"};
  auto with = [&](std::vector<std::string> extra) {
    std::vector<std::string> all = light;
    all.insert(all.end(), extra.begin(), extra.end());
    return Pipeline(small_scene(all), cache, timings).render();
  };
  const Film lit = with({});
  const Film shadowed = with({"shadows.light=\"model\""});
  const Film ambient = with({"lighting.intensity=0"});
  ASSERT_EQ(lit.pixel_count(), shadowed.pixel_count());
  std::size_t dark = 0, hits = 0;
  for (std::size_t i = 0; i < lit.pixel_count(); ++i) {
    const glm::vec3 l = lit.color()[i], s = shadowed.color()[i], a = ambient.color()[i];
    for (int c = 0; c < 3; ++c) ASSERT_LE(s[c], l[c] + 1e-6f) << "pixel " << i << ": a shadow brightened it";
    if (l != a) ++hits;  // lit by the light at all
    if (s != l) {
      ++dark;
      for (int c = 0; c < 3; ++c) EXPECT_NEAR(s[c], a[c], 1e-6f) << "pixel " << i << ": shadowed but not ambient only";
    }
  }
  EXPECT_GE(dark, 10u) << dark << " of " << hits << " lit pixels in shadow";
  EXPECT_LT(dark, hits / 2) << dark << " of " << hits << " lit pixels in shadow: self-shadowing?";
}

// For every shading model: hard shadows and AO change the image exactly where the
// light is occluded (the "shadow" / "ao" AOV below 1) and nowhere else, so no model
// ignores the occlusion its Phong base computes.
TEST(LightingPipeline, ShadowsAndAoChangeEveryShadingModelWhereOccluded) {
  StageCache cache;
  Timings timings;
  for (const ShadingModel model : kShadingModels) {
    const std::string name(to_string(model));
    auto render = [&](std::vector<std::string> extra) {
      std::vector<std::string> all = {concat("shading.model=\"", name, "\""), "lighting.model=\"point\"",
                                      "lighting.position=[0.0, 0.0, 10.0]", "camera.width=40", "camera.height=40",
                                      "output.aovs=[\"shadow\", \"ao\", \"depth\"]"};
      all.insert(all.end(), extra.begin(), extra.end());
      return Pipeline(small_scene(all), cache, timings).render();
    };
    const Film plain = render({});
    const Film shadowed = render({"shadows.light=\"model\""});
    const Film occluded = render({"ao.enabled=true", "ao.samples=8", "ao.max_distance=10"});
    const std::vector<float>& lit = shadowed.channel(shadowed.find_channel("shadow")).data;
    const std::vector<float>& open = occluded.channel(occluded.find_channel("ao")).data;
    std::size_t in_shadow = 0, shadow_changed = 0, in_ao = 0, ao_changed = 0;
    const std::vector<float>& depth = plain.channel(plain.find_channel("depth")).data;
    for (std::size_t i = 0; i < plain.pixel_count(); ++i) {
      const glm::vec3 p = plain.color()[i];
      if (!std::isfinite(depth[i])) continue;  // a miss: background in every render
      if (lit[i] < 1.0f) {
        ++in_shadow;
        shadow_changed += shadowed.color()[i] != p ? 1 : 0;
      } else {
        ASSERT_EQ(shadowed.color()[i], p) << name << ": pixel " << i << " is lit but its colour changed";
      }
      if (open[i] < 1.0f) {
        ++in_ao;
        ao_changed += occluded.color()[i] != p ? 1 : 0;
      } else {
        ASSERT_EQ(occluded.color()[i], p) << name << ": pixel " << i << " is unoccluded but its colour changed";
      }
    }
    EXPECT_GE(in_shadow, 10u) << name;
    EXPECT_GE(in_ao, 10u) << name;
    EXPECT_GE(shadow_changed, in_shadow * 9 / 10) << name << ": " << shadow_changed << " of " << in_shadow
                                                  << " shadowed pixels changed colour";
    EXPECT_GE(ao_changed, in_ao * 9 / 10) << name << ": " << ao_changed << " of " << in_ao
                                          << " occluded pixels changed colour";
  }
}

TEST(LightingPipeline, BakedAoIsItsOwnStageThatLightingChangesReuse) {
  StageCache cache;
  Timings timings;
  const std::vector<std::string> baked = {"ao.mode=\"baked\"", "ao.samples=8", "ao.max_distance=4"};
  Pipeline first(small_scene(baked), cache, timings);
  first.render();
  EXPECT_EQ(cache.computed(stage::kAoBake), 1);
  std::vector<std::string> relit = baked;
  relit.push_back("lighting.model=\"point\"");
  relit.push_back("lighting.intensity=0.8");
  relit.push_back("ao.strength=0.5");
  Pipeline second(small_scene(relit), cache, timings);
  second.render();
  EXPECT_EQ(cache.computed(stage::kAoBake), 1) << "lights and strength do not re-bake";
  // The mesh export sees the same baked property.
  const auto mesh = second.annotated_mesh({"ao"});
  const auto ao = find_vertex_property<float>(*mesh, vertex_property::kAmbientOcclusion);
  ASSERT_TRUE(ao.has_value());
  double sum = 0.0;
  for (auto v : mesh->vertices()) sum += mesh->property(*ao, v);
  EXPECT_LT(sum / static_cast<double>(mesh->n_vertices()), 1.0);
  EXPECT_EQ(cache.computed(stage::kAoBake), 1);
  // Different sampling is a different bake.
  std::vector<std::string> more = baked;
  more.push_back("ao.samples=16");
  Pipeline third(small_scene(more), cache, timings);
  third.annotated_mesh({"ao"});
  EXPECT_EQ(cache.computed(stage::kAoBake), 2);
}

// The light positions a shader's lights report for a far-away point (direction × distance).
glm::dvec3 light_position(const Light& light, const glm::dvec3& at) {
  Ray ray;
  SurfaceHit hit;
  hit.hit = true;
  hit.position = at;
  const ShadingPoint point{ray, hit, glm::dvec3(0.0, 0.0, 1.0), 0, 0};
  const LightSample s = light.sample(point);
  return at + s.direction * s.distance;
}

TEST(LightingPipeline, CameraFixedLightsFollowEachFrame) {
  StageCache cache;
  Timings timings;
  Pipeline p(small_scene({"lighting.model=\"three_point\"", "lighting.light_distance=3"}), cache, timings);
  const glm::dvec3 far_point(5.0, 5.0, 60.0);
  for (const glm::dvec3& position : {glm::dvec3(0.0, 0.0, -20.0), glm::dvec3(2.0, -1.0, 5.0)}) {
    PinholeCameraParams cp = p.scene().camera.pinhole;
    cp.position = position;
    cp.look_at = position + glm::dvec3(0.0, 0.0, 10.0);
    const PinholeCamera camera(cp);
    const std::unique_ptr<Shader> shader = p.make_shader(camera, RenderPath::kMesh);
    const auto* phong = dynamic_cast<const PhongShader*>(shader.get());
    ASSERT_NE(phong, nullptr);
    ASSERT_EQ(phong->lights().size(), 3u);
    const glm::dvec3 key = light_position(*phong->lights()[0], far_point);
    const glm::dvec3 fill = light_position(*phong->lights()[1], far_point);
    EXPECT_NEAR(glm::length(key - position), 3.0, 1e-6);
    EXPECT_NEAR(glm::length((key + fill) / 2.0 - position), 0.0, 1e-6);
  }
}

TEST(LightingPipeline, ShadowLightSitsOnTheCenterlineAheadOfTheCamera) {
  StageCache cache;
  Timings timings;
  Pipeline p(small_scene({"shadows.enabled=true", "shadows.distance_ahead=15"}), cache, timings);
  const auto index = p.centerline_index();
  ASSERT_GT(index->length_mm(), 40.0);
  // A camera on the centerline looking along it: the light is 15 mm further along.
  const double s0 = 0.3 * index->length_mm();
  PinholeCameraParams cp = p.scene().camera.pinhole;
  cp.position = index->position_at(s0);
  cp.look_at = cp.position + 10.0 * index->tangent_at(s0);
  cp.up = glm::abs(index->tangent_at(s0).z) < 0.9 ? glm::dvec3(0, 0, 1) : glm::dvec3(1, 0, 0);
  const PinholeCamera camera(cp);
  const std::unique_ptr<Shader> shader = p.make_shader(camera, RenderPath::kMesh);
  const auto* phong = dynamic_cast<const PhongShader*>(shader.get());
  ASSERT_NE(phong, nullptr);
  ASSERT_EQ(phong->lights().size(), 1u);
  EXPECT_TRUE(phong->occlusion().shadows);
  const glm::dvec3 light = light_position(*phong->lights()[0], cp.position + glm::dvec3(30.0, 0.0, 0.0));
  EXPECT_NEAR(glm::length(light - index->position_at(s0 + 15.0)), 0.0, 1e-6);
  // Looking back down the centerline puts it behind the camera's arc length.
  cp.look_at = cp.position - 10.0 * index->tangent_at(s0);
  const PinholeCamera back(cp);
  const std::unique_ptr<Shader> reversed = p.make_shader(back, RenderPath::kMesh);
  const auto* phong_back = dynamic_cast<const PhongShader*>(reversed.get());
  const glm::dvec3 light_back = light_position(*phong_back->lights()[0], cp.position + glm::dvec3(30.0, 0.0, 0.0));
  EXPECT_NEAR(glm::length(light_back - index->position_at(s0 - 15.0)), 0.0, 1e-6);
}

TEST(LightingPipeline, BakedAoOnTheImplicitPathIsASceneErrorNamingTheKey) {
  StageCache cache;
  Timings timings;
  Pipeline p(small_scene({"ao.mode=\"baked\"", "render.path=\"implicit\""}), cache, timings);
  try {
    p.render();
    FAIL() << "expected SceneError";
  } catch (const SceneError& e) {
    EXPECT_NE(std::string(e.what()).find("ao.mode"), std::string::npos) << e.what();
  }
}

TEST(LightingScene, KeysParseAndBadValuesNameTheirPlace) {
  const Scene s = small_scene({"lighting.model=\"three_point\"", "lighting.light_distance=3", "lighting.rim.variant=\"r1\"",
                               "lighting.rim.strength=0.6", "lighting.back_light=\"point\"", "lighting.back_distance=9",
                               "lighting.back_intensity=0.5", "shadows.distance_ahead=12", "ao.sequence=\"halton\"",
                               "ao.cone_angle=60", "ao.compensate=true", "ao.distribution=\"cosine\""});
  EXPECT_EQ(s.lighting.model, LightingModel::kThreePoint);
  EXPECT_EQ(*s.lighting.light_distance_mm, 3.0);
  EXPECT_TRUE(s.lighting.rim.enabled);
  EXPECT_EQ(s.lighting.rim.variant, RimVariant::kRPrime);
  EXPECT_EQ(s.lighting.back_light, BackLight::kPoint);
  EXPECT_EQ(*s.lighting.back_distance_mm, 9.0);
  EXPECT_EQ(s.lighting.back_intensity, 0.5);
  EXPECT_FLOAT_EQ(s.lighting.rim.strength, 0.6f);
  EXPECT_TRUE(s.shadows.enabled);
  EXPECT_EQ(s.shadows.distance_ahead_mm, 12.0);
  EXPECT_TRUE(s.ao.enabled);
  EXPECT_EQ(s.ao.sequence, AoSequence::kHalton);
  EXPECT_EQ(s.ao.distribution, AoDistribution::kCosine);
  EXPECT_TRUE(s.ao.compensate);
  for (const char* bad : {"lighting.model=\"spot\"", "ao.samples=0", "ao.cone_angle=120", "ao.unit=\"cm\"",
                          "lighting.rim.variant=\"r3\"", "lighting.direction=[0,0,1]", "shadows.light=\"sun\"",
                          "ao.bogus=1", "lighting.back_share=0.2"}) {
    try {
      small_scene({bad});
      FAIL() << bad << " was accepted";
    } catch (const SceneError& e) {
      const std::string key = std::string(bad).substr(0, std::string(bad).find('='));
      EXPECT_NE(std::string(e.what()).find(key), std::string::npos) << bad << ": " << e.what();
    }
  }
}

TEST(LightingScene, EveryLightingShadowAndAoSceneFileParses) {
  for (const char* name : {"lighting_point", "lighting_directional", "lighting_tube", "lighting_three_point",
                           "lighting_rim_r", "lighting_rim_r1", "lighting_rim_r2", "lighting_rim_r2_printed", "shadows", "ao_4rays_10vox",
                           "ao_128rays_3vox", "ao_30mm", "ao_dome_compensated", "ao_baked"}) {
    const std::string file = concat(COLONRAY_SOURCE_DIR, "/scenes/", name, ".toml");
    const Scene s = load_scene(file);
    const bool lit = s.lighting.model != LightingModel::kViewForum || s.lighting.rim.enabled;
    EXPECT_TRUE(lit || s.shadows.enabled || s.ao.enabled) << name << " sets nothing of the lighting stages";
  }
  const Scene thesis = load_scene(concat(COLONRAY_SOURCE_DIR, "/scenes/ao_128rays_3vox.toml"));
  EXPECT_EQ(thesis.ao.samples, 128);
  EXPECT_EQ(thesis.ao.max_distance, 3.0);
  EXPECT_EQ(thesis.ao.unit, AoUnit::kVoxels);
}

}  // namespace
}  // namespace colonray
