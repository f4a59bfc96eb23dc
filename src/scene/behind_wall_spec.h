// Scene sections of the behind-the-wall shadings and the candidate visualization
// (docs/behind-the-wall.md, docs/scene-reference.md):
//   [threshold_projection], [transparency] (with its transfer function),
//   [wall_thickness], [magic_lens], [candidates].
#pragma once

#include <filesystem>
#include <optional>
#include <string_view>
#include <vector>

#include "render/behind_wall.h"
#include "render/candidate_shader.h"
#include "src/scene/shading_model.h"

namespace colonray {


struct TransparencySpec {
  TransparencyParams params;               // mode follows shading.model
  std::vector<TransferRange> transfer;     // empty: TransferFunction::default_scale()
};

struct MagicLensSpec {
  bool enabled = false;                    // [magic_lens] present
  MagicLensParams params;
  bool center_px_given = false;            // else the image centre
};

struct CandidateVisualSpec {
  bool enabled = false;                    // [candidates] present
  std::filesystem::path path;              // resolved against the scene's folder
  CandidateVisualParams params;
};

struct BehindWallSpec {
  ThresholdProjectionParams threshold_projection;
  TransparencySpec transparency;
  WallThicknessParams wall_thickness;
  MagicLensSpec magic_lens;
  CandidateVisualSpec candidates;
};

}  // namespace colonray
