#include "src/pipeline/behind_wall_shading.h"

#include <cmath>

#include "features/candidates.h"
#include "render/behind_wall.h"
#include "render/candidate_shader.h"
#include "render/phong_shader.h"
#include "src/core/errors.h"
#include "src/io/candidates_json.h"

namespace colonray {
namespace {

std::unique_ptr<WallColorShader> model_shader(const Scene& scene, const PhongShader& base) {
  const BehindWallSpec& b = scene.behind_wall;
  switch (scene.shading.model) {
    case ShadingModel::kThresholdProjection:
      return std::make_unique<ThresholdProjectionShader>(b.threshold_projection, base);
    case ShadingModel::kWallThickness: return std::make_unique<WallThicknessShader>(b.wall_thickness, base);
    case ShadingModel::kTransparency:
    case ShadingModel::kTransparencyColor: {
      TransferFunction transfer = b.transparency.transfer.empty() ? TransferFunction::default_scale()
                                                                  : TransferFunction(b.transparency.transfer);
      return std::make_unique<TransparencyShader>(b.transparency.params, std::move(transfer), base);
    }
    case ShadingModel::kViewForum:
    case ShadingModel::kCurvature:
    case ShadingModel::kDilation:
    case ShadingModel::kContrast: break;
  }
  return std::make_unique<WallColorShader>(base);  // viewforum: the plain wall colour
}

std::vector<LegendTick> mm_ticks(double max_mm) {
  // About five ticks at a round step.
  const double raw = max_mm / 5.0;
  const double p = std::pow(10.0, std::floor(std::log10(raw)));
  const double step = raw / p < 1.5 ? p : raw / p < 3.5 ? 2.0 * p : raw / p < 7.5 ? 5.0 * p : 10.0 * p;
  std::vector<LegendTick> ticks;
  for (int i = 0; i * step <= max_mm * (1.0 + 1e-9); ++i) {
    ticks.push_back({i * step, concat(i * step, " mm"), 0});
  }
  return ticks;
}

}  // namespace

std::unique_ptr<Shader> make_behind_wall_shader(const Scene& scene, const PhongShader& base, int width, int height) {
  const BehindWallSpec& b = scene.behind_wall;
  if (!is_behind_wall_model(scene.shading.model) && !b.candidates.enabled) return nullptr;
  std::unique_ptr<Shader> shader;
  if (b.candidates.enabled) {
    std::vector<Candidate> candidates = read_candidates_json(b.candidates.path);
    shader = std::make_unique<CandidateShader>(b.candidates.params, std::move(candidates), model_shader(scene, base),
                                               base);
  } else {
    shader = model_shader(scene, base);
  }
  if (b.magic_lens.enabled) {
    MagicLensParams lens = b.magic_lens.params;
    if (!b.magic_lens.center_px_given) lens.center_px = {0.5 * width, 0.5 * height};
    shader = std::make_unique<MagicLensShader>(lens, std::move(shader), std::make_unique<PhongShader>(base));
  }
  return shader;
}

std::optional<BehindWallLegend> behind_wall_legend(const Scene& scene) {
  const BehindWallSpec& b = scene.behind_wall;
  if (scene.shading.model == ShadingModel::kThresholdProjection) {
    return BehindWallLegend{threshold_depth_colormap(b.threshold_projection.max_depth_mm),
                            mm_ticks(b.threshold_projection.max_depth_mm)};
  }
  if (scene.shading.model == ShadingModel::kWallThickness) {
    return BehindWallLegend{wall_thickness_colormap(b.wall_thickness.colormap_max_mm),
                            mm_ticks(b.wall_thickness.colormap_max_mm)};
  }
  return std::nullopt;
}

}  // namespace colonray
