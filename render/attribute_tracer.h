// A tracer that adds hit attributes its inner tracer does not provide, by evaluating
// them at each hit (the implicit path's volumetric shape index and curvedness, or a
// volume probe), so shaders see the same AttributeSet on both ray paths.
#pragma once

#include <functional>
#include <memory>

#include "render/tracer.h"

namespace colonray {

class AttributeEvaluatingTracer final : public SurfaceTracer {
 public:
  // `evaluate` fills attributes of a hit (hit.hit is true); it must be thread-safe.
  using Evaluator = std::function<void(SurfaceHit& hit)>;
  AttributeEvaluatingTracer(std::shared_ptr<const SurfaceTracer> inner, Evaluator evaluate)
      : inner_(std::move(inner)), evaluate_(std::move(evaluate)) {}

  void intersect(std::span<const Ray> rays, std::span<SurfaceHit> hits) const override {
    inner_->intersect(rays, hits);
    for (SurfaceHit& hit : hits) {
      if (hit.hit) evaluate_(hit);
    }
  }
  // Occlusion needs no attributes.
  void occluded(std::span<const Ray> rays, std::span<std::uint8_t> occluded) const override {
    inner_->occluded(rays, occluded);
  }
  void occluded_coherent(std::span<const Ray> rays, std::span<std::uint8_t> occluded) const override {
    inner_->occluded_coherent(rays, occluded);
  }
  double secondary_ray_offset() const override { return inner_->secondary_ray_offset(); }
  std::string_view name() const override { return inner_->name(); }

 private:
  std::shared_ptr<const SurfaceTracer> inner_;
  Evaluator evaluate_;
};

}  // namespace colonray
