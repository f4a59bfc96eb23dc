#include "render/phong_shader.h"

#include <algorithm>
#include <cmath>

#include "render/lights.h"
#include "src/core/errors.h"

namespace colonray {

namespace {

void check_color(const glm::vec3& c, const char* what) {
  for (int i = 0; i < 3; ++i) {
    if (!(std::isfinite(c[i]) && c[i] >= 0.0f)) {
      throw InvalidInput(concat("Phong shader: ", what, " (", c.r, ", ", c.g, ", ", c.b,
                                ") must be finite and non-negative"));
    }
  }
}

// x^n by repeated squaring: glibc's pow() was about a fifth of the shading time
// (bench_render), and shininess is nearly always a small integer.
double integer_power(double x, int n) {
  double result = 1.0;
  while (n > 0) {
    if (n & 1) result *= x;
    x *= x;
    n >>= 1;
  }
  return result;
}

}  // namespace

PhongShader::PhongShader(const PhongParams& params, std::vector<std::shared_ptr<const Light>> lights)
    : params_(params), lights_(std::move(lights)) {
  check_color(params_.wall_color, "wall colour");
  check_color(params_.ambient_light, "ambient light");
  check_color(params_.ka, "ka");
  check_color(params_.kd, "kd");
  check_color(params_.ks, "ks");
  check_color(params_.background, "background");
  if (!(std::isfinite(params_.shininess) && params_.shininess > 0.0)) {
    throw InvalidInput(concat("Phong shader: shininess ", params_.shininess,
                              " must be positive and finite"));
  }
  for (std::size_t i = 0; i < lights_.size(); ++i) {
    if (!lights_[i]) throw InvalidInput(concat("Phong shader: light ", i, " is null"));
  }
  if (params_.shininess <= 1024.0 && params_.shininess == std::floor(params_.shininess)) {
    integer_shininess_ = static_cast<int>(params_.shininess);
  }
  const glm::dvec3 wall(params_.wall_color);
  ambient_ = glm::dvec3(params_.ka) * glm::dvec3(params_.ambient_light) * wall;
  diffuse_ = glm::dvec3(params_.kd) * wall;
  specular_ = glm::dvec3(params_.ks);
}

glm::vec3 PhongShader::shade(const ShadingPoint& point, const ShadingServices&) const {
  const glm::dvec3 view = -point.ray.direction;  // towards the viewer
  glm::dvec3 normal = point.hit.normal;
  // Which side the camera sees is a property of the surface, not of the interpolated
  // normal: decide with the geometric normal (the shading normal if that is missing).
  const glm::dvec3& side =
      glm::dot(point.hit.geometric_normal, point.hit.geometric_normal) > 0.0 ? point.hit.geometric_normal
                                                                             : point.hit.normal;
  if (glm::dot(side, view) < 0.0) normal = -normal;

  glm::dvec3 color = ambient_;
  for (const auto& light : lights_) {
    const LightSample s = light->sample(point);
    const double n_dot_l = glm::dot(normal, s.direction);
    if (!(n_dot_l > 0.0)) continue;
    const glm::dvec3 intensity(s.intensity);
    color += intensity * diffuse_ * n_dot_l;
    const glm::dvec3 half = s.direction + view;
    const double half_length2 = glm::dot(half, half);
    if (half_length2 > 0.0) {
      const double n_dot_h = std::max(0.0, glm::dot(normal, half) / std::sqrt(half_length2));
      const double highlight = integer_shininess_ > 0 ? integer_power(n_dot_h, integer_shininess_)
                                                      : std::pow(n_dot_h, params_.shininess);
      color += intensity * specular_ * highlight;
    }
  }
  return glm::clamp(glm::vec3(color), glm::vec3(0.0f), glm::vec3(1.0f));
}

PhongParams viewforum_phong_params(const ViewForumParams& params) {
  PhongParams p;
  p.wall_color = params.wall_color;
  p.ambient_light = params.ambient_light;
  p.ka = glm::vec3(params.ka);
  p.kd = glm::vec3(params.kd);
  p.ks = glm::vec3(params.ks);
  p.shininess = params.shininess;
  p.background = params.background;
  return p;
}

std::unique_ptr<PhongShader> make_viewforum_shader(const ViewForumParams& params) {
  DirectionalLightParams light;  // no direction: along the view plane normal
  light.intensity = params.light_color * params.light_intensity;
  std::vector<std::shared_ptr<const Light>> lights;
  lights.push_back(std::make_shared<DirectionalLight>(light));
  return std::make_unique<PhongShader>(viewforum_phong_params(params), std::move(lights));
}

}  // namespace colonray
