// The shaders of the behind-the-wall sections (src/scene/behind_wall_spec.h) built from a
// scene, on the ViewForum base look of [shading] (render/behind_wall.h composes with it).
#pragma once

#include <memory>
#include <optional>

#include "src/core/colormap.h"
#include "render/phong_shader.h"
#include "render/shading.h"
#include "src/scene/scene.h"

namespace colonray {

// The scene's shader when shading.model is a behind-the-wall model or [candidates] is
// given; null otherwise (the caller builds its own). `base` is the ordinary look whose
// lighting the models keep (render/behind_wall.h): the ViewForum shader of [shading], or
// whatever Phong light set the pipeline builds. [magic_lens] wraps the model: inside the
// lens, the model; outside, `base` itself; the disc centre defaults to the centre of a
// width × height image. Reads the candidates file (IoError /
// InvalidInput naming it). Throws InvalidInput for parameters the shaders refuse.
std::unique_ptr<Shader> make_behind_wall_shader(const Scene& scene, const PhongShader& base, int width, int height);

// The colour map and ticks of the scene's behind-the-wall model (threshold projection:
// depth, wall thickness: thickness, both in mm), for a legend image; empty for the
// other models.
struct BehindWallLegend {
  Colormap colormap;
  std::vector<LegendTick> ticks;
};
std::optional<BehindWallLegend> behind_wall_legend(const Scene& scene);

}  // namespace colonray
