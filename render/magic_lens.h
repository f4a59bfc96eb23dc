#pragma once

#include <cstdint>
#include <memory>

#include <glm/glm.hpp>

#include "render/shading.h"

namespace colonray {

// Magic lens (§3.3.3): `inside` within a screen-space disc (pixel centre distance to
// center_px below radius_px) or a world-space sphere (hit within radius_mm of center);
// `outside` elsewhere, so pixels outside are exactly the outside shader's.
struct MagicLensParams {
  enum class Shape : std::uint8_t { kDisc, kSphere } shape = Shape::kDisc;
  glm::dvec2 center_px{256.0, 256.0};
  double radius_px = 96.0;
  glm::dvec3 center{0.0};
  double radius_mm = 10.0;
};

class MagicLensShader final : public Shader {
 public:
  // Throws InvalidInput for a null shader or a radius that is not positive and finite.
  MagicLensShader(const MagicLensParams& params, std::unique_ptr<Shader> inside, std::unique_ptr<Shader> outside);
  bool in_lens(const ShadingPoint& point) const;
  glm::vec3 shade(const ShadingPoint& point, const ShadingServices& services) const override;
  glm::vec3 background() const override { return outside_->background(); }
  AttributeMask required_attributes() const override {
    return inside_->required_attributes() | outside_->required_attributes();
  }
  // Either shader may shade any hit, so the reach must hold both shaders' rays. Each
  // only widens the region, so widening it by one and then the other holds both.
  bool extend_reach(RayReach& reach) const override {
    return inside_->extend_reach(reach) && outside_->extend_reach(reach);
  }

 private:
  MagicLensParams params_;
  std::unique_ptr<Shader> inside_;
  std::unique_ptr<Shader> outside_;
};

}  // namespace colonray
