// Internal to src/scene: the [lighting], [lighting.rim], [shadows] and [ao] sections.
// Keys and defaults: docs/scene-reference.md.
#pragma once

#include "src/scene/scene.h"
#include "src/scene/table_reader.h"

namespace colonray::scene_detail {

// Reads those sections of `root` (when present) into scene.lighting / shadows / ao.
void read_lighting_sections(TableReader& root, Scene& scene);

}  // namespace colonray::scene_detail
