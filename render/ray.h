// Rays and the hit record both ray paths fill (DESIGN.md, "The two ray paths").
#pragma once

#include <array>
#include <cstdint>
#include <limits>

#include <glm/glm.hpp>

namespace colonray {

// A ray in world LPS millimetres. `direction` is unit length, so t is a distance in mm.
struct Ray {
  glm::dvec3 origin{0.0};
  glm::dvec3 direction{0.0, 0.0, 1.0};
  double tnear = 0.0;
  double tfar = std::numeric_limits<double>::infinity();
};

// Per-hit surface attributes. The mesh path interpolates them from vertex properties
// (meshing/surface_mesh.h names), the implicit path evaluates them at the hit.
enum class Attribute : std::uint8_t {
  kShapeIndex = 0,     // [0, 1]
  kCurvedness,         // mm^-1
  kContrast,           // cluster id as float (nearest vertex on the mesh path), 0 = none
  kContrastPeak,       // HU
  kAmbientOcclusion,   // [0, 1], 1 = unoccluded (baked)
  kDisplacement,       // mm
  kWallThickness,      // mm
  kCount
};
inline constexpr int kAttributeCount = static_cast<int>(Attribute::kCount);

struct AttributeSet {
  std::array<float, kAttributeCount> values{};
  std::uint32_t valid = 0;  // bit i set: values[i] holds attribute i

  bool has(Attribute a) const { return (valid >> static_cast<int>(a)) & 1u; }
  float get(Attribute a) const { return values[static_cast<int>(a)]; }
  void set(Attribute a, float v) {
    values[static_cast<int>(a)] = v;
    valid |= 1u << static_cast<int>(a);
  }
};

inline constexpr std::uint32_t kInvalidPrimitive = std::numeric_limits<std::uint32_t>::max();

struct SurfaceHit {
  bool hit = false;
  double t = std::numeric_limits<double>::infinity();  // mm along the unit ray
  glm::dvec3 position{0.0};          // world mm
  glm::dvec3 normal{0.0};            // shading normal, unit, into the lumen
  glm::dvec3 geometric_normal{0.0};  // unit, into the lumen (face normal or gradient)
  std::uint32_t primitive = kInvalidPrimitive;  // triangle (mesh) or cell (implicit)
  glm::vec2 barycentric{0.0f};       // mesh path: Embree's u, v (u weights vertex 1)
  AttributeSet attributes;
};

}  // namespace colonray
