#include "render/phong_shader.h"

#include <algorithm>
#include <cmath>

#include <array>
#include <limits>

#include "render/lights.h"
#include "render/tracer.h"
#include "src/core/check.h"
#include "src/core/scratch_array.h"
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

double rim_factor(RimVariant variant, const glm::dvec3& to_camera, const glm::dvec3& normal,
                  const glm::dvec3& inverted_view_normal) {
  switch (variant) {
    case RimVariant::kR: return 1.0 - std::abs(glm::dot(to_camera, normal));
    case RimVariant::kRPrime: return 1.0 - std::abs(glm::dot(inverted_view_normal, normal));
    case RimVariant::kRDoublePrime:
      // r − (1 − |I·V|): the pixel-position term 1 − |I·V| taken off, so a surface
      // facing the view plane gets the same rim at the border as at the centre.
      return std::clamp(std::abs(glm::dot(to_camera, inverted_view_normal)) - std::abs(glm::dot(to_camera, normal)),
                        0.0, 1.0);
    case RimVariant::kRDoublePrimePrinted:
      return 1.0 - std::abs(glm::dot(to_camera, normal)) + 1.0 - std::abs(glm::dot(to_camera, inverted_view_normal));
  }
  return 0.0;
}

PhongShader::PhongShader(const PhongParams& params, std::vector<std::shared_ptr<const Light>> lights,
                         PhongOcclusion occlusion)
    : params_(params), lights_(std::move(lights)), occlusion_(std::move(occlusion)) {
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
  light_set_ = LightSet(lights_);
  if (params_.shininess <= 1024.0 && params_.shininess == std::floor(params_.shininess)) {
    integer_shininess_ = static_cast<int>(params_.shininess);
  }
  if (!(std::isfinite(params_.rim.strength) && params_.rim.strength >= 0.0f)) {
    throw InvalidInput(concat("Phong shader: rim strength ", params_.rim.strength, " must be finite and >= 0"));
  }
  if (!(std::isfinite(params_.rim.exponent) && params_.rim.exponent > 0.0)) {
    throw InvalidInput(concat("Phong shader: rim exponent ", params_.rim.exponent, " must be positive and finite"));
  }
  if (!(occlusion_.baked_strength >= 0.0f && occlusion_.baked_strength <= 1.0f)) {
    throw InvalidInput(concat("Phong shader: AO strength ", occlusion_.baked_strength, " must be in [0, 1]"));
  }
  ambient_ = glm::dvec3(params_.ka) * glm::dvec3(params_.ambient_light);
  diffuse_ = glm::dvec3(params_.kd);
  specular_ = glm::dvec3(params_.ks);
}

bool PhongShader::extend_reach(RayReach& reach) const {
  if (occlusion_.shadows) {
    RayReach widened = reach;
    for (const std::shared_ptr<const Light>& light : lights_) {
      const Light::Reach r = light->shadow_reach();
      switch (r.kind) {
        case Light::Reach::Kind::kUnbounded: return false;
        case Light::Reach::Kind::kAtCamera: break;  // the primary rays' origin is inside already
        case Light::Reach::Kind::kPoint: widened.include(r.position); break;
      }
    }
    reach = std::move(widened);
  }
  // AO rays start a secondary-ray offset off the surface (far below the reach's margin).
  if (occlusion_.ao) reach.dilate(occlusion_.ao->max_distance_mm());
  return true;
}

AttributeMask PhongShader::required_attributes() const {
  return occlusion_.baked_ao ? AttributeMask{Attribute::kAmbientOcclusion} : AttributeMask{};
}

glm::vec3 PhongShader::shade(const ShadingPoint& point, const ShadingServices& services) const {
  return shade_with_color(point, services, params_.wall_color);
}

glm::vec3 PhongShader::shade_with_color(const ShadingPoint& point, const ShadingServices& services,
                                        const glm::vec3& wall_color) const {
  const ShadingPoint* one[1] = {&point};
  glm::vec3 color;
  shade_block_with_colors(one, services, std::span<const glm::vec3>(&wall_color, 1), std::span<glm::vec3>(&color, 1));
  return color;
}

void PhongShader::shade_block(std::span<const ShadingPoint* const> points, const ShadingServices& services,
                              std::span<glm::vec3> colors) const {
  std::array<glm::vec3, kMaxBlockPoints> walls;
  for (std::size_t first = 0; first < points.size(); first += kMaxBlockPoints) {
    const std::size_t n = std::min(kMaxBlockPoints, points.size() - first);
    std::fill(walls.begin(), walls.begin() + static_cast<std::ptrdiff_t>(n), params_.wall_color);
    shade_block_with_colors(points.subspan(first, n), services, std::span<const glm::vec3>(walls.data(), n),
                            colors.subspan(first, n));
  }
}

