#include "render/lesion_shader.h"

#include <algorithm>
#include <array>
#include <cmath>

#include "src/core/check.h"
#include "src/core/errors.h"

namespace colonray {
namespace {


glm::vec3 rgb8(int r, int g, int b) { return glm::vec3(r, g, b) / 255.0f; }

std::vector<ColorStop> even_stops(const std::vector<glm::vec3>& colors) {
  std::vector<ColorStop> stops;
  const double n = static_cast<double>(colors.size() - 1);
  for (std::size_t i = 0; i < colors.size(); ++i) stops.push_back({static_cast<double>(i) / n, colors[i]});
  return stops;
}

void check_params(const LesionShaderParams& p) {
  if (!std::isfinite(p.dilation_max_mm) || !(p.dilation_max_mm > 0.0)) {
    throw InvalidInput(concat("lesion shader: dilation_max ", p.dilation_max_mm, " mm; expected a positive, finite value"));
  }
  if (!(p.contrast_strength >= 0.0f && p.contrast_strength <= 1.0f)) {
    throw InvalidInput(concat("lesion shader: contrast strength ", p.contrast_strength, "; expected 0 to 1"));
  }
}

Colormap checked_colormap(const LesionShaderParams& p) {
  check_params(p);
  return p.coloring == LesionColoring::kDilation ? displacement_colormap(p.dilation_max_mm)
                                                 : contrast_colormap(p.contrast_hu_min, p.contrast_hu_max);
}

float attribute(const AttributeSet& attributes, Attribute a, const char* name) {
  CHECK(attributes.has(a), "the hit has no ", name, " attribute; bind the shader's required_attributes() on the tracer");
  return attributes.get(a);
}

}  // namespace

Colormap displacement_colormap(double max_mm) {
  if (!std::isfinite(max_mm) || !(max_mm > 0.0)) {
    throw InvalidInput(concat("displacement colour map: max ", max_mm, " mm; expected a positive, finite value"));
  }
  // ColorBrewer YlOrRd, 9 classes.
  return Colormap("displacement (mm)",
                  even_stops({rgb8(255, 255, 204), rgb8(255, 237, 160), rgb8(254, 217, 118), rgb8(254, 178, 76),
                              rgb8(253, 141, 60), rgb8(252, 78, 42), rgb8(227, 26, 28), rgb8(189, 0, 38),
                              rgb8(128, 0, 38)}),
                  0.0, max_mm);
}

Colormap contrast_colormap(double lo_hu, double hi_hu) {
  if (!std::isfinite(lo_hu) || !std::isfinite(hi_hu) || !(lo_hu < hi_hu)) {
    throw InvalidInput(concat("contrast colour map: range [", lo_hu, ", ", hi_hu, "] HU; expected finite, low < high"));
  }
  // ColorBrewer PuBu, classes 3-9.
  return Colormap("contrast peak (HU)",
                  even_stops({rgb8(208, 209, 230), rgb8(166, 189, 219), rgb8(116, 169, 207), rgb8(54, 144, 192),
                              rgb8(5, 112, 176), rgb8(4, 90, 141), rgb8(2, 56, 88)}),
                  lo_hu, hi_hu);
}

LesionShader::LesionShader(const LesionShaderParams& params, const PhongParams& phong,
                           std::vector<std::shared_ptr<const Light>> lights, PhongOcclusion occlusion)
    : params_(params), wall_color_(phong.wall_color), background_(phong.background), colormap_(checked_colormap(params)) {
  for (int i = 0; i < 3; ++i) {
    if (!std::isfinite(wall_color_[i]) || wall_color_[i] < 0.0f) {
      throw InvalidInput(concat("lesion shader: wall colour (", wall_color_.r, ", ", wall_color_.g, ", ",
                                wall_color_.b, ") must be finite and non-negative"));
    }
  }
  phong_ = std::make_unique<PhongShader>(phong, std::move(lights), std::move(occlusion));
}

AttributeMask LesionShader::required_attributes() const {
  return phong_->required_attributes() | (params_.coloring == LesionColoring::kDilation
                                              ? AttributeMask{Attribute::kDisplacement}
                                              : AttributeMask{Attribute::kContrast, Attribute::kContrastPeak});
}

glm::vec3 LesionShader::surface_color(const AttributeSet& attributes) const {
  if (params_.coloring == LesionColoring::kDilation) {
    const float d = attribute(attributes, Attribute::kDisplacement, "displacement");
    if (!std::isfinite(d) || d <= 0.0f) return wall_color_;
    const float w = std::clamp(static_cast<float>(d / (0.1 * params_.dilation_max_mm)), 0.0f, 1.0f);
    return glm::mix(wall_color_, colormap_.linear_rgb(d), w);
  }
  const float id = attribute(attributes, Attribute::kContrast, "contrast");
  if (!(id > 0.0f)) return wall_color_;
  const float peak = attribute(attributes, Attribute::kContrastPeak, "contrast_peak_hu");
  return glm::mix(wall_color_, colormap_.linear_rgb(peak), params_.contrast_strength);
}

glm::vec3 LesionShader::shade(const ShadingPoint& point, const ShadingServices& services) const {
  return phong_->shade_with_color(point, services, surface_color(point.hit.attributes));
}

void LesionShader::shade_block(std::span<const ShadingPoint* const> points, const ShadingServices& services,
                              std::span<glm::vec3> colors) const {
  phong_->shade_block_with(points, services, colors,
                           [this](const ShadingPoint& p) { return surface_color(p.hit.attributes); });
}

namespace {

std::vector<LegendTick> ticks_of(const LesionShaderParams& params, const Colormap& map) {
  std::vector<LegendTick> ticks;
  const double lo = map.lo(), hi = map.hi();
  const bool dilation = params.coloring == LesionColoring::kDilation;
  const double step = dilation ? (hi > 8.0 ? 2.0 : 1.0) : 100.0;
  for (double v = std::ceil(lo / step) * step; v <= hi + 1e-9 && ticks.size() < 64; v += step) {
    ticks.push_back({v, dilation ? concat(static_cast<int>(std::lround(v)), " mm")
                                 : concat(static_cast<int>(std::lround(v)), " HU")});
  }
  return ticks;
}

}  // namespace

std::vector<LegendTick> LesionShader::legend_ticks() const { return ticks_of(params_, colormap_); }

std::optional<ShaderLegend> LesionShader::legend() const { return lesion_legend(params_); }

ShaderLegend lesion_legend(const LesionShaderParams& params) {
  const Colormap map = checked_colormap(params);
  return ShaderLegend{map, ticks_of(params, map), map.name()};
}

std::unique_ptr<LesionShader> make_viewforum_lesion_shader(const LesionShaderParams& params,
                                                           const ViewForumParams& viewforum) {
  const std::unique_ptr<PhongShader> base = make_viewforum_shader(viewforum);
  std::vector<std::shared_ptr<const Light>> lights(base->lights().begin(), base->lights().end());
  return std::make_unique<LesionShader>(params, base->params(), std::move(lights));
}

std::unique_ptr<LesionShader> make_viewforum_lesion_shader(const LesionShaderParams& params,
                                                           const ViewForumParams& viewforum,
                                                           std::vector<std::shared_ptr<const Light>> lights,
                                                           const RimParams& rim, PhongOcclusion occlusion) {
  PhongParams phong = viewforum_phong_params(viewforum);
  phong.rim = rim;
  return std::make_unique<LesionShader>(params, phong, std::move(lights), std::move(occlusion));
}

}  // namespace colonray
