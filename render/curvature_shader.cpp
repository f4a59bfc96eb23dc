#include "render/curvature_shader.h"

#include <algorithm>
#include <array>
#include <cmath>

#include "src/core/check.h"
#include "src/core/errors.h"

namespace colonray {
namespace {

void check_params(const CurvatureShaderParams& p) {
  if (!std::isfinite(p.curvedness_max) || !(p.curvedness_max > 0.0)) {
    throw InvalidInput(concat("curvature shader: curvedness_max ", p.curvedness_max,
                              " mm^-1; expected a positive, finite value"));
  }
  const PolypHighlightParams& h = p.highlight;
  if (!std::isfinite(h.si_min) || !std::isfinite(h.si_max) || !(h.si_min <= h.si_max)) {
    throw InvalidInput(concat("curvature shader: highlight shape index window [", h.si_min, ", ",
                              h.si_max, "]; expected finite bounds, min <= max"));
  }
  if (!std::isfinite(h.cv_min) || !std::isfinite(h.cv_max) || !(h.cv_min <= h.cv_max)) {
    throw InvalidInput(concat("curvature shader: highlight curvedness window [", h.cv_min, ", ",
                              h.cv_max, "] mm^-1; expected finite bounds, min <= max"));
  }
  for (int i = 0; i < 3; ++i) {
    if (!std::isfinite(h.color[i]) || h.color[i] < 0.0f) {
      throw InvalidInput(concat("curvature shader: highlight colour (", h.color.r, ", ", h.color.g,
                                ", ", h.color.b, ") must be finite and non-negative"));
    }
  }
  if (!(h.strength >= 0.0f && h.strength <= 1.0f)) {
    throw InvalidInput(
        concat("curvature shader: highlight strength ", h.strength, "; expected 0 to 1"));
  }
}

// The mode's colour map, after the parameters passed their checks.
Colormap checked_colormap(const CurvatureShaderParams& p) {
  check_params(p);
  return p.coloring == CurvatureColoring::kCurvedness ? curvedness_colormap(p.curvedness_max)
                                                      : shape_index_colormap();
}

float attribute(const AttributeSet& attributes, Attribute a, const char* name) {
  CHECK(attributes.has(a), "the hit has no ", name,
        " attribute; bind the shader's required_attributes() on the tracer");
  return attributes.get(a);
}

}  // namespace

bool is_polyp_candidate(double shape_index, double curvedness, const PolypHighlightParams& params) {
  // In float, the precision of attributes: 0.2f is above 0.2 in double.
  const float si = static_cast<float>(shape_index), cv = static_cast<float>(curvedness);
  return si >= static_cast<float>(params.si_min) && si <= static_cast<float>(params.si_max) &&
         cv >= static_cast<float>(params.cv_min) && cv <= static_cast<float>(params.cv_max);
}

CurvatureShader::CurvatureShader(const CurvatureShaderParams& params, const PhongParams& phong,
                                 std::vector<std::shared_ptr<const Light>> lights, PhongOcclusion occlusion)
    : params_(params),
      wall_color_(phong.wall_color),
      background_(phong.background),
      colormap_(checked_colormap(params)) {
  // The Phong shader validates everything of `phong`; its wall colour is the highlight's base.
  for (int i = 0; i < 3; ++i) {
    if (!std::isfinite(wall_color_[i]) || wall_color_[i] < 0.0f) {
      throw InvalidInput(concat("curvature shader: wall colour (", wall_color_.r, ", ",
                                wall_color_.g, ", ", wall_color_.b,
                                ") must be finite and non-negative"));
    }
  }
  phong_ = std::make_unique<PhongShader>(phong, std::move(lights), std::move(occlusion));
}

AttributeMask CurvatureShader::required_attributes() const {
  const AttributeMask ao = phong_->required_attributes();
  switch (params_.coloring) {
    case CurvatureColoring::kShapeIndex:
      return ao | AttributeMask{Attribute::kShapeIndex};
    case CurvatureColoring::kCurvedness:
      return ao | AttributeMask{Attribute::kCurvedness};
    case CurvatureColoring::kPolypHighlight:
      return ao | AttributeMask{Attribute::kShapeIndex, Attribute::kCurvedness};
  }
  return ao;
}

glm::vec3 CurvatureShader::surface_color(const AttributeSet& attributes) const {
  switch (params_.coloring) {
    case CurvatureColoring::kShapeIndex:
      return colormap_.linear_rgb(attribute(attributes, Attribute::kShapeIndex, "shape_index"));
    case CurvatureColoring::kCurvedness:
      return colormap_.linear_rgb(attribute(attributes, Attribute::kCurvedness, "curvedness"));
    case CurvatureColoring::kPolypHighlight: {
      const double si = attribute(attributes, Attribute::kShapeIndex, "shape_index");
      const double cv = attribute(attributes, Attribute::kCurvedness, "curvedness");
      if (!is_polyp_candidate(si, cv, params_.highlight)) return wall_color_;
      return glm::mix(wall_color_, params_.highlight.color, params_.highlight.strength);
    }
  }
  return wall_color_;
}

glm::vec3 CurvatureShader::shade(const ShadingPoint& point, const ShadingServices& services) const {
  return phong_->shade_with_color(point, services, surface_color(point.hit.attributes));
}

void CurvatureShader::shade_block(std::span<const ShadingPoint* const> points, const ShadingServices& services,
                                 std::span<glm::vec3> colors) const {
  phong_->shade_block_with(points, services, colors,
                           [this](const ShadingPoint& p) { return surface_color(p.hit.attributes); });
}

std::unique_ptr<CurvatureShader> make_viewforum_curvature_shader(
    const CurvatureShaderParams& params, const ViewForumParams& viewforum,
    std::vector<std::shared_ptr<const Light>> lights, const RimParams& rim, PhongOcclusion occlusion) {
  PhongParams phong = viewforum_phong_params(viewforum);
  phong.rim = rim;
  return std::make_unique<CurvatureShader>(params, phong, std::move(lights), std::move(occlusion));
}

std::unique_ptr<CurvatureShader> make_viewforum_curvature_shader(
    const CurvatureShaderParams& params, const ViewForumParams& viewforum) {
  // The ViewForum shader's own parameters and light, reused rather than rebuilt.
  const std::unique_ptr<PhongShader> base = make_viewforum_shader(viewforum);
  std::vector<std::shared_ptr<const Light>> lights(base->lights().begin(), base->lights().end());
  return std::make_unique<CurvatureShader>(params, base->params(), std::move(lights));
}

void set_volumetric_curvature_attributes(const VolumetricCurvature& curvature, AttributeMask mask,
                                         SurfaceHit& hit) {
  if (!hit.hit) return;
  const bool si = mask.contains(Attribute::kShapeIndex);
  const bool cv = mask.contains(Attribute::kCurvedness);
  if (!si && !cv) return;
  const CurvatureSample s = curvature.at(hit.position);
  if (si) hit.attributes.set(Attribute::kShapeIndex, static_cast<float>(s.shape_index));
  if (cv) hit.attributes.set(Attribute::kCurvedness, static_cast<float>(s.curvedness));
}

std::optional<ShaderLegend> CurvatureShader::legend() const { return curvature_legend(params_); }

ShaderLegend curvature_legend(const CurvatureShaderParams& params) {
  const Colormap map = checked_colormap(params);
  if (params.coloring == CurvatureColoring::kCurvedness) {
    return ShaderLegend{map, curvedness_ticks(params.curvedness_max, params.curvedness_max / 5.0),
                        "curvedness (1/mm)"};
  }
  return ShaderLegend{map, shape_index_ticks(),
                      params.coloring == CurvatureColoring::kShapeIndex ? "shape index"
                                                                        : "shape index (polyp window SI and CV tinted)"};
}

}  // namespace colonray
