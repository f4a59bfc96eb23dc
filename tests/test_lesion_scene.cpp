// The lesion scene keys ([lesions], surface.source, the dilation and contrast shading
// models) and the lesion shader.
#include <memory>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "render/lesion_shader.h"
#include "render/lights.h"
#include "src/core/errors.h"
#include "src/scene/scene.h"

namespace colonray {
namespace {

Scene parse(const std::string& extra, const std::vector<std::string>& sets = {}) {
  return parse_scene("[volume.phantom]\nsize = \"small\"\n" + extra, "lesion-test.toml", ".", sets);
}

void expect_scene_error(const std::string& extra, const std::string& part) {
  try {
    parse(extra);
    ADD_FAILURE() << "accepted: " << extra;
  } catch (const SceneError& e) {
    EXPECT_NE(std::string(e.what()).find(part), std::string::npos) << e.what();
  }
}

TEST(LesionScene, DefaultsAreTheThesisCatalogue) {
  const Scene s = parse("");
  EXPECT_EQ(s.surface.source, SurfaceSource::kOriginal);
  const LesionSpec& l = s.lesions;
  // The wall by distance: the thesis's six dilations of 0.78 mm, 4.69 mm deep.
  EXPECT_EQ(l.masks.metric, WallMetric::kDistance);
  EXPECT_DOUBLE_EQ(l.masks.depth_mm, 6.0 * 0.78125);
  EXPECT_DOUBLE_EQ(l.masks.layer_mm, 0.78125);
  EXPECT_FLOAT_EQ(l.masks.lumen_threshold_hu, -650.0f);
  EXPECT_TRUE(l.dilation.filter_wall);
  EXPECT_EQ(l.dilation.filter.kind, MaskedFilterKind::kMean);
  // The thesis's 5 x 5 x 5 mean and σ 2 voxels at its 0.78 mm.
  EXPECT_DOUBLE_EQ(l.dilation.filter.width_mm, 5.0 * 0.78125);
  EXPECT_DOUBLE_EQ(l.dilation.filter.sigma_mm, 2.0 * 0.78125);
  EXPECT_FLOAT_EQ(l.dilation.threshold_hu, 100.0f);
  // The per-seed Gaussian: the thesis's 9 x 9 x 9 voxels and σ 2.3 voxels at its 0.78 mm,
  // the same σ as the contrast-weighted one.
  EXPECT_DOUBLE_EQ(l.dilation.splat.box_mm, 9.0 * 0.78125);
  EXPECT_DOUBLE_EQ(l.dilation.splat.sigma_mm, 2.3 * 0.78125);
  EXPECT_DOUBLE_EQ(l.dilation.contrast.sigma_mm, 2.3 * 0.78125);
  EXPECT_DOUBLE_EQ(l.dilation.splat.peak_hu, 450.0);
  EXPECT_FLOAT_EQ(l.clusters.threshold_hu, 100.0f);
  // The thesis's 6 dilations and 20-100 voxels at its 0.78 x 0.78 x 0.9 mm; large ones kept.
  EXPECT_DOUBLE_EQ(l.clusters.wall_depth_mm, 6.0 * 0.78125);
  EXPECT_NEAR(l.clusters.min_volume_mm3, 20.0 * 0.78125 * 0.78125 * 0.9, 1e-12);
  EXPECT_NEAR(l.clusters.max_volume_mm3, 100.0 * 0.78125 * 0.78125 * 0.9, 1e-12);
  EXPECT_TRUE(l.clusters.keep_large);
  EXPECT_EQ(l.clusters.connectivity, Connectivity::k26);
  EXPECT_DOUBLE_EQ(l.clusters.floor_bright_sigmas, 2.5);
}

TEST(LesionScene, EveryKeyIsRead) {
  const Scene s = parse(R"(
[surface]
iso = -600.0
source = "dilated_clusters"
[lesions]
wall_depth = 6.0
wall_layer_thickness = 0.5
exclude_border_air = false
filter = "gaussian"
filter_width_mm = 5.0
filter_sigma_mm = 1.5
threshold = 80.0
dilation = "per_seed"
gaussian_box_mm = 8.5
gaussian_sigma_mm = 2.5
gaussian_peak = 300.0
cluster_threshold = 120.0
cluster_depth = 3.0
cluster_min_volume = 5.0
cluster_max_volume = 100.0
cluster_ceiling = 400.0
cluster_bright_sigmas = 3.0
keep_large = true
cluster_connectivity = 6
contrast_radius = 3.0
displacement_max = 6.0
gravity = [0.0, -1.0, 0.0]
min_score = 0.4
[shading]
model = "contrast"
contrast_strength = 0.5
contrast_hu = [150.0, 600.0]
)");
  EXPECT_EQ(s.surface.source, SurfaceSource::kDilatedClusters);
  const LesionSpec& l = s.lesions;
  EXPECT_FLOAT_EQ(l.masks.lumen_threshold_hu, -600.0f) << "the wall masks follow surface.iso";
  EXPECT_DOUBLE_EQ(l.masks.depth_mm, 6.0);
  EXPECT_DOUBLE_EQ(l.masks.layer_mm, 0.5);
  EXPECT_FALSE(l.masks.exclude_border_air);
  EXPECT_EQ(l.dilation.filter.kind, MaskedFilterKind::kGaussian);
  EXPECT_DOUBLE_EQ(l.dilation.filter.width_mm, 5.0);
  EXPECT_DOUBLE_EQ(l.dilation.filter.sigma_mm, 1.5);
  EXPECT_FLOAT_EQ(l.dilation.threshold_hu, 80.0f);
  EXPECT_DOUBLE_EQ(l.dilation.splat.box_mm, 8.5);
  EXPECT_DOUBLE_EQ(l.dilation.splat.sigma_mm, 2.5);
  EXPECT_DOUBLE_EQ(l.dilation.contrast.sigma_mm, 2.3 * 0.78125) << "the σ key sets the dilation in use";
  EXPECT_DOUBLE_EQ(l.dilation.splat.peak_hu, 300.0);
  EXPECT_FLOAT_EQ(l.clusters.threshold_hu, 120.0f);
  EXPECT_DOUBLE_EQ(l.clusters.wall_depth_mm, 3.0);
  EXPECT_DOUBLE_EQ(l.clusters.min_volume_mm3, 5.0);
  EXPECT_DOUBLE_EQ(l.clusters.max_volume_mm3, 100.0);
  EXPECT_DOUBLE_EQ(l.clusters.ceiling_mm3, 400.0);
  EXPECT_DOUBLE_EQ(l.clusters.floor_bright_sigmas, 3.0);
  EXPECT_TRUE(l.clusters.keep_large);
  EXPECT_EQ(l.clusters.connectivity, Connectivity::k6);
  EXPECT_DOUBLE_EQ(l.contrast_radius_mm, 3.0);
  EXPECT_DOUBLE_EQ(l.displacement.max_distance_mm, 6.0);
  EXPECT_EQ(l.gravity, glm::dvec3(0.0, -1.0, 0.0));
  const CandidateParams c = l.candidate_params(-600.0f);
  EXPECT_EQ(c.elevation.gravity, glm::dvec3(0.0, -1.0, 0.0));
  EXPECT_DOUBLE_EQ(c.min_score, 0.4);
  EXPECT_DOUBLE_EQ(c.clusters.max_volume_mm3, 100.0);
  EXPECT_EQ(s.shading.lesion.coloring, LesionColoring::kContrast);
  EXPECT_FLOAT_EQ(s.shading.lesion.contrast_strength, 0.5f);
  EXPECT_DOUBLE_EQ(s.shading.lesion.contrast_hu_min, 150.0);
  EXPECT_DOUBLE_EQ(s.shading.lesion.contrast_hu_max, 600.0);
  const Scene prone = parse_scene("[volume.phantom]\nsize = \"small\"\nposition = \"prone\"\n", "p.toml", ".");
  EXPECT_EQ(prone.lesions.gravity, glm::dvec3(0.0, -1.0, 0.0)) << "gravity follows the phantom's position";
  const Scene none = parse("[lesions]\nfilter = \"none\"\n");
  EXPECT_FALSE(none.lesions.dilation.filter_wall);
  const Scene steps = parse("[lesions]\nwall_metric = \"voxel_steps\"\nwall_layers = 8\n");
  EXPECT_EQ(steps.lesions.masks.metric, WallMetric::kVoxelSteps);
  EXPECT_EQ(steps.lesions.masks.layers, 8);
}

TEST(LesionScene, BadValuesNameTheKeyAndLine) {
  expect_scene_error("[lesions]\nfilter_size = 5\n", "lesion-test.toml:4:15: lesions.filter_size");
  expect_scene_error("[lesions]\nfilter_size = 5\n", "use lesions.filter_width_mm");
  expect_scene_error("[lesions]\nfilter_width_mm = 0.0\n", "lesions.filter_width_mm");
  expect_scene_error("[lesions]\nwall_layers = 6\n", "lesions.wall_depth and lesions.wall_layer_thickness (mm)");
  expect_scene_error("[lesions]\nwall_metric = \"voxel_steps\"\nwall_depth = 4.0\n", "lesions.wall_depth");
  expect_scene_error("[lesions]\nwall_depth = 100.0\nwall_layer_thickness = 0.1\n", "more than 255 layers");
  // The per-seed Gaussian's voxel keys name their physical replacements, in either mode.
  expect_scene_error("[lesions]\ndilation = \"per_seed\"\ngaussian_size = 9\n",
                     "lesion-test.toml:5:17: lesions.gaussian_size");
  expect_scene_error("[lesions]\ndilation = \"per_seed\"\ngaussian_size = 9\n", "use lesions.gaussian_box_mm");
  expect_scene_error("[lesions]\ngaussian_sigma = 2.3\n", "lesions.gaussian_sigma_mm (mm)");
  expect_scene_error("[lesions]\ndilation = \"per_seed\"\ngaussian_box_mm = 0.0\n", "lesions.gaussian_box_mm");
  expect_scene_error("[lesions]\ndilation = \"per_seed\"\ngaussian_sigma_mm = 0.0\n", "lesions.gaussian_sigma_mm");
  expect_scene_error("[lesions]\ngaussian_box_mm = 7.0\n", "applies only to lesions.dilation = \"per_seed\"");
  expect_scene_error("[lesions]\ndilation = \"per_seed\"\ngaussian_gain = 7.0\n",
                     "applies only to lesions.dilation = \"contrast\"");
  expect_scene_error("[lesions]\nfilter = \"median\"\n", "lesions.filter");
  expect_scene_error("[lesions]\nfilter_sigma_mm = 2.0\n", "applies only to lesions.filter = \"gaussian\"");
  expect_scene_error("[lesions]\ncluster_min_volume = 50\ncluster_max_volume = 40\n", "lesions.cluster_max_volume");
  expect_scene_error("[lesions]\ncluster_max_volume = 500\ncluster_ceiling = 400\n", "lesions.cluster_ceiling");
  expect_scene_error("[lesions]\ncluster_min_voxels = 20\n", "sizes are physical now");
  expect_scene_error("[lesions]\ncluster_connectivity = 18\n", "expected 6 or 26");
  expect_scene_error("[lesions]\ngravity = [0.0, 0.0, 0.0]\n", "lesions.gravity");
  expect_scene_error("[lesions]\nmin_score = 1.5\n", "lesions.min_score");
  expect_scene_error("[lesions]\nthreshhold = 100.0\n", "threshhold");
  expect_scene_error("[surface]\nsource = \"dilated\"\n", "surface.source");
  expect_scene_error("[shading]\ndilation_max = 2.0\n", "applies only to shading.model = \"dilation\"");
  expect_scene_error("[shading]\nmodel = \"dilation\"\ncontrast_strength = 0.5\n",
                     "applies only to shading.model = \"contrast\"");
  expect_scene_error("[shading]\nmodel = \"contrast\"\ncontrast_hu = [500.0, 100.0]\n", "shading.contrast_hu");
  try {
    parse("", {"lesions.keep_large=3"});
    ADD_FAILURE() << "accepted keep_large=3";
  } catch (const SceneError& e) {
    EXPECT_NE(std::string(e.what()).find("--set lesions.keep_large=3"), std::string::npos) << e.what();
  }
}

TEST(LesionScene, TheLesionScenesOfTheRepositoryParse) {
  const std::string dir = std::string(COLONRAY_SOURCE_DIR) + "/scenes/";
  const Scene d = load_scene(dir + "lesion_dilation.toml");
  EXPECT_EQ(d.surface.source, SurfaceSource::kDilatedLesions);
  EXPECT_EQ(d.shading.model, ShadingModel::kDilation);
  const Scene c = load_scene(dir + "contrast_clusters.toml");
  EXPECT_EQ(c.surface.source, SurfaceSource::kDilatedClusters);
  EXPECT_EQ(c.shading.model, ShadingModel::kContrast);
  EXPECT_FALSE(c.lesions.clusters.keep_large);
  const Scene k = load_scene(dir + "contrast_clusters_keep_large.toml");
  EXPECT_TRUE(k.lesions.clusters.keep_large);
  EXPECT_EQ(k.shading.model, ShadingModel::kContrast);
}

// ---- the shader ------------------------------------------------------------------------

PhongParams test_phong() {
  PhongParams p;
  p.wall_color = {0.8f, 0.55f, 0.5f};
  p.ambient_light = {0.2f, 0.15f, 0.05f};
  p.ka = glm::vec3(1.0f);
  p.kd = glm::vec3(0.7f);
  p.ks = glm::vec3(0.3f, 0.25f, 0.2f);
  p.shininess = 16.0;
  return p;
}

std::vector<std::shared_ptr<const Light>> test_lights() {
  DirectionalLightParams d;
  d.direction = glm::dvec3(0.3, -0.2, -1.0);
  d.intensity = glm::vec3(1.0f, 0.9f, 0.8f);
  return {std::make_shared<DirectionalLight>(d)};
}

void expect_near(const glm::vec3& got, const glm::vec3& want, const std::string& what) {
  for (int c = 0; c < 3; ++c) EXPECT_NEAR(got[c], want[c], 2e-6f) << what << " channel " << c;
}

TEST(LesionShader, DilationColouringIsPhongWithTheMappedWallColour) {
  const LesionShaderParams params;  // dilation, 0..4 mm
  const LesionShader shader(params, test_phong(), test_lights());
  EXPECT_EQ(shader.required_attributes(), AttributeMask{Attribute::kDisplacement});
  const Colormap map = displacement_colormap(4.0);
  const glm::vec3 wall = test_phong().wall_color;
  Ray ray;
  ray.direction = {0.0, 0.0, 1.0};
  SurfaceHit hit;
  hit.hit = true;
  hit.normal = hit.geometric_normal = {0.2, 0.1, -1.0};
  hit.normal = glm::normalize(hit.normal);
  for (const float d : {0.0f, 0.1f, 0.2f, 0.4f, 1.0f, 4.0f, 9.0f}) {
    hit.attributes.set(Attribute::kDisplacement, d);
    // Undisplaced: the wall; from a tenth of the range on: the map; between: the mix.
    const float w = std::min(1.0f, d / 0.4f);
    const glm::vec3 want = d == 0.0f ? wall : glm::mix(wall, map.linear_rgb(d), w);
    expect_near(shader.surface_color(hit.attributes), want, concat("displacement ", d));
    PhongParams p = test_phong();
    p.wall_color = want;
    const ShadingPoint point{ray, hit, ray.direction, 0, 0};
    expect_near(shader.shade(point, {}), PhongShader(p, test_lights()).shade(point, {}), concat("shade ", d));
  }
  // The map runs light (small rise) to dark (large): luminance falls.
  const auto lum = [](const glm::vec3& c) { return 0.2126f * c.r + 0.7152f * c.g + 0.0722f * c.b; };
  EXPECT_GT(lum(map.linear_rgb(0.0)), lum(map.linear_rgb(2.0)));
  EXPECT_GT(lum(map.linear_rgb(2.0)), lum(map.linear_rgb(4.0)));
  const std::vector<LegendTick> ticks = shader.legend_ticks();
  ASSERT_EQ(ticks.size(), 5u);
  EXPECT_EQ(ticks.back().label, "4 mm");
}

TEST(LesionShader, ContrastColouringTintsOnlyLabelledHits) {
  LesionShaderParams params;
  params.coloring = LesionColoring::kContrast;
  const LesionShader shader(params, test_phong(), test_lights());
  EXPECT_EQ(shader.required_attributes(),
            (AttributeMask{Attribute::kContrast, Attribute::kContrastPeak}));
  AttributeSet a;
  a.set(Attribute::kContrast, 0.0f);
  a.set(Attribute::kContrastPeak, 0.0f);
  expect_near(shader.surface_color(a), test_phong().wall_color, "no cluster");
  a.set(Attribute::kContrast, 3.0f);
  a.set(Attribute::kContrastPeak, 300.0f);
  expect_near(shader.surface_color(a),
              glm::mix(test_phong().wall_color, contrast_colormap().linear_rgb(300.0), 0.85f), "cluster 3");
  EXPECT_EQ(shader.legend_ticks().front().label, "100 HU");
  AttributeSet missing;
  EXPECT_THROW(shader.surface_color(missing), InternalError);
}

TEST(LesionShader, RejectsBadParameters) {
  LesionShaderParams p;
  p.dilation_max_mm = 0.0;
  EXPECT_THROW(LesionShader(p, test_phong(), test_lights()), InvalidInput);
  p = {};
  p.contrast_strength = 1.5f;
  EXPECT_THROW(LesionShader(p, test_phong(), test_lights()), InvalidInput);
  p = {};
  p.coloring = LesionColoring::kContrast;
  p.contrast_hu_min = 500.0;
  p.contrast_hu_max = 100.0;
  EXPECT_THROW(LesionShader(p, test_phong(), test_lights()), InvalidInput);
  EXPECT_THROW(displacement_colormap(-1.0), InvalidInput);
}

}  // namespace
}  // namespace colonray
