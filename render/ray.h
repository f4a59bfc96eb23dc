// Rays and the hit record both ray paths fill (DESIGN.md, "The two ray paths").
#pragma once

#include <array>
#include <cstdint>
#include <initializer_list>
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

// A set of attributes: what a shader reads (Shader::required_attributes()), what a tracer
// binds, what a hit holds.
class AttributeMask {
 public:
  constexpr AttributeMask() = default;
  constexpr AttributeMask(std::initializer_list<Attribute> attributes) {
    for (const Attribute a : attributes) insert(a);
  }
  constexpr bool contains(Attribute a) const { return (bits_ >> static_cast<int>(a)) & 1u; }
  // Whether the two sets share an attribute.
  constexpr bool intersects(AttributeMask other) const { return (bits_ & other.bits_) != 0; }
  constexpr bool empty() const { return bits_ == 0; }
  constexpr void insert(Attribute a) { bits_ |= 1u << static_cast<int>(a); }
  constexpr AttributeMask operator|(AttributeMask other) const { return AttributeMask(bits_ | other.bits_); }
  constexpr AttributeMask& operator|=(AttributeMask other) {
    bits_ |= other.bits_;
    return *this;
  }
  // The attributes of this set that are not in `other`.
  constexpr AttributeMask without(AttributeMask other) const { return AttributeMask(bits_ & ~other.bits_); }
  // Bit i for Attribute i: for stage keys.
  constexpr std::uint32_t bits() const { return bits_; }
  friend constexpr bool operator==(AttributeMask, AttributeMask) = default;

 private:
  constexpr explicit AttributeMask(std::uint32_t bits) : bits_(bits) {}
  std::uint32_t bits_ = 0;
};

struct AttributeSet {
  std::array<float, kAttributeCount> values{};
  AttributeMask valid;  // the attributes values[] holds

  bool has(Attribute a) const { return valid.contains(a); }
  float get(Attribute a) const { return values[static_cast<int>(a)]; }
  void set(Attribute a, float v) {
    values[static_cast<int>(a)] = v;
    valid.insert(a);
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
