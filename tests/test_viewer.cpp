// The viewer's model (src/viewer) without a browser: controls generated from
// the scene reference, view requests and their limits, bookmarks that reproduce the
// frame, cancellation, and the folder rule of the file routes. The page itself is
// tested in a real browser (tests/browser/viewer_test.py).
#include <atomic>
#include <fstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "ball_scene.h"
#include "render/cancellable_shader.h"
#include "src/core/errors.h"
#include "src/pipeline/pipeline.h"
#include "src/scene/scene_text.h"
#include "src/viewer/view_server.h"
#include "src/viewer/view_session.h"
#include "temp_dir.h"

namespace colonray {
namespace {

using nlohmann::json;
using viewer::Control;

const Control* find(const std::vector<Control>& controls, const std::string& section, const std::string& key) {
  for (const Control& c : controls) {
    if (c.section == section && c.key == key) return &c;
  }
  return nullptr;
}

TEST(ViewerControls, EveryShadingModelOfTheReferenceIsAChoiceAndRenders) {
  const std::vector<Control> controls = viewer::controls_from_reference(viewer::scene_reference_text());
  const Control* model = find(controls, "shading", "model");
  ASSERT_NE(model, nullptr);
  EXPECT_EQ(model->kind, "enum");
  const std::vector<std::string> expected = {"viewforum", "curvature", "dilation", "contrast", "threshold_projection",
                                             "transparency", "transparency_color", "wall_thickness"};
  EXPECT_EQ(model->choices, expected);
  // Every choice is a model the scene reader accepts.
  for (const std::string& m : model->choices) {
    EXPECT_NO_THROW(default_scene({concat("shading.model=\"", m, "\"")})) << m;
  }
  const Control* lighting = find(controls, "lighting", "model");
  ASSERT_NE(lighting, nullptr);
  EXPECT_EQ(lighting->choices.size(), 5u);
  const Control* samples = find(controls, "ao", "samples");
  ASSERT_NE(samples, nullptr);
  EXPECT_EQ(samples->kind, "integer");
  EXPECT_EQ(samples->default_text, "16");
  const Control* ks = find(controls, "shading", "ks");  // one row of three keys
  ASSERT_NE(ks, nullptr);
  EXPECT_EQ(ks->default_text, "0.25");
  EXPECT_NE(find(controls, "transparency", "step"), nullptr);
  EXPECT_NE(find(controls, "shadows", "enabled"), nullptr);
  EXPECT_EQ(find(controls, "volume", "path"), nullptr);  // files are not the page's to set
  EXPECT_EQ(find(controls, "candidates", "path"), nullptr);
  EXPECT_EQ(find(controls, "camera", "position"), nullptr);  // the camera moves by mouse and keys
}

TEST(ViewerControls, AReferenceWithoutTheShadingTableIsAnInternalError) {
  EXPECT_THROW(viewer::controls_from_reference("# nothing\n"), InternalError);
}

json free_camera() {
  return json{{"mode", "free"}, {"position", {0.2, -0.3, 0.1}}, {"forward", {1.0, 0.3, 0.2}}, {"up", {0.0, -1.0, 0.0}}};
}

TEST(ViewerRequest, RefusesFileKeysMalformedValuesAndTooMuch) {
  EXPECT_NO_THROW(viewer::parse_view_request(json{{"camera", free_camera()}}));
  EXPECT_THROW(viewer::parse_view_request(json{{"camera", free_camera()}, {"sets", {{"volume.path", "\"/etc\""}}}}),
               InvalidInput);
  EXPECT_THROW(viewer::parse_view_request(json{{"camera", free_camera()}, {"sets", {{"output.image", "\"x.png\""}}}}),
               InvalidInput);
  EXPECT_THROW(viewer::parse_view_request(json{{"camera", free_camera()}, {"sets", {{"ao", "1"}}}}), InvalidInput);
  EXPECT_THROW(viewer::parse_view_request(json{{"camera", free_camera()}, {"sets", {{"ao.samples", 4}}}}),
               InvalidInput);
  EXPECT_THROW(viewer::parse_view_request(json{{"camera", free_camera()}, {"mode", "sideways"}}), InvalidInput);
  EXPECT_THROW(viewer::parse_view_request(json{{"sets", json::object()}}), InvalidInput);  // no camera
  json many = json::object();
  for (std::size_t i = 0; i <= viewer::kMaxSets; ++i) many[concat("shading.k", i)] = "1";
  EXPECT_THROW(viewer::parse_view_request(json{{"camera", free_camera()}, {"sets", many}}), InvalidInput);
  json camera = free_camera();
  camera["position"] = {0.0, 1.0};
  EXPECT_THROW(viewer::parse_view_request(json{{"camera", camera}}), InvalidInput);
}

class ViewerBall : public ::testing::Test {
 protected:
  void SetUp() override {
    volume_ = write_ball(dir_.path());
    std::ofstream(dir_.path() / "ball.toml") << "[volume]\npath = \"ball.nrrd\"\n"
                                             << ball_scene(volume_).substr(ball_scene(volume_).find("[surface]"));
    viewer::ViewOptions o;
    o.scene_file = dir_.path() / "ball.toml";
    session_ = std::make_unique<viewer::ViewSession>(o);
  }
  viewer::ViewRequest request(const json& sets = json::object()) {
    return viewer::parse_view_request(json{{"camera", free_camera()}, {"sets", sets}});
  }
  TempDir dir_;
  std::filesystem::path volume_;
  std::unique_ptr<viewer::ViewSession> session_;
};

TEST_F(ViewerBall, BadValuesGiveTheSceneReadersMessage) {
  try {
    session_->view_text(request({{"ao.samples", "0"}}));
    FAIL() << "ao.samples = 0 was accepted";
  } catch (const SceneError& e) {
    // Named as the reader names a --set override, not as a line of generated text.
    EXPECT_NE(std::string(e.what()).find("--set ao.samples=0"), std::string::npos) << e.what();
  }
  EXPECT_THROW(session_->view_text(request({{"shading.model", "\"nonesuch\""}})), SceneError);
  EXPECT_THROW(session_->view_text(request({{"shading.nonesuch", "1"}})), SceneError);
  EXPECT_THROW(session_->view_text(request({{"camera.width", "4096"}})), InvalidInput);  // the viewer's own cap
}

TEST_F(ViewerBall, ProgressiveLevelsEndWithTheViewAndItsBookmarkRendersTheSame) {
  const viewer::ViewRequest r = request({{"ao.samples", "20"}, {"ao.max_distance", "5.0"}});
  std::vector<viewer::FrameMessage> frames;
  std::atomic<bool> cancel{false};
  session_->render(r, cancel, [&](const viewer::FrameMessage& m) {
    frames.push_back(m);
    return true;
  });
  ASSERT_EQ(frames.size(), 4u);  // 1, 4, 16 samples, then the view's 20
  EXPECT_EQ(frames[0].samples, 1);
  EXPECT_EQ(frames[2].samples, 16);
  EXPECT_EQ(frames[3].samples, 20);
  EXPECT_TRUE(frames[3].final);
  EXPECT_FALSE(frames[2].final);
  EXPECT_TRUE(frames[0].images.at(0).jpeg);  // previews
  EXPECT_TRUE(frames[2].images.at(0).jpeg);
  EXPECT_FALSE(frames[3].images.at(0).jpeg);  // the exact frame

  const std::filesystem::path file = session_->save_bookmark("ball-view", r);
  EXPECT_EQ(file, dir_.path() / "bookmarks" / "ball-view.toml");
  // The bookmark is a scene of its own, with absolute input paths.
  const Scene scene = load_scene(file);
  EXPECT_EQ(scene.volume.path, std::filesystem::weakly_canonical(volume_));
  EXPECT_EQ(scene.ao.samples, 20);
  StageCache cache;
  Timings timings;
  Pipeline p(scene, cache, timings);
  const Film film = p.render();
  EXPECT_EQ(viewer::encode_png(film.color(), film.width(), film.height()), frames[3].images.at(0).png);

  const json loaded = session_->load_bookmark("ball-view");
  EXPECT_EQ(loaded["sets"], json({{"ao.samples", "20"}, {"ao.max_distance", "5.0"}})) << loaded.dump();
  EXPECT_EQ(session_->list_bookmarks().size(), 1u);
  EXPECT_THROW(session_->save_bookmark("../escape", r), InvalidInput);
  EXPECT_THROW(session_->load_bookmark("a/b"), InvalidInput);
  EXPECT_THROW(session_->load_bookmark("missing"), IoError);
}

TEST_F(ViewerBall, DifferenceModeSendsBothPathsAndCompareNumbers) {
  viewer::ViewRequest r = request();
  r.mode = viewer::ViewMode::kDifference;
  std::vector<viewer::FrameMessage> frames;
  std::atomic<bool> cancel{false};
  session_->render(r, cancel, [&](const viewer::FrameMessage& m) {
    frames.push_back(m);
    return true;
  });
  ASSERT_EQ(frames.size(), 2u);  // one level: its JPEG preview, then the PNG
  EXPECT_FALSE(frames[0].final);
  EXPECT_TRUE(frames[0].images.at(0).jpeg);
  ASSERT_TRUE(frames[1].final);
  ASSERT_EQ(frames[1].images.size(), 3u);
  EXPECT_FALSE(frames[1].images[2].jpeg);
  EXPECT_EQ(frames[1].images[0].label, "mesh");
  EXPECT_EQ(frames[1].images[1].label, "implicit");
  EXPECT_EQ(frames[1].images[2].label, "difference");
  ASSERT_TRUE(frames[1].metrics);
  const json& m = *frames[1].metrics;
  EXPECT_LT(m["depth_mm"]["rms"].get<double>(), 0.1) << m.dump();  // both see the ball at R
  EXPECT_EQ(m["only_mesh"].get<int>() + m["only_implicit"].get<int>(), 0) << m.dump();
}

TEST_F(ViewerBall, ARaisedFlagCancelsTheFrame) {
  std::atomic<bool> cancel{true};
  int sent = 0;
  session_->render(request(), cancel, [&](const viewer::FrameMessage&) { return ++sent > 0; });
  EXPECT_EQ(sent, 0);
  StageCache cache;
  Timings timings;
  Pipeline p(load_scene(dir_.path() / "ball.toml"), cache, timings);
  const std::unique_ptr<Camera> camera = p.make_camera();
  EXPECT_THROW(p.render(*camera, RenderPath::kMesh, nullptr, &cancel), RenderCancelled);
  cancel = false;
  EXPECT_NO_THROW(p.render(*camera, RenderPath::kMesh, nullptr, &cancel));
}

TEST(ViewerFiles, OnlyFilesInsideTheFolderResolve) {
  TempDir dir;
  const std::filesystem::path root = dir.path() / "scene";
  std::filesystem::create_directories(root / "sub");
  std::ofstream(root / "sub" / "a.toml") << "x";
  std::ofstream(dir.path() / "secret.txt") << "x";
  std::filesystem::create_symlink(dir.path() / "secret.txt", root / "link.txt");
  std::filesystem::path out;
  EXPECT_TRUE(viewer::resolve_inside(root, "sub/a.toml", out));
  EXPECT_EQ(out, std::filesystem::weakly_canonical(root / "sub" / "a.toml"));
  EXPECT_TRUE(viewer::resolve_inside(root, "sub/../sub/a.toml", out));
  EXPECT_FALSE(viewer::resolve_inside(root, "../secret.txt", out));
  EXPECT_FALSE(viewer::resolve_inside(root, "sub/../../secret.txt", out));
  EXPECT_FALSE(viewer::resolve_inside(root, "link.txt", out));  // a link out of the folder
  EXPECT_FALSE(viewer::resolve_inside(root, (dir.path() / "secret.txt").string(), out));
  EXPECT_FALSE(viewer::resolve_inside(root, ".", out));
  EXPECT_FALSE(viewer::resolve_inside(root, "", out));
}

TEST(SceneText, OverridesApplyAndRelativeInputPathsBecomeAbsolute) {
  const std::string text = "[volume]\npath = \"v.nrrd\"\n[camera]\nposition = [0.0, 0.0, 0.0]\nlook_at = [1.0, 0.0, 0.0]\n";
  // parse_scene checks the volume path only when it is read, so the text parses.
  const std::string out = scene_text_with_overrides(text, "t.toml", "/data/case", {"camera.fov=45", "ao.samples=8"});
  const Scene s = parse_scene(out, "out.toml", "/elsewhere");
  EXPECT_EQ(s.volume.path, std::filesystem::path("/data/case/v.nrrd"));
  EXPECT_DOUBLE_EQ(s.camera.pinhole.fov_degrees, 45.0);
  EXPECT_TRUE(s.ao.enabled);
  EXPECT_EQ(s.ao.samples, 8);
  EXPECT_EQ(scene_values(out, "out.toml").at("camera.fov"), "45");
  EXPECT_THROW(scene_text_with_overrides(text, "t.toml", "/data", {"ao.samples=0"}), SceneError);
  EXPECT_THROW(scene_text_with_overrides("[x", "t.toml", "/data", {}), SceneError);
}

}  // namespace
}  // namespace colonray