void PhongShader::shade_block_with_colors(std::span<const ShadingPoint* const> points, const ShadingServices& services,
                                          std::span<const glm::vec3> walls, std::span<glm::vec3> colors) const {
  block_kernel(points, services, walls, colors, nullptr);
}

void PhongShader::shade_block_split(std::span<const ShadingPoint* const> points, const ShadingServices& services,
                                    float probe_wall, std::span<glm::vec3> diffuse, std::span<glm::vec3> specular) const {
  CHECK(points.size() <= kMaxBlockPoints && specular.size() == points.size(), "Phong split block of ", points.size(),
        " points (at most ", kMaxBlockPoints, "), ", specular.size(), " outputs");
  std::array<glm::vec3, kMaxBlockPoints> walls;
  std::fill(walls.begin(), walls.end(), glm::vec3(probe_wall));
  block_kernel(points, services, std::span<const glm::vec3>(walls.data(), points.size()), diffuse, specular.data());
}

void PhongShader::block_kernel(std::span<const ShadingPoint* const> points, const ShadingServices& services,
                               std::span<const glm::vec3> walls, std::span<glm::vec3> colors,
                               glm::vec3* specular_out) const {
  CHECK(points.size() <= kMaxBlockPoints && walls.size() == points.size() && colors.size() == points.size(),
        "Phong block of ", points.size(), " points (at most ", kMaxBlockPoints, "), ", walls.size(), " colours, ",
        colors.size(), " outputs");
  constexpr std::size_t kMaxBatchedLights = 8;
  // No default member initialisers: the array is on the stack of every block call.
  struct State {
    glm::dvec3 view, normal, geometric, wall, color;
    glm::dvec3 highlight;  // the specular sum, kept apart for specular_out
    std::size_t blocked_lights;
  };
  std::array<State, kMaxBlockPoints> state;
  const std::size_t n = points.size();

  // 1. Per point: the two-sided normals, the ambient term (scaled by AO) and the rim.
  for (std::size_t p = 0; p < n; ++p) {
    const ShadingPoint& point = *points[p];
    State& st = state[p];
    st.view = -point.ray.direction;  // towards the viewer
    st.highlight = glm::dvec3(0.0);
    st.blocked_lights = 0;
    st.normal = point.hit.normal;
    // Which side the camera sees is a property of the surface, not of the interpolated
    // normal: decide with the geometric normal (the shading normal if that is missing).
    st.geometric = glm::dot(point.hit.geometric_normal, point.hit.geometric_normal) > 0.0 ? point.hit.geometric_normal
                                                                                          : point.hit.normal;
    if (glm::dot(st.geometric, st.view) < 0.0) {
      st.normal = -st.normal;
      st.geometric = -st.geometric;
    }
  }
  // Per-pixel AO of the whole block in one call, so points with few rays share packets.
  std::array<double, kMaxBlockPoints> traced_ao;
  if (occlusion_.ao) {
    CHECK(services.tracer != nullptr, "ambient occlusion needs ShadingServices::tracer");
    std::array<AoSampler::Query, kMaxBlockPoints> queries;
    for (std::size_t p = 0; p < n; ++p) {
      queries[p] = {points[p]->hit.position, state[p].normal, state[p].geometric,
                    static_cast<std::uint64_t>(points[p]->pixel_x), static_cast<std::uint64_t>(points[p]->pixel_y)};
    }
    occlusion_.ao->occlusion_factors(*services.tracer, std::span<const AoSampler::Query>(queries.data(), n),
                                     services.seed, std::span<double>(traced_ao.data(), n));
  }
  for (std::size_t p = 0; p < n; ++p) {
    const ShadingPoint& point = *points[p];
    State& st = state[p];
    st.wall = glm::dvec3(walls[p]);
    double ao = 1.0, ao_applied = 1.0;
    if (occlusion_.ao) {
      ao = traced_ao[p];
      ao_applied = occlusion_.ao->applied(ao);
    } else if (occlusion_.baked_ao) {
      CHECK(point.hit.attributes.has(Attribute::kAmbientOcclusion),
            "the hit has no baked ambient occlusion; bind the shader's required_attributes() on the tracer");
      ao = std::clamp(static_cast<double>(point.hit.attributes.get(Attribute::kAmbientOcclusion)), 0.0, 1.0);
      ao_applied = 1.0 - static_cast<double>(occlusion_.baked_strength) * (1.0 - ao);
    }
    if (point.ao_out) *point.ao_out = static_cast<float>(ao);
    st.color = ambient_ * st.wall * ao_applied;
    if (params_.rim.enabled) {
      const double r = rim_factor(params_.rim.variant, st.view, st.normal, -point.view_plane_normal);
      const double term = params_.rim.exponent == 1.0 ? r : std::pow(std::max(r, 0.0), params_.rim.exponent);
      st.color += static_cast<double>(params_.rim.strength) * term * st.wall;
    }
  }

  // 2. Lights, up to kMaxBatchedLights at a time; with shadows, the shadow rays of the
  // whole block go to the tracer in one batch (neighbouring pixels towards the same
  // light: coherent packets).
  const bool shadows = occlusion_.shadows && !lights_.empty();
  if (shadows) CHECK(services.tracer != nullptr, "shadows need ShadingServices::tracer");
  const double offset = shadows ? services.tracer->secondary_ray_offset() : 0.0;
  // Light-major (k = i·n + p): each light's samples are one loop over the block, and
  // its shadow rays fill packets of their own (neighbouring points towards one light).
  ScratchArray<LightSample, kMaxBlockPoints * kMaxBatchedLights> samples;
  ScratchArray<Ray, kMaxBlockPoints * kMaxBatchedLights> rays;
  std::array<std::uint8_t, kMaxBlockPoints * kMaxBatchedLights> blocked{};
  for (std::size_t first = 0; first < lights_.size(); first += kMaxBatchedLights) {
    const std::size_t count = std::min(kMaxBatchedLights, lights_.size() - first);
    for (std::size_t i = 0; i < count; ++i) light_set_.sample_block(first + i, points, samples.data() + i * n);
    if (shadows) {
      for (std::size_t i = 0; i < count; ++i) {
        for (std::size_t p = 0; p < n; ++p) {
          const std::size_t k = i * n + p;
          Ray& ray = rays.emplace(k, Ray{points[p]->hit.position + offset * state[p].geometric, samples[k].direction,
                                         0.0, 0.0});
          // Stop short of a point light; a light behind the point's own surface gets an
          // empty ray (tnear > tfar: not occluded, and N·L <= 0 adds nothing anyway).
          ray.tfar = std::isfinite(samples[k].distance) ? samples[k].distance - 2.0 * offset
                                                        : std::numeric_limits<double>::infinity();
          if (!(glm::dot(state[p].normal, samples[k].direction) > 0.0)) ray.tfar = -1.0;
        }
      }
      services.tracer->occluded_coherent(std::span<const Ray>(rays.data(), n * count),
                                         std::span<std::uint8_t>(blocked.data(), n * count));
    }
    for (std::size_t p = 0; p < n; ++p) {
      State& st = state[p];
      for (std::size_t i = 0; i < count; ++i) {
        const std::size_t k = i * n + p;
        if (shadows && blocked[k]) {
          ++st.blocked_lights;
          continue;  // shadowed: ambient (and rim) only
        }
        const LightSample& s = samples[k];
        const double n_dot_l = glm::dot(st.normal, s.direction);
        if (!(n_dot_l > 0.0)) continue;
        const glm::dvec3 intensity(s.intensity);
        st.color += intensity * diffuse_ * st.wall * n_dot_l;
        const glm::dvec3 half = s.direction + st.view;
        const double half_length2 = glm::dot(half, half);
        if (half_length2 > 0.0) {
          const double n_dot_h = std::max(0.0, glm::dot(st.normal, half) / std::sqrt(half_length2));
          const double highlight = integer_shininess_ > 0 ? integer_power(n_dot_h, integer_shininess_)
                                                          : std::pow(n_dot_h, params_.shininess);
          if (specular_out) {
            st.highlight += intensity * specular_ * highlight;
          } else {
            st.color += intensity * specular_ * highlight;
          }
        }
      }
    }
  }
  for (std::size_t p = 0; p < n; ++p) {
    colors[p] = glm::clamp(glm::vec3(state[p].color), glm::vec3(0.0f), glm::vec3(1.0f));
    if (specular_out) specular_out[p] = glm::clamp(glm::vec3(state[p].highlight), glm::vec3(0.0f), glm::vec3(1.0f));
    if (points[p]->shadow_out && !lights_.empty()) {
      *points[p]->shadow_out = 1.0f - static_cast<float>(state[p].blocked_lights) / static_cast<float>(lights_.size());
    }
  }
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

std::unique_ptr<PhongShader> make_viewforum_shader(const ViewForumParams& params,
                                                   std::vector<std::shared_ptr<const Light>> lights,
                                                   const RimParams& rim, PhongOcclusion occlusion) {
  PhongParams p = viewforum_phong_params(params);
  p.rim = rim;
  return std::make_unique<PhongShader>(p, std::move(lights), std::move(occlusion));
}

std::unique_ptr<PhongShader> make_viewforum_shader(const ViewForumParams& params) {
  DirectionalLightParams light;  // no direction: along the view plane normal
  light.intensity = params.light_color * params.light_intensity;
  std::vector<std::shared_ptr<const Light>> lights;
  lights.push_back(std::make_shared<DirectionalLight>(light));
  return std::make_unique<PhongShader>(viewforum_phong_params(params), std::move(lights));
}

}  // namespace colonray
