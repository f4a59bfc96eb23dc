#include "src/viewer/view_session.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <fstream>
#include <regex>
#include <sstream>

#include <nlohmann/json.hpp>
#include <oneapi/tbb/task_arena.h>

#include "render/cancellable_shader.h"
#include "render/image_metrics.h"
#include "src/core/atomic_file.h"
#include "src/core/errors.h"
#include "src/phantom/phantom_cache.h"
#include "src/pipeline/pipeline.h"
#include "src/scene/scene_text.h"

namespace colonray::viewer {

namespace fs = std::filesystem;
using nlohmann::json;

struct ViewSession::Arena {
  explicit Arena(int threads) : arena(threads > 0 ? threads : tbb::task_arena::automatic) {}
  tbb::task_arena arena;
};

namespace {

// Keys the page may not set: they name files (reading outside the scene's folder) or
// outputs (the viewer writes only bookmarks).
bool forbidden_key(const std::string& key) {
  return key == "volume.path" || key == "centerline.path" || key == "candidates.path" ||
         key.rfind("output.", 0) == 0 || key == "output";
}

std::string number_text(double v) {
  if (!std::isfinite(v)) throw InvalidInput(concat("camera: the number ", v, " is not finite"));
  char buf[64];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);  // shortest round-trip form
  std::string s(buf, r.ptr);
  if (s.find_first_of(".eE") == std::string::npos) s += ".0";  // a TOML float
  return s;
}

std::string vec_text(const glm::dvec3& v) {
  return concat("[", number_text(v.x), ", ", number_text(v.y), ", ", number_text(v.z), "]");
}

glm::dvec3 vec_of(const json& j, const char* field) {
  if (!j.is_array() || j.size() != 3) throw InvalidInput(concat("camera.", field, ": expected [x, y, z]"));
  glm::dvec3 v;
  for (int i = 0; i < 3; ++i) {
    if (!j[static_cast<std::size_t>(i)].is_number()) throw InvalidInput(concat("camera.", field, ": expected numbers"));
    v[i] = j[static_cast<std::size_t>(i)].get<double>();
    if (!std::isfinite(v[i])) throw InvalidInput(concat("camera.", field, ": not finite"));
  }
  return v;
}

double number_of(const json& j, const char* field, double fallback) {
  if (!j.contains(field)) return fallback;
  if (!j[field].is_number()) throw InvalidInput(concat("camera.", field, ": expected a number"));
  const double v = j[field].get<double>();
  if (!std::isfinite(v)) throw InvalidInput(concat("camera.", field, ": not finite"));
  return v;
}

json vec_json(const glm::dvec3& v) { return json::array({v.x, v.y, v.z}); }

glm::dvec3 rotate(const glm::dvec3& v, const glm::dvec3& axis, double deg) {
  const double a = glm::radians(deg);
  const glm::dvec3 k = glm::normalize(axis);
  return v * std::cos(a) + glm::cross(k, v) * std::sin(a) + k * glm::dot(k, v) * (1.0 - std::cos(a));
}

bool valid_bookmark_name(const std::string& name) {
  static const std::regex re("[A-Za-z0-9_-]{1,64}");
  return std::regex_match(name, re);
}

std::string trim(std::string s) {
  const auto b = s.find_first_not_of(" \t");
  const auto e = s.find_last_not_of(" \t");
  return b == std::string::npos ? std::string() : s.substr(b, e - b + 1);
}

std::vector<std::string> split_cells(const std::string& line) {
  // "| a | b | c |" -> {"a", "b", "c"}; "\|" stays inside a cell.
  std::vector<std::string> cells;
  std::string cur;
  for (std::size_t i = 1; i < line.size(); ++i) {
    if (line[i] == '\\' && i + 1 < line.size() && line[i + 1] == '|') {
      cur += '|';
      ++i;
    } else if (line[i] == '|') {
      cells.push_back(trim(cur));
      cur.clear();
    } else {
      cur += line[i];
    }
  }
  return cells;
}

std::vector<std::string> backticked(const std::string& cell) {
  std::vector<std::string> out;
  for (std::size_t p = cell.find('`'); p != std::string::npos;) {
    const std::size_t q = cell.find('`', p + 1);
    if (q == std::string::npos) break;
    out.push_back(cell.substr(p + 1, q - p - 1));
    p = cell.find('`', q + 1);
  }
  return out;
}

std::vector<std::string> quoted(const std::string& cell) {
  std::vector<std::string> out;
  static const std::regex re("`\"([a-z0-9_]+)\"`");
  for (auto it = std::sregex_iterator(cell.begin(), cell.end(), re); it != std::sregex_iterator(); ++it) {
    out.push_back((*it)[1]);
  }
  return out;
}

// Sections of the scene reference the page gets controls for, and which keys of
// [camera] and [surface] (the others change what the camera is, or are expensive
// whole-volume stages the page should not start by accident).
bool exposed(const std::string& section, const std::string& key) {
  static const std::vector<std::string> sections = {
      "shading", "lighting", "lighting.rim", "shadows", "ao", "render", "implicit",
      "threshold_projection", "transparency", "wall_thickness", "magic_lens", "candidates", "curvature"};
  if (key == "path" || key == "threads") return false;
  if (section == "camera") return key == "fov" || key == "width" || key == "height";
  if (section == "surface") return key == "step" || key == "decimate";
  return std::find(sections.begin(), sections.end(), section) != sections.end();
}

json metrics_json(const GeometryErrorMetrics& g, const ImageErrorMetrics& im, double voxel_mm) {
  const auto stats = [](const ErrorStats& s) { return json{{"rms", s.rms}, {"p99", s.p99}, {"max", s.max}}; };
  const auto finite = [](double v) { return std::isfinite(v) ? json(v) : json(nullptr); };
  return json{{"voxel_mm", voxel_mm},
              {"hit_mismatch_fraction", g.mismatch_fraction},
              {"only_mesh", g.only_a},
              {"only_implicit", g.only_b},
              {"depth_mm", stats(g.depth_mm)},
              {"depth_vox", stats(g.depth_vox)},
              {"normal_deg", stats(g.normal_deg)},
              {"image", {{"rmse", im.rmse}, {"psnr_db", finite(im.psnr_db)}, {"ssim", im.ssim}}}};
}

// |a − b| of the displayed images, × 4, magenta where exactly one path hits.
std::vector<glm::vec3> difference_image(const Film& a, const Film& b) {
  const std::vector<float> depth = depth_difference(a, b);
  std::vector<glm::vec3> out(a.pixel_count());
  for (std::size_t i = 0; i < out.size(); ++i) {
    if (std::isinf(depth[i])) {
      out[i] = glm::vec3(1.0f, 0.0f, 1.0f);
      continue;
    }
    for (int c = 0; c < 3; ++c) {
      const float d = std::abs(linear_to_srgb(a.color()[i][c]) - linear_to_srgb(b.color()[i][c]));
      // Written as sRGB display values: invert the transfer so encode_png shows d.
      const float shown = std::min(1.0f, 4.0f * d);
      out[i][c] = shown <= 0.04045f ? shown / 12.92f : std::pow((shown + 0.055f) / 1.055f, 2.4f);
    }
  }
  return out;
}

}  // namespace

