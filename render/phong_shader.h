// Phong shading (thesis §2.3.4, eq. of figure 2.13) and the ViewForum baseline (§4.2).
//
//   I = ka·Ia·C + Σ_l I_l [kd·C·(N·L_l) + ks·(N·H_l)^ns]
//
// with RGB coefficients (thesis §2.4: "replacing the constants k with an RGB vector"),
// C the wall colour (it multiplies the ambient and the diffuse terms, not the specular
// highlight), L_l the unit direction to light l, V = -ray direction the unit direction
// to the viewer and H_l = normalize(L_l + V) the halfway vector. N·L is clamped at 0,
// and a light with N·L <= 0 adds no highlight either. Two-sided: where the camera sees
// the back of the surface (geometric normal · V < 0) both normals are flipped to face
// the viewer, so the outside of the mesh shades like the inside. The result is clamped
// to [0, 1] per channel (linear RGB, shading.h).
//
// Lighting-model extensions (thesis chapter 5, docs/lighting.md), all off by default:
//  - rim light (§5.1.5): + strength · r^exponent · C, with r one of
//      r   = 1 − |I·N|          I the unit vector from the point to the camera (−ray dir)
//      r′  = 1 − |V·N|          V the inverted view plane normal
//      r″  = clamp(r − (1 − |I·V|), 0, 1) = clamp(|I·V| − |I·N|, 0, 1)
//      r″ printed = r + 1 − |I·V|
//    The thesis's text says the last term of r″ removes the view-plane bias of r "by
//    subtracting"; the printed formula adds 1 − |I·V|, which grows towards the image
//    border and doubles the bias on a surface facing the camera. The default r″ is the
//    subtracting form (it removes that bias exactly); the printed one stays selectable
//    (docs/lighting.md works both through on a tube and a facing disc).
//  - hard shadows (§5.2.1): a light's diffuse and specular terms count only if a shadow
//    ray from p + offset·Ng towards the light (to its distance minus twice the offset)
//    meets no surface; the rays of all lights of a whole block of points (shade_block)
//    go to the tracer in one batch. A shadowed point keeps the ambient (and rim) term only.
//  - ambient occlusion (§5.2.2): the ambient term times 1 − strength·(1 − ao), with ao
//    traced per pixel (render/ambient_occlusion.h) or read from the hit's baked
//    Attribute::kAmbientOcclusion. The factor is also written to ShadingPoint::ao_out.
// N, Ng are the normals turned to the viewer (two-sided); offset = tracer's
// secondary_ray_offset().
#pragma once

#include <algorithm>
#include <array>
#include <cstdint>
#include <memory>
#include <span>
#include <vector>

#include <glm/glm.hpp>

#include "render/ambient_occlusion.h"
#include "render/light.h"
#include "render/lights.h"
#include "render/shading.h"

namespace colonray {

enum class RimVariant : std::uint8_t { kR, kRPrime, kRDoublePrime, kRDoublePrimePrinted };

struct RimParams {
  bool enabled = false;
  RimVariant variant = RimVariant::kR;
  float strength = 0.4f;   // the thesis's "constant", >= 0
  double exponent = 1.0;   // > 0; 1 is the thesis's linear term
};

// r, r′, r″ or the printed r″ for unit I (to the camera), N (normal) and V (inverted view plane normal).
double rim_factor(RimVariant variant, const glm::dvec3& to_camera, const glm::dvec3& normal,
                  const glm::dvec3& inverted_view_normal);

// Shadow and AO queries a Phong shader makes through ShadingServices::tracer.
struct PhongOcclusion {
  bool shadows = false;                    // every light casts hard shadows
  std::shared_ptr<const AoSampler> ao;     // per-pixel AO; null: none
  bool baked_ao = false;                   // read Attribute::kAmbientOcclusion instead
  float baked_strength = 1.0f;             // strength for baked AO
};

struct PhongParams {
  glm::vec3 wall_color{1.0f};     // C, linear RGB
  glm::vec3 ambient_light{0.0f};  // Ia, linear RGB
  glm::vec3 ka{1.0f};             // ambient coefficient
  glm::vec3 kd{1.0f};             // diffuse coefficient
  glm::vec3 ks{0.0f};             // specular coefficient
  double shininess = 20.0;        // ns, > 0
  glm::vec3 background{0.0f};     // where rays miss
  RimParams rim;                  // §5.1.5, off by default
};

class PhongShader final : public Shader {
 public:
  // Throws InvalidInput if a colour or coefficient is negative or not finite, the
  // shininess is not positive and finite, or a light is null.
  // Shadows or per-pixel AO need services.tracer at shading time (InternalError if null).
  PhongShader(const PhongParams& params, std::vector<std::shared_ptr<const Light>> lights,
              PhongOcclusion occlusion = {});

