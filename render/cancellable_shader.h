// A shader that stops a frame when a flag is raised: the viewer's "a new input cancels
// the refinement of the old view". It forwards everything to the wrapped shader and,
// before each block of hits, throws RenderCancelled if the flag is set; the exception
// leaves render_frame through its workers like any shader exception, so a cancelled
// frame is never returned half-drawn.
#pragma once

#include <atomic>
#include <stdexcept>

#include "render/shading.h"

namespace colonray {

class RenderCancelled : public std::runtime_error {
 public:
  RenderCancelled() : std::runtime_error("render cancelled") {}
};

class CancellableShader final : public Shader {
 public:
  // `inner` and `cancel` outlive the shader.
  CancellableShader(const Shader& inner, const std::atomic<bool>& cancel) : inner_(inner), cancel_(cancel) {}

  glm::vec3 shade(const ShadingPoint& point, const ShadingServices& services) const override {
    check();
    return inner_.shade(point, services);
  }
  void shade_block(std::span<const ShadingPoint* const> points, const ShadingServices& services,
                   std::span<glm::vec3> colors) const override {
    check();
    inner_.shade_block(points, services, colors);
  }
  glm::vec3 background() const override { return inner_.background(); }
  AttributeMask required_attributes() const override { return inner_.required_attributes(); }
  std::optional<ShaderLegend> legend() const override { return inner_.legend(); }
  bool extend_reach(RayReach& reach) const override { return inner_.extend_reach(reach); }

 private:
  void check() const {
    if (cancel_.load(std::memory_order_relaxed)) throw RenderCancelled();
  }
  const Shader& inner_;
  const std::atomic<bool>& cancel_;
};

}  // namespace colonray