ViewRequest parse_view_request(const json& body) {
  if (!body.is_object()) throw InvalidInput("request: expected a JSON object");
  ViewRequest r;
  if (body.contains("sets")) {
    const json& sets = body["sets"];
    if (!sets.is_object()) throw InvalidInput("sets: expected an object of \"section.key\": \"TOML value\"");
    if (sets.size() > kMaxSets) throw InvalidInput(concat("sets: at most ", kMaxSets, " keys"));
    static const std::regex key_re("[a-z0-9_]+(\\.[a-z0-9_]+)+");
    for (const auto& [key, value] : sets.items()) {
      if (!std::regex_match(key, key_re)) throw InvalidInput(concat("sets: '", key, "' is not a scene key (section.key)"));
      if (forbidden_key(key)) {
        throw InvalidInput(concat("sets: ", key, " names a file; the viewer does not set it (edit the scene file)"));
      }
      if (!value.is_string()) throw InvalidInput(concat("sets: ", key, ": expected the value as TOML text"));
      const std::string text = value.get<std::string>();
      if (text.size() > kMaxValueBytes) throw InvalidInput(concat("sets: ", key, ": value longer than ", kMaxValueBytes, " bytes"));
      if (text.find_first_of("\n\r") != std::string::npos) throw InvalidInput(concat("sets: ", key, ": one line only"));
      r.sets[key] = text;
    }
  }
  if (body.contains("camera")) {
    const json& c = body["camera"];
    if (!c.is_object()) throw InvalidInput("camera: expected an object");
    const std::string mode = c.value("mode", "free");
    if (mode == "path") {
      r.camera.on_path = true;
      r.camera.arc_length_mm = number_of(c, "s", 0.0);
      r.camera.yaw_deg = number_of(c, "yaw", 0.0);
      r.camera.pitch_deg = std::clamp(number_of(c, "pitch", 0.0), -89.0, 89.0);
    } else if (mode == "free") {
      r.camera.position = vec_of(c.value("position", json()), "position");
      r.camera.up = vec_of(c.value("up", json()), "up");
      if (c.contains("look_at")) {
        r.camera.look_at = vec_of(c["look_at"], "look_at");
        r.camera.forward = *r.camera.look_at - r.camera.position;
      } else {
        r.camera.forward = vec_of(c.value("forward", json()), "forward");
      }
      if (glm::length(r.camera.forward) == 0.0) throw InvalidInput("camera.forward: zero vector");
    } else {
      throw InvalidInput(concat("camera.mode: '", mode, "'; expected \"path\" or \"free\""));
    }
  } else {
    throw InvalidInput("camera: missing");
  }
  const std::string mode = body.value("mode", "single");
  if (mode == "single") r.mode = ViewMode::kSingle;
  else if (mode == "side") r.mode = ViewMode::kSideBySide;
  else if (mode == "split") r.mode = ViewMode::kSplit;
  else if (mode == "difference") r.mode = ViewMode::kDifference;
  else throw InvalidInput(concat("mode: '", mode, "'; expected single, side, split or difference"));
  return r;
}

