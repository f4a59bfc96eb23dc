// The shading models of [shading] model (docs/scene-reference.md): parsed once with the
// scene, so every consumer switches over a closed set instead of comparing strings.
#pragma once

#include <cstdint>
#include <string_view>

namespace colonray {

enum class ShadingModel : std::uint8_t {
  kViewForum,            // Phong, the ViewForum look (thesis §4.2)
  kCurvature,            // shape index / curvedness colours (§6.2)
  kDilation,             // flat-lesion displacement colours (§6.4.2)
  kContrast,             // contrast-cluster colours (§6.5)
  kThresholdProjection,  // behind the wall (§5.3.1)
  kTransparency,         // behind the wall (§5.3.2)
  kTransparencyColor,    // behind the wall (§5.3.3)
  kWallThickness,        // behind the wall (§6.3)
};

// The scene-file spelling: "viewforum", "curvature", ..., "wall_thickness".
constexpr std::string_view to_string(ShadingModel model) {
  switch (model) {
    case ShadingModel::kViewForum: return "viewforum";
    case ShadingModel::kCurvature: return "curvature";
    case ShadingModel::kDilation: return "dilation";
    case ShadingModel::kContrast: return "contrast";
    case ShadingModel::kThresholdProjection: return "threshold_projection";
    case ShadingModel::kTransparency: return "transparency";
    case ShadingModel::kTransparencyColor: return "transparency_color";
    case ShadingModel::kWallThickness: return "wall_thickness";
  }
  return "unknown";
}

inline constexpr ShadingModel kShadingModels[] = {
    ShadingModel::kViewForum,           ShadingModel::kCurvature,    ShadingModel::kDilation,
    ShadingModel::kContrast,            ShadingModel::kThresholdProjection, ShadingModel::kTransparency,
    ShadingModel::kTransparencyColor,   ShadingModel::kWallThickness};

// The models that read the volume behind the wall (render/behind_wall.h).
constexpr bool is_behind_wall_model(ShadingModel model) {
  return model == ShadingModel::kThresholdProjection || model == ShadingModel::kTransparency ||
         model == ShadingModel::kTransparencyColor || model == ShadingModel::kWallThickness;
}

// The lesion models (render/lesion_shader.h).
constexpr bool is_lesion_model(ShadingModel model) {
  return model == ShadingModel::kDilation || model == ShadingModel::kContrast;
}

}  // namespace colonray
