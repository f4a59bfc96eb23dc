// The interface both ray paths implement: closest-hit and occlusion queries against
// the colon surface. The mesh path (Embree over the marching-cubes mesh) and the
// implicit path (iso-surface caster in the volume) are interchangeable behind it, so
// cameras, integrators and shading are shared and their images differ only where
// their surfaces differ.
#pragma once

#include <cstdint>
#include <span>
#include <string_view>

#include "render/ray.h"

namespace colonray {

class SurfaceTracer {
 public:
  virtual ~SurfaceTracer() = default;

  // Closest hit of each ray within [tnear, tfar]; hits[i] answers rays[i]. Rays must
  // have unit directions. Any batch size; implementations group rays into packets.
  // Thread-safe: called concurrently from the tile workers.
  virtual void intersect(std::span<const Ray> rays, std::span<SurfaceHit> hits) const = 0;

  // occluded[i] = 1 if the surface crosses ray i within [tnear, tfar], else 0.
  // Thread-safe.
  virtual void occluded(std::span<const Ray> rays, std::span<std::uint8_t> occluded) const = 0;

  // occluded() for a batch of coherent packets: each 16 rays neighbouring points' rays
  // towards one light (a block's shadow rays), which a tracer may traverse together.
  // The same results as occluded(); the default calls it.
  virtual void occluded_coherent(std::span<const Ray> rays, std::span<std::uint8_t> occluded) const {
    this->occluded(rays, occluded);
  }

  // Distance (mm) to move the origin of a secondary ray off the surface along the
  // normal to avoid self-intersection; scaled to the scene, never a bare constant.
  virtual double secondary_ray_offset() const = 0;

  // "mesh" or "implicit".
  virtual std::string_view name() const = 0;
};

}  // namespace colonray