std::vector<Control> controls_from_reference(std::string_view markdown) {
  std::vector<Control> out;
  std::istringstream in{std::string(markdown)};
  std::string line, section;
  static const std::regex heading("^#{2,3} \\[([a-z_.]+)\\].*");
  std::smatch m;
  while (std::getline(in, line)) {
    if (std::regex_match(line, m, heading)) {
      section = m[1];
      continue;
    }
    if (section.empty() || line.rfind("| `", 0) != 0) continue;
    const std::vector<std::string> cells = split_cells(line);
    if (cells.size() < 4) continue;
    const std::vector<std::string> keys = backticked(cells[0]);
    std::vector<std::string> defaults = backticked(cells[2]);
    const std::string& type = cells[1];
    std::string kind = "text";
    std::vector<std::string> choices;
    if (type.rfind("`\"", 0) == 0) {
      kind = "enum";
      choices = quoted(type);
    } else if (type.rfind("bool", 0) == 0) {
      kind = "bool";
    } else if (type.rfind("integer", 0) == 0) {
      kind = "integer";
    } else if (type.rfind("number", 0) == 0) {
      kind = "number";
    }
    for (std::size_t i = 0; i < keys.size(); ++i) {
      if (!exposed(section, keys[i])) continue;
      Control c;
      c.section = section;
      c.key = keys[i];
      c.kind = kind;
      c.choices = choices;
      if (defaults.size() == keys.size()) c.default_text = defaults[i];
      else if (defaults.size() == 1 && keys.size() == 1) c.default_text = defaults[0];
      c.meaning = cells.back();
      out.push_back(std::move(c));
    }
  }
  if (std::none_of(out.begin(), out.end(), [](const Control& c) { return c.section == "shading" && c.key == "model"; })) {
    throw InternalError("the scene reference has no [shading] model row; the viewer's controls cannot be generated");
  }
  return out;
}

