#include "render/transparency_shader.h"

#include <utility>

#include "render/behind_wall_internal.h"

namespace colonray {
namespace {

using behind_wall_internal::check_color;
using behind_wall_internal::volume_of;

}  // namespace

TransparencyShader::TransparencyShader(const TransparencyParams& params, TransferFunction transfer,
                                       const PhongShader& base)
    : WallColorShader(base), params_(params), transfer_(std::move(transfer)) {
  check_march_params(params.march);
  check_color(params.behind_color, "transparency behind colour");
}

Composite TransparencyShader::composite(const ShadingPoint& point, const ShadingServices& services) const {
  const Volume& volume = volume_of(services);
  const WorldSampler sampler(volume);
  const MarchParams m = march_in_mm(params_.march, sampler.min_spacing());
  std::optional<WallParallelKernel> kernel;
  if (m.filter != WallFilter::kNone) {
    kernel.emplace(m.filter, m.filter_spacing_mm > 0.0 ? m.filter_spacing_mm : sampler.min_spacing(), m.filter_sigma);
  }
  return composite_behind(sampler, transfer_, point.hit.position, point.ray.direction, point.hit.normal, m,
                          kernel ? &*kernel : nullptr);
}

WallLook TransparencyShader::look(const ShadingPoint& point, const ShadingServices& services) const {
  const Composite c = composite(point, services);
  if (point.probe_depth_out) *point.probe_depth_out = c.depth_mm;
  return {c.color + (1.0f - c.opacity) * probe_.wall_color(), 1.0f};
}

glm::vec3 TransparencyShader::shade(const ShadingPoint& point, const ShadingServices& services) const {
  if (params_.mode == TransparencyMode::kColorMapping) return WallColorShader::shade(point, services);
  const Composite c = composite(point, services);
  if (point.probe_depth_out) *point.probe_depth_out = c.depth_mm;
  const WallLighting l = probe_.evaluate(point, services);
  const glm::vec3 color = c.color * l.diffuse + c.opacity * l.specular + (1.0f - c.opacity) * params_.behind_color;
  return glm::clamp(color, glm::vec3(0.0f), glm::vec3(1.0f));
}

}  // namespace colonray
