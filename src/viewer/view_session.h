// The viewer's model, apart from HTTP: one scene, one stage cache for every frame, and
// the view the page asks for turned into scene text (docs/viewer.md).
//
// A view is the scene file's text with `--set` overrides (the page's controls and its
// camera) applied: scene_text_with_overrides() gives the text, parse_scene() judges it
// (the same SceneError as `colonray render --set`), and every frame is rendered from
// exactly that text. A bookmark is that text written to a file, so `colonray render` of
// a bookmark reproduces the last refined frame pixel for pixel.
//
// Progressive frames: with per-pixel AO of N samples, a view is rendered at 1, 4, 16,
// ... samples and finally at N (each level a complete render of the view with
// ao.samples overridden; the last level is the view itself). Other views have one
// level. A level stops as soon as the request's cancel flag is raised (a new input).
// Levels before the last are sent as JPEG (fast to encode); the last as PNG, the exact
// frame, preceded by a JPEG of it when it is also the first (a view with one level), so
// the first frame on the page never waits for the PNG encoder.
#pragma once

#include <atomic>
#include <filesystem>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include <glm/glm.hpp>
#include <nlohmann/json_fwd.hpp>

#include "render/camera_path.h"
#include "src/core/progress.h"
#include "src/pipeline/stage_cache.h"
#include "src/scene/scene.h"

namespace colonray::viewer {

// Where the camera is: on the centerline at an arc length with a look offset, or free.
struct CameraState {
  bool on_path = false;
  double arc_length_mm = 0.0;  // on the path
  double yaw_deg = 0.0;        // on the path: look offset about the path's up, then
  double pitch_deg = 0.0;      // about its right
  glm::dvec3 position{0.0}, forward{0.0, 0.0, 1.0}, up{0.0, 0.0, 1.0};  // free
  // free: the point looked at, when the page has it exactly (a reloaded bookmark; else
  // position + forward), so a reloaded bookmark renders bit for bit as saved.
  std::optional<glm::dvec3> look_at;
};

enum class ViewMode { kSingle, kSideBySide, kSplit, kDifference };

// What the page asks for. `sets` maps scene keys to TOML value text.
struct ViewRequest {
  std::map<std::string, std::string> sets;
  CameraState camera;
  ViewMode mode = ViewMode::kSingle;
};

// Limits of a request (bounded request sizes; docs/viewer.md).
inline constexpr std::size_t kMaxSets = 256;
inline constexpr std::size_t kMaxValueBytes = 4096;
inline constexpr int kMaxImageSide = 2048;

// Parses the page's JSON. Throws InvalidInput naming the field for a malformed request,
// a key the viewer may not set (input and output paths) or more than the limits.
ViewRequest parse_view_request(const nlohmann::json& body);

// A scene-reference control (docs/scene-reference.md table row): one key.
struct Control {
  std::string section;  // "ao", "lighting.rim"
  std::string key;      // "samples"
  std::string kind;     // "enum" | "bool" | "integer" | "number" | "text"
  std::vector<std::string> choices;  // enum: the values (unquoted)
  std::string default_text;          // as the reference prints it, may be empty
  std::string meaning;
};
// The controls of the scene reference's sections the viewer exposes (shading, lighting,
// shadows, AO, render, implicit, behind-the-wall sections, curvature, surface, camera
// fov), every key of those sections except file paths. Throws InternalError if the
// reference has none of them (a renamed heading).
std::vector<Control> controls_from_reference(std::string_view markdown);
// The scene reference compiled into the program.
std::string_view scene_reference_text();

// One image of a frame message.
struct FrameImage {
  std::string label;     // "mesh", "implicit", "difference"
  std::string png;       // the encoded image: PNG, or JPEG when `jpeg`
  bool jpeg = false;
};
struct FrameMessage {
  int level = 0;
  int samples = 0;         // AO samples of this level (0 without AO)
  int target_samples = 0;  // the view's AO samples
  bool final = false;
  double render_ms = 0.0, encode_ms = 0.0, cpu_ms = 0.0;
  glm::dvec3 position{0.0}, look_at{0.0}, up{0.0};
  std::vector<FrameImage> images;
  std::optional<nlohmann::json> metrics;  // difference mode, the last level
};

struct ViewOptions {
  std::filesystem::path scene_file;     // empty: the built-in default scene
  std::filesystem::path bookmark_dir;   // empty: <scene folder>/bookmarks
  int threads = 0;
};

class ViewSession {
 public:
  // Reads the scene (SceneError/IoError as `colonray render`).
  explicit ViewSession(const ViewOptions& options);
  ~ViewSession();

  // Builds the stages of the scene's own view (volume, mesh, BVH, centerline when the
  // volume has one) so the first frame on the page is fast.
  void warm_up();

  const std::filesystem::path& scene_folder() const { return scene_folder_; }
  const std::filesystem::path& bookmark_folder() const { return bookmark_dir_; }
  // The page's start-up data: scene name, controls with the scene's values, the initial
  // camera, the centerline's length (null without one), bookmarks.
  nlohmann::json session_json();

  // The scene text of a view; throws SceneError (bad value) or InvalidInput.
  std::string view_text(const ViewRequest& request);
  // Renders `request` level by level, calling `send` after each; stops when `cancel`
  // is raised or `send` returns false. Throws SceneError/InvalidInput before the first
  // level for a bad view. Renders of one session run one at a time.
  void render(const ViewRequest& request, const std::atomic<bool>& cancel,
              const std::function<bool(const FrameMessage&)>& send);

  // Bookmarks: <bookmark folder>/<name>.toml. Names: 1-64 of [A-Za-z0-9_-]; InvalidInput
  // otherwise. save returns the file written.
  std::filesystem::path save_bookmark(const std::string& name, const ViewRequest& request);
  nlohmann::json list_bookmarks() const;
  // The view of a bookmark: its values that differ from the scene's as sets, its
  // camera as a free camera.
  nlohmann::json load_bookmark(const std::string& name);

 private:
  std::vector<std::string> overrides(const ViewRequest& request);
  const CameraPath* camera_path();  // null when the scene has no centerline

  std::string text_;
  std::string name_;
  std::filesystem::path scene_folder_;
  std::filesystem::path bookmark_dir_;
  Scene scene_;
  std::map<std::string, std::string> base_values_;  // scene_values of the resolved text
  StageCache cache_;
  Timings timings_;
  std::mutex render_mutex_;
  std::mutex path_mutex_;
  bool path_tried_ = false;
  std::optional<CameraPath> path_;
  std::string path_error_;
  struct Arena;
  std::unique_ptr<Arena> arena_;
};

// An RGB film as an 8-bit sRGB PNG in memory, the bytes `colonray render` writes
// (linear → sRGB, rounded); zlib level 1.
std::string encode_png(const std::vector<glm::vec3>& linear_rgb, int width, int height);
// The same as a JPEG (quality 90): the quick preview of a frame that is not final yet.
std::string encode_jpeg(const std::vector<glm::vec3>& linear_rgb, int width, int height);

}  // namespace colonray::viewer
