#include "render/magic_lens.h"

#include <utility>

#include "render/behind_wall_internal.h"
#include "src/core/errors.h"

namespace colonray {
namespace {

using behind_wall_internal::check_positive;

}  // namespace

MagicLensShader::MagicLensShader(const MagicLensParams& params, std::unique_ptr<Shader> inside,
                                 std::unique_ptr<Shader> outside)
    : params_(params), inside_(std::move(inside)), outside_(std::move(outside)) {
  if (!inside_ || !outside_) throw InvalidInput("magic lens: both shaders are required");
  check_positive(params.shape == MagicLensParams::Shape::kDisc ? params.radius_px : params.radius_mm,
                 "magic lens radius");
}

bool MagicLensShader::in_lens(const ShadingPoint& point) const {
  if (params_.shape == MagicLensParams::Shape::kDisc) {
    const glm::dvec2 pixel(point.pixel_x + 0.5, point.pixel_y + 0.5);
    const glm::dvec2 d = pixel - params_.center_px;
    return glm::dot(d, d) < params_.radius_px * params_.radius_px;
  }
  const glm::dvec3 d = point.hit.position - params_.center;
  return glm::dot(d, d) < params_.radius_mm * params_.radius_mm;
}

glm::vec3 MagicLensShader::shade(const ShadingPoint& point, const ShadingServices& services) const {
  return in_lens(point) ? inside_->shade(point, services) : outside_->shade(point, services);
}

}  // namespace colonray
