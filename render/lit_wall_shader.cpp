#include "render/lit_wall_shader.h"

#include <span>

namespace colonray {
namespace {

// The wall colour of the ambient + diffuse probe: D·kDiffuseProbe stays below Phong's
// clamp at 1 for D < 1/kDiffuseProbe (four times the ViewForum light).
constexpr float kDiffuseProbe = 0.25f;

}  // namespace

PhongLightingProbe::PhongLightingProbe(const PhongShader& base)
    : wall_color_(base.params().wall_color),
      background_(base.params().background),
      base_(std::make_unique<PhongShader>(base)) {}

WallLighting PhongLightingProbe::evaluate(const ShadingPoint& point, const ShadingServices& services) const {
  const ShadingPoint* one[1] = {&point};
  glm::vec3 diffuse, specular;
  base_->shade_block_split(one, services, kDiffuseProbe, std::span<glm::vec3>(&diffuse, 1),
                           std::span<glm::vec3>(&specular, 1));
  return {diffuse / kDiffuseProbe, specular};
}

glm::vec3 lit_wall(const WallLighting& lighting, const glm::vec3& color, float gain) {
  return glm::clamp(color * lighting.diffuse * gain + lighting.specular, glm::vec3(0.0f), glm::vec3(1.0f));
}

WallLook WallColorShader::look(const ShadingPoint&, const ShadingServices&) const {
  return {probe_.wall_color(), 1.0f};
}

glm::vec3 WallColorShader::shade(const ShadingPoint& point, const ShadingServices& services) const {
  const WallLook l = look(point, services);
  return lit_wall(probe_.evaluate(point, services), l.color, l.light_gain);
}

}  // namespace colonray
