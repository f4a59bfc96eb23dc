#include "src/pipeline/pipeline.h"

#include <gtest/gtest.h>

#include "src/core/errors.h"
#include "src/io/volume_io.h"
#include "tests/temp_dir.h"

namespace colonray {
namespace {

// A small phantom scene looking along the colon; renders fast.
Scene small_scene(const std::vector<std::string>& overrides = {}) {
  return parse_scene(R"(
[volume.phantom]
size = "small"
seed = 2
[camera]
position = [0.0, 0.0, -20.0]
look_at = [0.0, 0.0, 20.0]
width = 32
height = 32
)",
                     "pipeline-test.toml", ".", overrides);
}

TEST(Pipeline, RenderPullsOnlyTheStagesOfItsPath) {
  StageCache cache;
  Timings timings;
  Pipeline pipeline(small_scene(), cache, timings);
  const Film film = pipeline.render();
  EXPECT_EQ(film.width(), 32);
  EXPECT_EQ(cache.computed(stage::kVolume), 1);
  EXPECT_EQ(cache.computed(stage::kMarchingCubes), 1);
  EXPECT_EQ(cache.computed(stage::kMeshBuild), 1);
  EXPECT_EQ(cache.computed(stage::kBvh), 1);
  EXPECT_TRUE(film.channels().empty()) << "no AOV was asked for";
}

TEST(Pipeline, MeshExportNeverBuildsTheBvh) {
  StageCache cache;
  Timings timings;
  Pipeline pipeline(small_scene(), cache, timings);
  const auto mesh = pipeline.surface_mesh();
  EXPECT_GT(mesh->n_faces(), 1000u);
  EXPECT_EQ(cache.requested(stage::kBvh), 0);
  EXPECT_EQ(cache.computed(stage::kMeshBuild), 1);
}

TEST(Pipeline, ShadingAndCameraChangesReuseVolumeMeshAndBvh) {
  StageCache cache;
  Timings timings;
  Pipeline first(small_scene(), cache, timings);
  first.render();
  Pipeline second(small_scene({"camera.fov=40", "shading.ks=0.0", "output.aovs=[\"depth\"]"}), cache, timings);
  const Film film = second.render();
  EXPECT_EQ(cache.computed(stage::kVolume), 1);
  EXPECT_EQ(cache.computed(stage::kMarchingCubes), 1);
  EXPECT_EQ(cache.computed(stage::kBvh), 1);
  EXPECT_EQ(cache.requested(stage::kBvh), 2);
  EXPECT_GE(film.find_channel("depth"), 0);
  // A different iso-value is a different surface: marching cubes runs again, the
  // volume does not.
  Pipeline third(small_scene({"surface.iso=-500"}), cache, timings);
  third.surface_mesh();
  EXPECT_EQ(cache.computed(stage::kVolume), 1);
  EXPECT_EQ(cache.computed(stage::kMarchingCubes), 2);
}

TEST(Pipeline, FileVolumeNeverRunsThePhantomAndTruthIsAbsent) {
  TempDir dir;
  VolumeGeometry g;
  g.dims = {24, 24, 24};
  Volume v(g, -1000.0f);
  for (int k = 8; k < 16; ++k)
    for (int j = 8; j < 16; ++j)
      for (int i = 8; i < 16; ++i) v.at(i, j, k) = 40.0f;
  write_volume(v, dir.path() / "cube.json");
  const Scene scene = parse_scene(R"(
[volume]
path = "cube.json"
[camera]
position = [2.0, 3.0, 1.0]
look_at = [12.0, 12.0, 12.0]
width = 16
height = 16
)",
                                  "file-scene.toml", dir.path());
  StageCache cache;
  Timings timings;
  Pipeline pipeline(scene, cache, timings);
  EXPECT_EQ(pipeline.phantom_truth(), nullptr);
  const Film film = pipeline.render();
  EXPECT_EQ(cache.computed(stage::kVolume), 1);
  // The cube is in front of the camera: the centre pixel hits it.
  Pipeline with_depth(parse_scene(R"(
[volume]
path = "cube.json"
[camera]
position = [2.0, 3.0, 1.0]
look_at = [12.0, 12.0, 12.0]
width = 16
height = 16
[output]
aovs = ["depth"]
)",
                                  "file-scene.toml", dir.path()),
                      cache, timings);
  const Film depth = with_depth.render();
  const float d = depth.channel(depth.find_channel("depth")).data[depth.pixel_index(8, 8)];
  EXPECT_TRUE(std::isfinite(d));
  EXPECT_EQ(cache.computed(stage::kVolume), 1) << "the same file is read once";
}

TEST(Pipeline, MissingVolumeFileIsAnIoErrorNamingIt) {
  const Scene scene = parse_scene("[volume]\npath = \"nope.nii.gz\"\n[camera]\nposition=[0,0,0]\nlook_at=[0,0,1]\n",
                                  "s.toml", "/nonexistent");
  StageCache cache;
  Timings timings;
  Pipeline pipeline(scene, cache, timings);
  try {
    pipeline.render();
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("nope.nii.gz"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace colonray

namespace colonray {
namespace {

TEST(Pipeline, ImplicitPathNeedsNoMeshAndNoBvh) {
  StageCache cache;
  Timings timings;
  Pipeline pipeline(small_scene({"render.path=\"implicit\"", "implicit.mode=\"isvr\""}), cache, timings);
  const Film film = pipeline.render();
  EXPECT_EQ(cache.computed(stage::kVolume), 1);
  EXPECT_EQ(cache.computed(stage::kBricks), 1);
  EXPECT_EQ(cache.requested(stage::kMarchingCubes), 0);
  EXPECT_EQ(cache.requested(stage::kMeshBuild), 0);
  EXPECT_EQ(cache.requested(stage::kBvh), 0);
  // Both paths see the same colon: the centre pixels agree closely in depth.
  Pipeline implicit_depth(small_scene({"render.path=\"implicit\"", "output.aovs=[\"depth\"]"}), cache, timings);
  Pipeline mesh_depth(small_scene({"output.aovs=[\"depth\"]"}), cache, timings);
  const Film a = implicit_depth.render();
  const Film b = mesh_depth.render();
  const int ca = a.find_channel("depth"), cb = b.find_channel("depth");
  int both = 0, far_apart = 0;
  for (std::size_t p = 0; p < a.pixel_count(); ++p) {
    const float da = a.channel(ca).data[p], db = b.channel(cb).data[p];
    if (std::isfinite(da) && std::isfinite(db)) {
      ++both;
      // Only fold silhouettes, where one path grazes past what the other hits, differ
      // by more than a fraction of a voxel.
      far_apart += std::abs(static_cast<double>(da) - db) > 0.5 ? 1 : 0;
    }
  }
  EXPECT_GT(both, 900);
  EXPECT_LE(far_apart, both / 50) << far_apart << " of " << both << " pixels differ by more than 0.5 mm";
}

}  // namespace
}  // namespace colonray
