// What the translation units of the Python module share: the Scene and Volume wrappers
// and the conversions between Python values and colonray's TOML and JSON.
#pragma once

#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <pybind11/pybind11.h>

#include "src/core/volume.h"
#include "src/scene/scene.h"

namespace colonray::python {

// A scene and where it came from, so `set` can re-parse the source with one more
// override: every value goes through the scene parser exactly as `--set key=value` does
// on the command line (same validation, same messages).
class SceneSource {
 public:
  // The built-in default scene (colonray render without a scene file).
  static SceneSource default_scene();
  // Reads `path` (IoError "<path>: cannot open the scene file"); relative paths in it
  // resolve against its folder, as load_scene.
  static SceneSource from_file(const std::filesystem::path& path);
  // TOML text; `name` is used in messages, relative paths resolve against `directory`.
  static SceneSource from_toml(std::string text, std::string name, std::filesystem::path directory);

  const Scene& scene() const { return scene_; }
  const std::vector<std::string>& overrides() const { return overrides_; }
  // Appends "key=value" (CLI --set syntax) and re-parses; throws SceneError and stays
  // unchanged when the scene refuses it.
  void set(const std::string& assignment);
  // The scene with `extra` overrides after this one's, without changing it.
  Scene with(const std::vector<std::string>& extra) const;
  // What `colonray compare` hashes into its reference-cache key for this scene (the
  // scene text, its folder, the volume file's size and time, the overrides), so the
  // module and the command line share converged references.
  std::string identity() const;
  // Renders `volume` instead of the scene's phantom or file, in this scene and every
  // scene derived from it (VolumeSpec::memory); the stage keys name its contents.
  void attach_volume(std::shared_ptr<const Volume> volume);

 private:
  enum class Kind { kDefault, kFile, kText };
  Scene parse(const std::vector<std::string>& overrides) const;

  Kind kind_ = Kind::kDefault;
  std::string text_;
  std::string name_;
  std::filesystem::path directory_;
  std::vector<std::string> overrides_;
  std::shared_ptr<const Volume> memory_;
  std::string memory_id_;
  Scene scene_;
};

// A float32 HU volume shared with the pipeline (read-only from Python).
struct PyVolume {
  std::shared_ptr<const Volume> volume;
};

// TOML text of a Python value for an override: bool, int, float, str (quoted), a
// sequence (array) or a dict (inline table). Throws InvalidInput naming `key` for other
// types.
std::string toml_value(const std::string& key, pybind11::handle value);
// "key=value" from a Python value (toml_value), or `key` itself when value is None and
// key holds an '=' (the CLI's own spelling, passed through untouched).
std::string assignment(const std::string& key, pybind11::handle value);

// JSON to Python objects (dict, list, str, int, float, bool, None), through the json
// module so numbers keep every digit.
pybind11::object to_python(const nlohmann::json& json);

// The Python object of a volume (colonray.Volume).
pybind11::object to_python(std::shared_ptr<const Volume> volume);

void bind_session(pybind11::module_& m);

}  // namespace colonray::python
