// Lesion visualization: the ViewForum Phong look with the wall colour taken from the
// flat-lesion dilation (thesis §6.4.2, figure 6.14: how far the dilated surface moved) or
// from the contrast clusters (§6.5, figures 6.15-6.19: the wall near a kept cluster,
// tinted by the cluster's peak HU).
//
// Same composition as render/curvature_shader.h: Phong is linear in the wall colour C
// before its clamp, so colour = clamp(C ⊙ D + S) with D and S from two Phong probes; the
// lighting and highlight are exactly the ViewForum ones.
//
//  - kDilation: C = mix(wall, displacement_colormap(max)(d), w), d the displacement
//    (Attribute::kDisplacement, mm, >= 0: how far the surface moved into the lumen),
//    w = clamp(d / (0.1 · max), 0, 1) so the undisplaced wall keeps its colour and the map
//    takes over within the first tenth of the range.
//  - kContrast: where the contrast label (Attribute::kContrast) is non-zero,
//    C = mix(wall, contrast_colormap(lo, hi)(peak), strength), peak the cluster's peak HU
//    (Attribute::kContrastPeak); elsewhere the wall colour.
// Attributes come from vertex properties on the mesh path (MeshTracer bindings) and are
// evaluated per hit on the implicit path (pipeline).
#pragma once

#include <cstdint>
#include <memory>
#include <span>
#include <vector>

#include <glm/glm.hpp>

#include "src/core/colormap.h"
#include "render/light.h"
#include "render/phong_shader.h"
#include "render/shading.h"

namespace colonray {

enum class LesionColoring : std::uint8_t { kDilation, kContrast };

struct LesionShaderParams {
  LesionColoring coloring = LesionColoring::kDilation;
  double dilation_max_mm = 4.0;                  // top of the displacement map, mm
  float contrast_strength = 0.85f;               // 0: wall colour, 1: the map
  double contrast_hu_min = 100.0;                // the contrast map's range, HU
  double contrast_hu_max = 800.0;
};

// Sequential map for displacements 0..max_mm (ColorBrewer YlOrRd, 9 classes): light yellow
// for a small rise, dark red at max. Throws InvalidInput unless max_mm is positive, finite.
Colormap displacement_colormap(double max_mm = 4.0);
// Sequential map for contrast peak values lo..hi HU (ColorBrewer PuBu, 9 classes, from its
// third class so that the lowest value still stands out on the pink wall). Throws
// InvalidInput unless lo < hi, both finite.
Colormap contrast_colormap(double lo_hu = 100.0, double hi_hu = 800.0);

class LesionShader final : public Shader {
 public:
  // Throws InvalidInput for what PhongShader rejects, a dilation_max_mm that is not
  // positive and finite, a contrast strength outside [0, 1] or a reversed HU range.
  // `phong`, `lights` and `occlusion` are the Phong look (lights, rim, shadows, AO) the
  // lesion colour replaces the wall colour of.
  LesionShader(const LesionShaderParams& params, const PhongParams& phong,
               std::vector<std::shared_ptr<const Light>> lights, PhongOcclusion occlusion = {});

  // Phong with the wall colour of surface_color().
  glm::vec3 shade(const ShadingPoint& point, const ShadingServices& services) const override;
  void shade_block(std::span<const ShadingPoint* const> points, const ShadingServices& services,
                   std::span<glm::vec3> colors) const override;
  glm::vec3 background() const override { return background_; }
  // kDilation: Attribute::kDisplacement; kContrast: kContrast and kContrastPeak (plus
  // what the Phong look needs: baked AO).
  AttributeMask required_attributes() const override;
  // Phong's rays (the colour comes from attributes, not from rays).
  bool extend_reach(RayReach& reach) const override { return phong_->extend_reach(reach); }

  // The wall colour (linear RGB) for a hit with these attributes. Throws InternalError if
  // a required attribute is missing.
  glm::vec3 surface_color(const AttributeSet& attributes) const;
  const LesionShaderParams& params() const { return params_; }
  const Colormap& colormap() const { return colormap_; }
  // Ticks for the legend of colormap(): every mm (dilation; every 2 mm above 8 mm) or
  // every 100 HU (contrast).
  std::vector<LegendTick> legend_ticks() const;
  // colormap() with legend_ticks(), titled by the map's name.
  std::optional<ShaderLegend> legend() const override;

 private:
  LesionShaderParams params_;
  glm::vec3 wall_color_;
  glm::vec3 background_;
  Colormap colormap_;
  std::unique_ptr<PhongShader> phong_;
};

// The legend of the colours `params` paint (what LesionShader::legend() gives), without
// building a shader. Throws InvalidInput for the parameters the shader rejects.
ShaderLegend lesion_legend(const LesionShaderParams& params);

// The ViewForum look with lesion colours.
std::unique_ptr<LesionShader> make_viewforum_lesion_shader(const LesionShaderParams& params = {},
                                                           const ViewForumParams& viewforum = {});
// The same with other lights, rim and occlusion (the lighting models of [lighting]).
std::unique_ptr<LesionShader> make_viewforum_lesion_shader(const LesionShaderParams& params,
                                                           const ViewForumParams& viewforum,
                                                           std::vector<std::shared_ptr<const Light>> lights,
                                                           const RimParams& rim, PhongOcclusion occlusion);

}  // namespace colonray
