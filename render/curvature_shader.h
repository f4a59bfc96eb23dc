// Curvature visualization (thesis §6.2): the ViewForum Phong look with the wall colour
// taken from the hit's shape index or curvedness, or the plain wall with Yoshida-style
// polyp candidates tinted.
//
// Composition, not a copy of Phong: the colour of a hit is PhongShader::shade_with_color
// with C = the colour below, so the lights, rim, shadows and ambient occlusion of the
// caller's Phong shader apply unchanged (one set of shadow and AO rays a hit).
//
// Colours per mode (src/core/colormap.h):
//  - kShapeIndex: C = shape_index_colormap()(SI): cup blue, saddle white, cap red.
//  - kCurvedness: C = curvedness_colormap(curvedness_max)(CV).
//  - kPolypHighlight: C = the wall colour, mixed towards highlight.color by
//    highlight.strength where SI ∈ [si_min, si_max] AND CV ∈ [cv_min, cv_max] mm⁻¹
//    (defaults: Yoshida's seed window of DESIGN.md, SI 0.9–1.0, CV 0.08–0.20 mm⁻¹, radii of
//    curvature 5–12.5 mm).
// The attributes come from SurfaceHit::attributes: on the mesh path from vertex properties
// through MeshTracer's bindings (default_attribute_bindings(required_attributes())), on
// the implicit path from set_volumetric_curvature_attributes() below, per hit.
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include <glm/glm.hpp>

#include "features/shape_index.h"
#include "src/core/colormap.h"
#include "render/light.h"
#include "render/phong_shader.h"
#include "render/ray.h"
#include "render/shading.h"

namespace colonray {

enum class CurvatureColoring : std::uint8_t { kShapeIndex, kCurvedness, kPolypHighlight };

struct PolypHighlightParams {
  double si_min = 0.9;
  double si_max = 1.0;
  double cv_min = 0.08;                  // mm⁻¹
  double cv_max = 0.20;                  // mm⁻¹
  glm::vec3 color{0.10f, 0.75f, 0.20f};  // linear RGB, a green that stands out on the pink wall
  float strength = 0.8f;                 // 0: wall colour, 1: color
};

// True if (si, cv) lies in the highlight window, bounds included. Compared in float, the
// precision of hit attributes and vertex properties, so that a value written as 0.2 is
// inside a window ending at 0.2.
bool is_polyp_candidate(double shape_index, double curvedness, const PolypHighlightParams& params);

struct CurvatureShaderParams {
  CurvatureColoring coloring = CurvatureColoring::kShapeIndex;
  double curvedness_max = 0.25;  // mm⁻¹, top of the curvedness colour map
  PolypHighlightParams highlight;
};

class CurvatureShader final : public Shader {
 public:
  // `phong` and `lights` are those of the Phong look to modulate (its wall colour is the
  // base of the polyp highlight mode). Throws InvalidInput for what PhongShader rejects,
  // a curvedness_max that is not positive and finite, highlight bounds that are not
  // finite or reversed, a highlight colour that is negative or not finite, or a strength
  // outside [0, 1].
  CurvatureShader(const CurvatureShaderParams& params, const PhongParams& phong,
                  std::vector<std::shared_ptr<const Light>> lights, PhongOcclusion occlusion = {});

  // Phong with the wall colour of surface_color(). Throws InternalError if the hit lacks
  // an attribute required_attributes() asked for (the pipeline must bind them).
  glm::vec3 shade(const ShadingPoint& point, const ShadingServices& services) const override;
  void shade_block(std::span<const ShadingPoint* const> points, const ShadingServices& services,
                   std::span<glm::vec3> colors) const override;
  glm::vec3 background() const override { return background_; }
  // kShapeIndex mode: Attribute::kShapeIndex; kCurvedness: Attribute::kCurvedness; the
  // highlight: both; plus Attribute::kAmbientOcclusion for baked AO.
  AttributeMask required_attributes() const override;
  // Shape index (cup ... cap) or curvedness (mm⁻¹) ticks under the mode's colour map.
  std::optional<ShaderLegend> legend() const override;
  // Phong's rays (the colour comes from attributes, not from rays).
  bool extend_reach(RayReach& reach) const override { return phong_->extend_reach(reach); }

  // The wall colour (linear RGB) this shader gives a hit with these attributes.
  glm::vec3 surface_color(const AttributeSet& attributes) const;
  const CurvatureShaderParams& params() const { return params_; }
  // The colour map of the current mode (the shape index map in the highlight mode), for
  // the legend.
  const Colormap& colormap() const { return colormap_; }

 private:
  CurvatureShaderParams params_;
  glm::vec3 wall_color_;
  glm::vec3 background_;
  Colormap colormap_;
  std::unique_ptr<PhongShader> phong_;
};

// The legend of the colours `params` paint (what CurvatureShader::legend() gives),
// without building a shader. Throws InvalidInput for the parameters the shader rejects.
ShaderLegend curvature_legend(const CurvatureShaderParams& params);

// The ViewForum look (render/phong_shader.h) with curvature colours.
std::unique_ptr<CurvatureShader> make_viewforum_curvature_shader(
    const CurvatureShaderParams& params = {}, const ViewForumParams& viewforum = {});
// The same with other lights, rim and occlusion (the lighting models of [lighting]).
std::unique_ptr<CurvatureShader> make_viewforum_curvature_shader(
    const CurvatureShaderParams& params, const ViewForumParams& viewforum,
    std::vector<std::shared_ptr<const Light>> lights, const RimParams& rim, PhongOcclusion occlusion);

// For the implicit ray path: evaluates the volumetric curvature (features/shape_index.h) at
// hit.position and sets Attribute::kShapeIndex and/or Attribute::kCurvedness on
// hit.attributes, as the bits of `mask` ask (other bits are ignored). A hit whose point is
// undefined for the volume (zero gradient) gets the planar values, SI 0.5 and CV 0. Does
// nothing for a miss. Thread-safe for distinct hits; allocates nothing.
void set_volumetric_curvature_attributes(const VolumetricCurvature& curvature, AttributeMask mask,
                                         SurfaceHit& hit);

}  // namespace colonray
