// Internal to src/scene: reads the behind-the-wall sections into Scene::behind_wall.
#pragma once

#include <filesystem>
#include <string>

#include "src/scene/behind_wall_spec.h"
#include "src/scene/table_reader.h"

namespace colonray::scene_detail {

// Reads [threshold_projection], [transparency], [wall_thickness], [magic_lens] and
// [candidates] from the root table, for shading.model `model` (SceneError naming the key
// for bad values, a lens without a behind-the-wall model, or candidates on a shading that
// has no wall colour).
void read_behind_wall_sections(TableReader& root, const std::filesystem::path& directory, ShadingModel model,
                               BehindWallSpec& spec);

}  // namespace colonray::scene_detail
