// Scene files written by colonray itself (the viewer's bookmarks): a scene's TOML text
// with `--set` overrides applied, as one self-contained file.
//
// The overrides follow the scene reader's own rule (a TOML value, else a plain string),
// and the text is parsed back here, so a bad value is the same SceneError `colonray
// render --set` gives. Relative input paths ([volume] path, [centerline] path,
// [candidates] path) are made absolute against `directory`, so the file renders the same
// from any folder.
#pragma once

#include <filesystem>
#include <map>
#include <string>
#include <string_view>
#include <vector>

namespace colonray {

// The TOML text of `text` with `overrides` ("section.key=value") applied and relative
// input paths resolved against `directory`. Comments and key order are not kept.
// Throws SceneError (syntax, bad override, or any error parse_scene() reports).
std::string scene_text_with_overrides(std::string_view text, const std::string& name,
                                      const std::filesystem::path& directory,
                                      const std::vector<std::string>& overrides);

// Every leaf value of the scene text as "section.key" -> its TOML text (arrays and
// inline tables whole), e.g. "camera.fov" -> "60.0". Throws SceneError on a syntax error.
std::map<std::string, std::string> scene_values(std::string_view text, const std::string& name);

}  // namespace colonray
