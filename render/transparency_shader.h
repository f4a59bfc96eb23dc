// Transparency behind the wall (thesis §5.3.2) and transparency colour mapping (§5.3.3):
// a march into the tissue composited through a transfer function, with the wall's light.
#pragma once

#include <cstdint>
#include <optional>

#include <glm/glm.hpp>

#include "render/behind_wall_probes.h"
#include "render/lit_wall_shader.h"
#include "render/phong_shader.h"
#include "render/shading.h"
#include "render/transfer_function.h"

namespace colonray {

enum class TransparencyMode : std::uint8_t {
  kTransparent,  // §5.3.2
  kColorMapping  // §5.3.3
};

struct TransparencyParams {
  TransparencyMode mode = TransparencyMode::kTransparent;
  MarchParams march;
  glm::vec3 behind_color{0.0f};  // what shows through where the composite is transparent
};

// The march runs along the primary ray into the tissue from the hit. Each sample is lit
// like the wall at the hit (its D and S: tissue behind a thin wall gets the wall's light;
// gradients in noisy tissue are no normals), so with the composite (C, A):
//   kTransparent:  clamp(C ⊙ D + A·S + (1 − A)·behind_color)
//   kColorMapping: clamp((C + (1 − A)·wall colour) ⊙ D + S)   — the wall stays opaque,
//                  the composite is its texture, the Phong shading keeps the shape.
// A transfer function that is opaque at the first sample with the wall colour gives the
// base Phong image exactly (both modes).
class TransparencyShader final : public WallColorShader {
 public:
  TransparencyShader(const TransparencyParams& params, TransferFunction transfer, const PhongShader& base);
  WallLook look(const ShadingPoint& point, const ShadingServices& services) const override;
  glm::vec3 shade(const ShadingPoint& point, const ShadingServices& services) const override;
  Composite composite(const ShadingPoint& point, const ShadingServices& services) const;
  const TransparencyParams& params() const { return params_; }

 private:
  TransparencyParams params_;
  TransferFunction transfer_;
  std::optional<WallParallelKernel> kernel_;
};

}  // namespace colonray
