// The scene a task renders: the command's scene (or the built-in default scene) with its
// [volume] source replaced by the task's scan, and the scene's other relative file paths
// made absolute, so the copy works from the task's folder.
#pragma once

#include <filesystem>
#include <string>

namespace colonray::study {

// TOML text of `scene` (empty: the built-in default scene) reading `volume` instead of its
// own volume.path or volume.phantom (a relative `volume` is relative to where the text is
// written); every other [volume] key is kept. SceneError for a
// scene that does not parse, IoError if it cannot be read.
std::string task_scene_text(const std::filesystem::path& scene, const std::filesystem::path& volume);

}  // namespace colonray::study