ViewSession::ViewSession(const ViewOptions& options) : arena_(std::make_unique<Arena>(options.threads)) {
  if (options.scene_file.empty()) {
    text_ = std::string(default_scene_text());
    name_ = "<built-in default scene>";
    scene_folder_ = fs::current_path();
  } else {
    std::ifstream in(options.scene_file, std::ios::binary);
    if (!in) throw IoError(concat(options.scene_file.string(), ": cannot read the scene file"));
    std::ostringstream s;
    s << in.rdbuf();
    text_ = s.str();
    name_ = options.scene_file.string();
    scene_folder_ = fs::absolute(options.scene_file).parent_path();
  }
  scene_folder_ = fs::weakly_canonical(scene_folder_);
  bookmark_dir_ = options.bookmark_dir.empty() ? scene_folder_ / "bookmarks" : fs::absolute(options.bookmark_dir);
  const std::string resolved = scene_text_with_overrides(text_, name_, scene_folder_, {});
  scene_ = parse_scene(resolved, name_, scene_folder_);
  base_values_ = scene_values(resolved, name_);
}

ViewSession::~ViewSession() = default;

const CameraPath* ViewSession::camera_path() {
  std::lock_guard<std::mutex> lock(path_mutex_);
  if (!path_tried_) {
    path_tried_ = true;
    try {
      arena_->arena.execute([&] {
        Pipeline p(scene_, cache_, timings_, default_phantom_cache_dir());
        p.set_progress_lines(false);
        path_.emplace(p.camera_path());
      });
    } catch (const std::exception& e) {
      path_error_ = e.what();
    }
  }
  return path_ ? &*path_ : nullptr;
}

void ViewSession::warm_up() {
  camera_path();
  ViewRequest r;
  if (scene_.camera.has_pose) {
    const PinholeCameraParams& p = scene_.camera.pinhole;
    r.camera.position = p.position;
    r.camera.look_at = p.look_at;
    r.camera.forward = p.look_at - p.position;
    r.camera.up = p.up;
  } else {
    r.camera.on_path = true;
  }
  std::atomic<bool> never{false};
  render(r, never, [](const FrameMessage&) { return true; });
}

std::vector<std::string> ViewSession::overrides(const ViewRequest& request) {
  std::vector<std::string> out;
  for (const auto& [k, v] : request.sets) out.push_back(concat(k, "=", v));
  glm::dvec3 position, forward, up;
  if (request.camera.on_path) {
    const CameraPath* path = camera_path();
    if (!path) throw InvalidInput(concat("camera: the scene has no centerline to fly along (", path_error_, ")"));
    const CameraFrame f = path->frame_at(request.camera.arc_length_mm);
    forward = rotate(f.forward, f.up, -request.camera.yaw_deg);
    const glm::dvec3 right = glm::normalize(glm::cross(forward, f.up));
    forward = rotate(forward, right, request.camera.pitch_deg);
    up = glm::normalize(glm::cross(right, forward));
    position = f.position;
    forward *= path->options().look_ahead_mm;
  } else {
    position = request.camera.position;
    forward = request.camera.forward;
    up = request.camera.up;
  }
  out.push_back(concat("camera.position=", vec_text(position)));
  const glm::dvec3 look_at =
      !request.camera.on_path && request.camera.look_at ? *request.camera.look_at : position + forward;
  out.push_back(concat("camera.look_at=", vec_text(look_at)));
  out.push_back(concat("camera.up=", vec_text(up)));
  return out;
}

std::string ViewSession::view_text(const ViewRequest& request) {
  const std::string text = scene_text_with_overrides(text_, name_, scene_folder_, overrides(request));
  const Scene s = parse_scene(text, name_, scene_folder_);
  if (s.camera.type == CameraType::kPinhole &&
      (s.camera.pinhole.width > kMaxImageSide || s.camera.pinhole.height > kMaxImageSide)) {
    throw InvalidInput(concat("camera.width, camera.height: the viewer renders at most ", kMaxImageSide, " x ",
                              kMaxImageSide, " pixels"));
  }
  return text;
}

