// Internal to src/scene: reading [lesions], [surface] source and the lesion shading keys.
#pragma once

#include <string>

#include "render/lesion_shader.h"
#include "src/scene/lesion_spec.h"
#include "src/scene/shading_model.h"
#include "src/scene/table_reader.h"

namespace colonray::scene_detail {

// [lesions]; `iso` is [surface] iso (the lumen threshold of the wall masks).
void read_lesions(TableReader& t, float iso, LesionSpec& spec);
// [surface] source (default "original").
SurfaceSource read_surface_source(TableReader& t);
// The [shading] keys of the "dilation" and "contrast" models (dilation_max,
// contrast_strength, contrast_hu); keys of those models given with
// another model are errors.
void read_lesion_shading(TableReader& t, ShadingModel model, LesionShaderParams& params);

}  // namespace colonray::scene_detail
