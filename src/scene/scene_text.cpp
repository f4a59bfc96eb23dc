#include "src/scene/scene_text.h"

#include <sstream>

#include <toml++/toml.h>

#include "src/core/errors.h"
#include "src/scene/scene.h"
#include "src/scene/table_reader.h"

namespace colonray {

namespace fs = std::filesystem;

namespace {

toml::table parse_toml(std::string_view text, const std::string& name) {
  try {
    return toml::parse(text, name);
  } catch (const toml::parse_error& e) {
    throw SceneError(concat(name, ":", e.source().begin.line, ":", e.source().begin.column, ": ",
                            e.description()));
  }
}

// The input-path keys the scene reader resolves against the scene's folder.
void make_absolute(toml::table& doc, std::string_view section, const fs::path& directory) {
  toml::table* t = doc[section].as_table();
  if (!t) return;
  toml::value<std::string>* path = (*t)["path"].as_string();
  if (!path || path->get().empty()) return;
  const fs::path p(path->get());
  if (!p.is_absolute()) *path = fs::absolute(directory / p).lexically_normal().string();
}

std::string node_text(const toml::node& node) {
  std::ostringstream out;
  node.visit([&](auto&& v) { out << toml::toml_formatter(v, toml::format_flags::none); });
  return out.str();
}

void flatten(const toml::table& t, const std::string& prefix, std::map<std::string, std::string>& out) {
  for (const auto& [k, node] : t) {
    const std::string key = prefix.empty() ? std::string(k.str()) : concat(prefix, ".", k.str());
    if (const toml::table* sub = node.as_table(); sub && !sub->is_inline()) {
      flatten(*sub, key, out);
    } else {
      out[key] = node_text(node);
    }
  }
}

}  // namespace

std::string scene_text_with_overrides(std::string_view text, const std::string& name, const fs::path& directory,
                                      const std::vector<std::string>& overrides) {
  // The scene reader judges the overrides first, so its messages name "--set key=value".
  (void)parse_scene(text, name, directory, overrides);
  toml::table doc = parse_toml(text, name);
  scene_detail::apply_overrides(doc, overrides);
  make_absolute(doc, "volume", directory);
  make_absolute(doc, "centerline", directory);
  make_absolute(doc, "candidates", directory);
  std::ostringstream out;
  out << toml::toml_formatter(doc) << '\n';
  std::string result = out.str();
  // What was valid stays valid once written out.
  (void)parse_scene(result, name, directory);
  return result;
}

std::map<std::string, std::string> scene_values(std::string_view text, const std::string& name) {
  std::map<std::string, std::string> out;
  flatten(parse_toml(text, name), "", out);
  return out;
}

}  // namespace colonray
