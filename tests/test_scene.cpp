#include "src/scene/scene.h"

#include <filesystem>
#include <fstream>
#include <string>

#include <gtest/gtest.h>

#include "src/core/errors.h"
#include "tests/temp_dir.h"

namespace colonray {
namespace {

namespace fs = std::filesystem;

constexpr const char* kMinimal = R"(
[volume.phantom]
size = "small"
seed = 3

[camera]
position = [1.0, 2.0, 3.0]
look_at = [1.0, 2.0, 13.0]
)";

// The SceneError message for `text` parsed as "test.toml" (empty if it parses).
std::string error_for(const std::string& text, const std::vector<std::string>& overrides = {}) {
  try {
    parse_scene(text, "test.toml", ".", overrides);
  } catch (const SceneError& e) {
    return e.what();
  }
  return "";
}

TEST(Scene, MinimalSceneGetsDefaults) {
  const Scene s = parse_scene(kMinimal, "test.toml", "/data/scenes");
  ASSERT_TRUE(s.volume.phantom.has_value());
  EXPECT_EQ(s.volume.phantom->size, PhantomSize::kSmall);
  EXPECT_EQ(s.volume.phantom->seed, 3u);
  EXPECT_EQ(s.surface.iso, -650.0f);
  EXPECT_EQ(s.camera.pinhole.position, glm::dvec3(1, 2, 3));
  EXPECT_DOUBLE_EQ(s.camera.pinhole.fov_degrees, PinholeCameraParams{}.fov_degrees);
  EXPECT_EQ(s.render.path, RenderPath::kMesh);
  EXPECT_EQ(s.shading.model, ShadingModel::kViewForum);
  EXPECT_TRUE(s.output.aovs.empty());
  EXPECT_EQ(s.where("camera.position").str(), "test.toml:7:12");
  EXPECT_EQ(s.where("camera.fov").str(), "test.toml");  // kept its default
}

TEST(Scene, RelativeVolumePathResolvesAgainstTheSceneFolder) {
  const Scene s = parse_scene(
      "[volume]\npath = \"ct/scan.json\"\n[camera]\nposition = [0,0,0]\nlook_at = [0,0,1]\n", "a.toml",
      "/data/scenes");
  EXPECT_EQ(s.volume.path, fs::path("/data/scenes/ct/scan.json"));
  const Scene abs = parse_scene(
      "[volume]\npath = \"/abs/scan.json\"\n[camera]\nposition = [0,0,0]\nlook_at = [0,0,1]\n", "a.toml",
      "/data/scenes");
  EXPECT_EQ(abs.volume.path, fs::path("/abs/scan.json"));
}

TEST(Scene, ErrorsNameFileLineAndKey) {
  const std::string base = kMinimal;
  // unknown key
  std::string e = error_for(base + "fovv = 40\n");
  EXPECT_NE(e.find("test.toml:9:1: unknown key camera.fovv"), std::string::npos) << e;
  // wrong type
  e = error_for(base + "fov = \"wide\"\n");
  EXPECT_NE(e.find("test.toml:9:7: camera.fov: expected a number in (0, 180), got a string"), std::string::npos) << e;
  // out of range
  e = error_for(base + "fov = 200\n");
  EXPECT_NE(e.find("test.toml:9:7: camera.fov: expected a number in (0, 180), got 200"), std::string::npos) << e;
  e = error_for(base + "width = 0\n");
  EXPECT_NE(e.find("camera.width: expected an integer in [1, 16384], got 0"), std::string::npos) << e;
  e = error_for(base + "width = 12.5\n");
  EXPECT_NE(e.find("camera.width: expected an integer"), std::string::npos) << e;
  e = error_for(base + "up = [0, 0]\n");
  EXPECT_NE(e.find("camera.up: expected an array of 3 numbers, got 2"), std::string::npos) << e;
  e = error_for(base + "up = [0, 0, 1]\n");  // parallel to the view direction
  EXPECT_NE(e.find("camera.up: must not be zero or parallel"), std::string::npos) << e;
  // unknown section
  e = error_for(base + "[lights]\n");
  EXPECT_NE(e.find("test.toml:9:2: unknown key lights"), std::string::npos) << e;
  // bad enum value
  e = error_for(base + "[render]\npath = \"gpu\"\n");
  EXPECT_NE(e.find("test.toml:10:8: render.path: expected one of \"mesh\" or \"implicit\", got \"gpu\""),
            std::string::npos)
      << e;
  e = error_for(base + "[output]\naovs = [\"depth\", \"albedo\"]\n");
  EXPECT_NE(e.find("output.aovs: \"albedo\" is not one of"), std::string::npos) << e;
  // syntax error
  e = error_for("[camera\n");
  EXPECT_NE(e.find("test.toml:1:"), std::string::npos) << e;
  // a mistyped nested phantom key
  e = error_for(std::string(kMinimal).replace(std::string(kMinimal).find("seed = 3"), 8, "seed = -3"));
  EXPECT_NE(e.find("volume.phantom.seed: expected an integer in [0,"), std::string::npos) << e;
}

TEST(Scene, MissingRequiredPartsAreNamed) {
  EXPECT_NE(error_for("[camera]\nposition=[0,0,0]\nlook_at=[0,0,1]\n").find("[volume] is required"), std::string::npos);
  EXPECT_NE(error_for("[volume.phantom]\n[camera]\nposition=[0,0,0]\n").find("camera.look_at is required"),
            std::string::npos);
  EXPECT_NE(error_for("[volume]\npath=\"a\"\nphantom={}\n[camera]\nposition=[0,0,0]\nlook_at=[0,0,1]\n")
                .find("exactly one of volume.path or volume.phantom"),
            std::string::npos);
  EXPECT_NE(error_for("[volume.phantom]\n[camera]\nposition=[0,0,0]\nlook_at=[0,0,0]\n")
                .find("camera.look_at: must differ"),
            std::string::npos);
}

TEST(Scene, OverridesApplyInOrderAndNameThemselves) {
  const Scene s = parse_scene(kMinimal, "test.toml", ".",
                              {"camera.fov=45", "output.image=out/x.png", "camera.fov=30",
                               "volume.phantom.size=default", "output.aovs=[\"depth\",\"normal\"]"});
  EXPECT_DOUBLE_EQ(s.camera.pinhole.fov_degrees, 30.0);
  EXPECT_EQ(s.output.image, fs::path("out/x.png"));
  EXPECT_EQ(s.volume.phantom->size, PhantomSize::kDefault);
  EXPECT_EQ(s.output.aovs, (std::vector<std::string>{"depth", "normal"}));
  EXPECT_EQ(s.where("camera.fov").str(), "--set camera.fov=30");

  std::string e = error_for(kMinimal, {"camera.fov=500"});
  EXPECT_NE(e.find("--set camera.fov=500: camera.fov: expected a number in (0, 180), got 500"), std::string::npos) << e;
  e = error_for(kMinimal, {"camera.bogus=1"});
  EXPECT_NE(e.find("--set camera.bogus=1: unknown key camera.bogus"), std::string::npos) << e;
  e = error_for(kMinimal, {"novalue"});
  EXPECT_NE(e.find("--set novalue: expected section.key=value"), std::string::npos) << e;
  e = error_for(kMinimal, {"camera.position.x=1"});
  EXPECT_NE(e.find("position is not a table"), std::string::npos) << e;
}

TEST(Scene, LoadSceneReadsFilesAndNamesMissingOnes) {
  TempDir dir;
  const fs::path file = dir.path() / "s.toml";
  std::ofstream(file) << kMinimal;
  const Scene s = load_scene(file);
  EXPECT_EQ(s.name, file.string());
  EXPECT_EQ(s.directory, dir.path());
  try {
    load_scene(dir.path() / "missing.toml");
    FAIL();
  } catch (const IoError& e) {
    EXPECT_NE(std::string(e.what()).find("missing.toml"), std::string::npos);
  }
}

TEST(Scene, DefaultSceneIsTheFileInScenes) {
  const char* source_dir = COLONRAY_SOURCE_DIR;
  const Scene built_in = default_scene();
  const Scene file = load_scene(fs::path(source_dir) / "scenes/default.toml");
  EXPECT_EQ(built_in.name, "<built-in default scene>");
  EXPECT_EQ(built_in.camera.pinhole.position, file.camera.pinhole.position);
  EXPECT_EQ(built_in.camera.pinhole.look_at, file.camera.pinhole.look_at);
  EXPECT_EQ(built_in.volume.phantom->size, PhantomSize::kDefault);
  EXPECT_EQ(built_in.output.image, fs::path("out/default.png"));
}

// Every scene shipped in scenes/ parses (unknown keys, wrong types and ranges are errors).
TEST(Scene, EveryShippedSceneParses) {
  const fs::path dir = fs::path(COLONRAY_SOURCE_DIR) / "scenes";
  int count = 0;
  for (const fs::directory_entry& entry : fs::directory_iterator(dir)) {
    if (entry.path().extension() != ".toml") continue;
    SCOPED_TRACE(entry.path().string());
    EXPECT_NO_THROW(load_scene(entry.path()));
    ++count;
  }
  EXPECT_GE(count, 4);
}

}  // namespace
}  // namespace colonray
