#include "src/study/task_scene.h"

#include <fstream>
#include <sstream>

#include <toml++/toml.h>

#include "src/core/errors.h"
#include "src/scene/scene.h"

namespace colonray::study {

namespace fs = std::filesystem;

namespace {

// A relative file path in `table[key]` resolved against `directory`.
void absolutize(toml::table* table, std::string_view key, const fs::path& directory) {
  if (!table) return;
  if (toml::value<std::string>* v = table->get_as<std::string>(key)) {
    const fs::path p(v->get());
    if (!p.empty() && p.is_relative()) *v = (directory / p).lexically_normal().string();
  }
}

}  // namespace

std::string task_scene_text(const fs::path& scene, const fs::path& volume) {
  std::string text;
  std::string name;
  fs::path directory = fs::current_path();
  if (scene.empty()) {
    text = std::string(default_scene_text());
    name = "<built-in default scene>";
  } else {
    std::ifstream in(scene, std::ios::binary);
    if (!in) throw IoError(concat(scene.string(), ": cannot open the scene file"));
    std::ostringstream s;
    s << in.rdbuf();
    text = s.str();
    name = scene.string();
    directory = fs::absolute(scene).parent_path();
  }
  toml::table doc;
  try {
    doc = toml::parse(text, name);
  } catch (const toml::parse_error& e) {
    const auto& begin = e.source().begin;
    throw SceneError(concat(name, ":", begin.line, ":", begin.column, ": ", e.description()));
  }
  toml::table* vol = doc.get_as<toml::table>("volume");
  if (!vol) {
    doc.insert("volume", toml::table{});
    vol = doc.get_as<toml::table>("volume");
  }
  vol->erase("phantom");
  // A relative volume (a task's generated phantom) stays relative to the task's scene.toml.
  vol->insert_or_assign("path", volume.lexically_normal().string());
  absolutize(doc.get_as<toml::table>("centerline"), "path", directory);
  absolutize(doc.get_as<toml::table>("candidates"), "path", directory);
  std::ostringstream out;
  out << "# written by colonray study from " << name << "\n" << doc << "\n";
  return out.str();
}

}  // namespace colonray::study