  glm::vec3 shade(const ShadingPoint& point, const ShadingServices& services) const override;
  // Phong with `wall_color` in place of params().wall_color (the curvature shader's
  // colours); everything else as shade().
  glm::vec3 shade_with_color(const ShadingPoint& point, const ShadingServices& services,
                             const glm::vec3& wall_color) const;
  // A block at once: the shadow rays of all its points in one tracer call.
  void shade_block(std::span<const ShadingPoint* const> points, const ShadingServices& services,
                   std::span<glm::vec3> colors) const override;
  // The block with a wall colour per point (at most kMaxBlockPoints points).
  void shade_block_with_colors(std::span<const ShadingPoint* const> points, const ShadingServices& services,
                               std::span<const glm::vec3> walls, std::span<glm::vec3> colors) const;
  static constexpr std::size_t kMaxBlockPoints = 16;
  // The lighting split the behind-the-wall shaders compose (render/behind_wall.h), from
  // one pass of lights, shadow rays and AO: per point, `diffuse` is what shade_block
  // gives for a wall of colour `probe_wall` with ks = 0 and `specular` what it gives
  // for a black wall, both clamped to [0, 1] as shade_block clamps (at most
  // kMaxBlockPoints points).
  void shade_block_split(std::span<const ShadingPoint* const> points, const ShadingServices& services,
                         float probe_wall, std::span<glm::vec3> diffuse, std::span<glm::vec3> specular) const;
  // Any number of points, each with the wall colour wall_of(point): what a shader that
  // only changes the wall colour (curvature, lesions) does in its shade_block.
  template <typename WallOf>
  void shade_block_with(std::span<const ShadingPoint* const> points, const ShadingServices& services,
                        std::span<glm::vec3> colors, const WallOf& wall_of) const {
    std::array<glm::vec3, kMaxBlockPoints> walls;
    for (std::size_t first = 0; first < points.size(); first += kMaxBlockPoints) {
      const std::size_t n = std::min(kMaxBlockPoints, points.size() - first);
      for (std::size_t i = 0; i < n; ++i) walls[i] = wall_of(*points[first + i]);
      shade_block_with_colors(points.subspan(first, n), services, std::span<const glm::vec3>(walls.data(), n),
                              colors.subspan(first, n));
    }
  }
  // Attribute::kAmbientOcclusion when the AO is baked.
  AttributeMask required_attributes() const override;
  // Per-pixel AO rays run at most the sampler's max distance from the hit; shadow rays
  // end at their light: bounded for point lights and lights at the camera, not for
  // directional or tube lights (false).
  bool extend_reach(RayReach& reach) const override;
  const PhongOcclusion& occlusion() const { return occlusion_; }
  glm::vec3 background() const override { return params_.background; }

  const PhongParams& params() const { return params_; }
  std::span<const std::shared_ptr<const Light>> lights() const { return lights_; }

 private:
  // The Phong sum for walls[p]; with `specular_out`, the highlight goes there instead of
  // into `colors` (shade_block_split).
  void block_kernel(std::span<const ShadingPoint* const> points, const ShadingServices& services,
                    std::span<const glm::vec3> walls, std::span<glm::vec3> colors, glm::vec3* specular_out) const;

  PhongParams params_;
  std::vector<std::shared_ptr<const Light>> lights_;
  LightSet light_set_;  // lights_ as a closed set, for the block kernel
  PhongOcclusion occlusion_;
  int integer_shininess_ = 0;  // > 0: shininess is this integer (fast power)
  glm::dvec3 ambient_{0.0};    // ka·Ia (times C at shading time)
  glm::dvec3 diffuse_{0.0};    // kd (times C at shading time)
  glm::dvec3 specular_{0.0};   // ks
};

// The Philips ViewForum look the thesis benchmarks against (§4.2): Phong with a dark
// yellow ambient term and one slightly yellow, high-intensity directional light along
// the view plane normal. The thesis gives no numbers; these defaults are chosen to look
// like its figure 4.2 and a CT-colonography fly-through: a pinkish-beige wall, lit
// head-on, with a moderate highlight where the wall faces the camera.
struct ViewForumParams {
  glm::vec3 wall_color{0.85f, 0.55f, 0.48f};     // pinkish beige
  glm::vec3 ambient_light{0.30f, 0.22f, 0.07f};  // dark yellow
  glm::vec3 light_color{1.0f, 0.95f, 0.80f};     // slightly yellow
  float light_intensity = 1.1f;                  // high: saturates only in highlights
  float ka = 1.0f;
  float kd = 0.75f;
  float ks = 0.25f;
  double shininess = 20.0;
  glm::vec3 background{0.0f};
};

// The Phong parameters of the ViewForum look (lights excluded).
PhongParams viewforum_phong_params(const ViewForumParams& params);
// The ViewForum shader: Phong with viewforum_phong_params() and one DirectionalLight
// following the view plane normal with intensity light_color · light_intensity.
// Throws InvalidInput for the same reasons as PhongShader.
std::unique_ptr<PhongShader> make_viewforum_shader(const ViewForumParams& params = {});
// The ViewForum Phong parameters with other lights, rim and occlusion (lighting models).
std::unique_ptr<PhongShader> make_viewforum_shader(const ViewForumParams& params,
                                                   std::vector<std::shared_ptr<const Light>> lights,
                                                   const RimParams& rim, PhongOcclusion occlusion);

}  // namespace colonray