void ViewSession::render(const ViewRequest& request, const std::atomic<bool>& cancel,
                         const std::function<bool(const FrameMessage&)>& send) {
  const std::string text = view_text(request);
  const Scene view = parse_scene(text, name_, scene_folder_);
  std::vector<int> levels{0};  // 0: the view as it is
  const bool progressive = view.ao.enabled && view.ao.mode == AoMode::kPerPixel && view.ao.samples > 1;
  if (progressive) {
    levels.clear();
    for (int n = 1; n < view.ao.samples; n *= 4) levels.push_back(n);
    levels.push_back(0);
  }
  const bool both = request.mode != ViewMode::kSingle;
  std::lock_guard<std::mutex> lock(render_mutex_);
  for (std::size_t li = 0; li < levels.size(); ++li) {
    if (cancel.load()) return;
    std::vector<std::string> extra;
    if (levels[li] > 0) extra.push_back(concat("ao.samples=", levels[li]));
    if (request.mode == ViewMode::kDifference) extra.push_back("output.aovs=[\"depth\", \"normal\"]");
    FrameMessage msg;
    msg.level = static_cast<int>(li);
    msg.target_samples = view.ao.enabled ? view.ao.samples : 0;
    msg.samples = levels[li] > 0 ? levels[li] : msg.target_samples;
    msg.final = li + 1 == levels.size();
    const PinholeCameraParams& pose = view.camera.pinhole;
    msg.position = pose.position;
    msg.look_at = pose.look_at;
    msg.up = pose.up;
    bool cancelled = false;
    std::vector<Film> films;
    std::vector<RenderPath> paths;
    arena_->arena.execute([&] {
      const Scene level_scene = parse_scene(text, name_, scene_folder_, extra);
      paths = {level_scene.render.path};
      if (both) paths = {RenderPath::kMesh, RenderPath::kImplicit};
      double voxel_mm = 1.0;
      for (RenderPath path : paths) {
        Pipeline p(level_scene, cache_, timings_, default_phantom_cache_dir());
        p.set_progress_lines(false);
        const std::unique_ptr<Camera> camera = p.make_camera();
        const double cpu0 = process_cpu_seconds();
        const Stopwatch watch;
        try {
          films.push_back(p.render(*camera, path, nullptr, &cancel));
        } catch (const RenderCancelled&) {
          cancelled = true;
          return;
        }
        msg.render_ms += 1e3 * watch.seconds();
        msg.cpu_ms += 1e3 * (process_cpu_seconds() - cpu0);
        const VolumeGeometry& g = p.volume()->geometry();
        voxel_mm = std::cbrt(g.spacing.x * g.spacing.y * g.spacing.z);
      }
      if (request.mode == ViewMode::kDifference) {
        msg.metrics = metrics_json(compare_geometry(films[0], films[1], voxel_mm), compare_images(films[0], films[1]),
                                   voxel_mm);
      }
    });
    if (cancelled || cancel.load()) return;
    std::vector<std::pair<std::string, std::vector<glm::vec3>>> images;
    for (std::size_t i = 0; i < films.size(); ++i) images.emplace_back(to_string(paths[i]), films[i].color());
    if (request.mode == ViewMode::kDifference) images.emplace_back("difference", difference_image(films[0], films[1]));
    const int w = films[0].width(), h = films[0].height();
    const auto encoded = [&](bool png) {
      FrameMessage m = msg;
      const Stopwatch encode;
      for (const auto& [label, rgb] : images) {
        m.images.push_back({label, png ? encode_png(rgb, w, h) : encode_jpeg(rgb, w, h), !png});
      }
      m.encode_ms = 1e3 * encode.seconds();
      return m;
    };
    if (!msg.final || li == 0) {
      // A JPEG at once: every level before the last, and the preview of a one-level view.
      FrameMessage preview = encoded(false);
      preview.final = false;
      if (!send(preview)) return;
      if (!msg.final) continue;
    }
    if (cancel.load()) return;
    if (!send(encoded(true))) return;  // the exact frame
  }
}

