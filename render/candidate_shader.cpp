#include "render/candidate_shader.h"

#include <algorithm>
#include <cmath>

#include "src/core/errors.h"

namespace colonray {
namespace {

double smoothstep(double a, double b, double x) {
  const double t = std::clamp((x - a) / (b - a), 0.0, 1.0);
  return t * t * (3.0 - 2.0 * t);
}

void check_color(const glm::vec3& c, const char* what) {
  for (int i = 0; i < 3; ++i) {
    if (!std::isfinite(c[i]) || c[i] < 0.0f) {
      throw InvalidInput(concat("candidate visualization: ", what, " (", c.r, ", ", c.g, ", ", c.b,
                                ") must be finite and non-negative"));
    }
  }
}

}  // namespace

CandidateShader::CandidateShader(const CandidateVisualParams& params, std::vector<Candidate> candidates,
                                 std::unique_ptr<WallColorShader> inner, const PhongShader& base)
    : WallColorShader(base), params_(params), inner_(std::move(inner)), noise_(params.seed) {
  const CandidateVisualParams& p = params_;
  if (!inner_) throw InvalidInput("candidate visualization: the inner shader is required");
  if (!std::isfinite(p.radius_mm) || !(p.radius_mm > 0.0)) {
    throw InvalidInput(concat("candidate visualization: radius ", p.radius_mm, " mm; expected a positive value"));
  }
  if (!std::isfinite(p.edge_mm) || !(p.edge_mm > 0.0 && p.edge_mm <= p.radius_mm)) {
    throw InvalidInput(concat("candidate visualization: edge ", p.edge_mm, " mm; expected (0, radius = ",
                              p.radius_mm, "]"));
  }
  if (!(p.strength >= 0.0f && p.strength <= 1.0f)) {
    throw InvalidInput(concat("candidate visualization: strength ", p.strength, "; expected 0 to 1"));
  }
  if (!std::isfinite(p.lighting_gain) || p.lighting_gain < 0.0f) {
    throw InvalidInput(concat("candidate visualization: lighting gain ", p.lighting_gain, "; expected >= 0"));
  }
  if (!std::isfinite(p.vein_sharpness) || !(p.vein_sharpness >= 1.0)) {
    throw InvalidInput(concat("candidate visualization: vein sharpness ", p.vein_sharpness, "; expected >= 1"));
  }
  check_color(p.polyp_color, "polyp colour");
  check_color(p.vein_color, "vein colour");
  check_color(p.meta_color, "meta colour");
  (void)noise_.fractal(glm::dvec3(0.0), p.octaves, p.frequency);  // validates the noise parameters
  for (Candidate& c : candidates) {
    if (c.score >= p.min_score && c.score > 0.0) candidates_.push_back(std::move(c));
  }
}

double CandidateShader::weight(const glm::dvec3& position) const {
  double best = 0.0;
  const double r2 = params_.radius_mm * params_.radius_mm;
  for (const Candidate& c : candidates_) {
    const glm::dvec3 d = position - c.center;
    const double dist2 = glm::dot(d, d);
    if (!(dist2 < r2)) continue;
    const double falloff = 1.0 - smoothstep(params_.radius_mm - params_.edge_mm, params_.radius_mm, std::sqrt(dist2));
    best = std::max(best, std::clamp(c.score, 0.0, 1.0) * falloff);
  }
  return best;
}

WallLook CandidateShader::look(const ShadingPoint& point, const ShadingServices& services) const {
  WallLook l = inner_->look(point, services);
  const double w = params_.strength * weight(point.hit.position);
  if (!(w > 0.0)) return l;
  const float wf = static_cast<float>(w);
  switch (params_.style) {
    case CandidateStyle::kVeins: {
      const double p = noise_.fractal(point.hit.position, params_.octaves, params_.frequency);
      const double c = params_.vein_sharpness == 1.0 ? vein_intensity(p)
                                                     : std::pow(vein_intensity(p), params_.vein_sharpness);
      l.color = glm::mix(glm::mix(l.color, params_.polyp_color, wf), params_.vein_color, static_cast<float>(w * c));
      break;
    }
    case CandidateStyle::kMeta:
      l.color = glm::mix(l.color, params_.meta_color, wf);
      break;
    case CandidateStyle::kLighting:
      l.light_gain *= 1.0f + params_.lighting_gain * wf;
      break;
  }
  return l;
}

}  // namespace colonray
