// Shading: how a hit becomes a colour. One implementation serves both ray paths.
//
// A Shader sees the hit record and may issue its own queries through ShadingServices
// (shadow and ambient-occlusion rays through the same tracer that found the hit, so
// the implicit path has a reference for those too; the volume for behind-the-wall
// probes). Colours are linear RGB in [0, 1] before the film's sRGB encoding.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>
#include <span>

#include <glm/glm.hpp>

#include "render/colormap.h"
#include "render/ray.h"
#include "render/ray_reach.h"

namespace colonray {

class SurfaceTracer;
class Volume;

// Everything known about one primary hit.
struct ShadingPoint {
  const Ray& ray;                 // the primary ray (unit direction)
  const SurfaceHit& hit;          // hit.hit is true
  glm::dvec3 view_plane_normal;   // unit, from the viewer into the scene
  int pixel_x = 0;                // for per-pixel seeded sampling
  int pixel_y = 0;
  // Where a shader with ambient occlusion writes the unoccluded fraction of this point
  // ([0, 1], 1 = open), for the "ao" AOV; null when nobody asked.
  float* ao_out = nullptr;
  // Where a shader with shadows writes the fraction of its lights that reach this point
  // ([0, 1], 1 = lit by all), for the "shadow" AOV; null when nobody asked.
  float* shadow_out = nullptr;
  // Where a behind-the-wall shader writes the depth its probe found (mm along its probe
  // from the hit: threshold projection, wall thickness, the opacity-weighted mean depth
  // of a transparency composite), for the "probe_depth" AOV; left NaN when the probe finds
  // nothing; null when nobody asked.
  float* probe_depth_out = nullptr;
};

// What shaders may query besides the hit.
struct ShadingServices {
  const SurfaceTracer* tracer = nullptr;  // occlusion queries (shadows, AO)
  const Volume* volume = nullptr;         // HU volume in world geometry, may be null
  std::uint64_t seed = 0;                 // seeds per-pixel sampling
};

// The colour map a shader paints the wall with, for a legend image (`[output] legend`).
struct ShaderLegend {
  Colormap map;
  std::vector<LegendTick> ticks;
  std::string title;  // what the colours mean, with the unit, e.g. "curvedness (1/mm)"
};

class Shader {
 public:
  virtual ~Shader() = default;
  // Linear RGB of a hit. Thread-safe (called concurrently from tile workers).
  virtual glm::vec3 shade(const ShadingPoint& point, const ShadingServices& services) const = 0;
  // The hits of one block of pixels (the integrator's 4 x 4, at most 16) at once, so a
  // shader can send the block's shadow rays as one batch (coherent packets). The
  // result must equal shade() point by point; the default calls it.
  virtual void shade_block(std::span<const ShadingPoint* const> points, const ShadingServices& services,
                           std::span<glm::vec3> colors) const {
    for (std::size_t i = 0; i < points.size(); ++i) colors[i] = shade(*points[i], services);
  }
  // Linear RGB where the primary ray hits nothing.
  virtual glm::vec3 background() const { return glm::vec3(0.0f); }
  // Bit mask of Attribute values (1u << Attribute) the shader reads from hits, so the
  // pipeline computes only those.
  virtual AttributeMask required_attributes() const { return {}; }
  // The colour map of the wall colour, when the shader colours the wall by a value.
  virtual std::optional<ShaderLegend> legend() const { return std::nullopt; }
  // Widens `reach`, a region holding the frame's primary rays (render/ray_reach.h), to
  // hold every ray the shader traces for hits inside it, and returns true; returns
  // false when it cannot bound them, and then the whole surface stays traceable. The
  // default (false) is right for any shader.
  virtual bool extend_reach(RayReach& reach) const {
    static_cast<void>(reach);
    return false;
  }
};

}  // namespace colonray