json ViewSession::session_json() {
  json controls = json::array();
  for (const Control& c : controls_from_reference(scene_reference_text())) {
    const std::string full = concat(c.section, ".", c.key);
    const auto it = base_values_.find(full);
    controls.push_back({{"section", c.section},
                        {"key", c.key},
                        {"kind", c.kind},
                        {"choices", c.choices},
                        {"default", c.default_text},
                        {"value", it == base_values_.end() ? json(nullptr) : json(it->second)},
                        {"meaning", c.meaning}});
  }
  json camera;
  if (scene_.camera.has_pose) {
    const PinholeCameraParams& p = scene_.camera.pinhole;
    camera = {{"mode", "free"}, {"position", vec_json(p.position)}, {"look_at", vec_json(p.look_at)},
              {"up", vec_json(p.up)}};
  } else {
    camera = {{"mode", "path"}, {"s", 0.0}, {"yaw", 0.0}, {"pitch", 0.0}};
  }
  const CameraPath* path = camera_path();
  return json{{"scene", name_},
              {"scene_folder", scene_folder_.string()},
              {"bookmark_folder", bookmark_dir_.string()},
              {"controls", controls},
              {"camera", camera},
              {"path_length_mm", path ? json(path->length_mm()) : json(nullptr)},
              {"path_error", path ? json(nullptr) : json(path_error_)},
              {"bookmarks", list_bookmarks()}};
}

fs::path ViewSession::save_bookmark(const std::string& name, const ViewRequest& request) {
  if (!valid_bookmark_name(name)) {
    throw InvalidInput(concat("bookmark name '", name.substr(0, 80), "': expected 1 to 64 of A-Z a-z 0-9 _ -"));
  }
  const fs::path file = bookmark_dir_ / (name + ".toml");
  std::vector<std::string> sets = overrides(request);
  sets.push_back(concat("output.image=", json((bookmark_dir_ / (name + ".png")).string()).dump()));
  std::string text = scene_text_with_overrides(text_, name_, scene_folder_, sets);
  (void)view_text(request);  // the same limits as a frame
  text = concat("# colonray view bookmark of ", name_, "; `colonray render ", file.string(),
                "` reproduces the viewer's refined frame.\n", text);
  AtomicOutput out(file);
  {
    std::ofstream f(out.temp_path(), std::ios::binary);
    f << text;
    if (!f) throw IoError(concat(file.string(), ": cannot write the bookmark"));
  }
  out.commit();
  return file;
}

json ViewSession::list_bookmarks() const {
  json list = json::array();
  std::error_code ec;
  if (!fs::is_directory(bookmark_dir_, ec)) return list;
  std::vector<std::string> names;
  for (const fs::directory_entry& e : fs::directory_iterator(bookmark_dir_, ec)) {
    if (e.is_regular_file() && e.path().extension() == ".toml" && valid_bookmark_name(e.path().stem().string())) {
      names.push_back(e.path().stem().string());
    }
  }
  std::sort(names.begin(), names.end());
  for (const std::string& n : names) list.push_back({{"name", n}, {"file", (bookmark_dir_ / (n + ".toml")).string()}});
  return list;
}

json ViewSession::load_bookmark(const std::string& name) {
  if (!valid_bookmark_name(name)) throw InvalidInput(concat("bookmark name '", name.substr(0, 80), "': not a bookmark name"));
  const fs::path file = bookmark_dir_ / (name + ".toml");
  std::ifstream in(file, std::ios::binary);
  if (!in) throw IoError(concat(file.string(), ": no such bookmark"));
  std::ostringstream s;
  s << in.rdbuf();
  const std::string text = s.str();
  const Scene scene = parse_scene(text, file.string(), bookmark_dir_);
  json sets = json::object();
  for (const auto& [key, value] : scene_values(text, file.string())) {
    if (key == "camera.position" || key == "camera.look_at" || key == "camera.up" || forbidden_key(key)) continue;
    const auto it = base_values_.find(key);
    if (it == base_values_.end() || it->second != value) sets[key] = value;
  }
  const PinholeCameraParams& p = scene.camera.pinhole;
  return json{{"name", name},
              {"sets", sets},
              {"camera", {{"mode", "free"}, {"position", vec_json(p.position)}, {"look_at", vec_json(p.look_at)},
                          {"up", vec_json(p.up)}}}};
}

}  // namespace colonray::viewer
