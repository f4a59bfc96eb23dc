#include "render/depth_shaders.h"

#include <cmath>
#include <optional>

#include <tbb/blocked_range.h>
#include <tbb/parallel_reduce.h>

#include "render/behind_wall_internal.h"
#include "render/behind_wall_probes.h"
#include "src/core/errors.h"

namespace colonray {
namespace {

using behind_wall_internal::check_positive;
using behind_wall_internal::check_strength;
using behind_wall_internal::inward_normal;
using behind_wall_internal::volume_of;

}  // namespace

Colormap threshold_depth_colormap(double max_mm) {
  check_positive(max_mm, "threshold projection max_depth (mm)");
  // ColorBrewer YlOrRd (9 classes), reversed: shallow = dark red.
  return Colormap("threshold depth (mm)",
                  {{0.0, {0.502f, 0.0f, 0.149f}},
                   {0.25, {0.890f, 0.102f, 0.110f}},
                   {0.5, {0.988f, 0.306f, 0.165f}},
                   {0.75, {0.996f, 0.698f, 0.298f}},
                   {1.0, {1.0f, 0.929f, 0.627f}}},
                  0.0, max_mm);
}

Colormap wall_thickness_colormap(double max_mm) {
  check_positive(max_mm, "wall thickness colour map maximum (mm)");
  // Figure 6.6: "the green, red and blue colors mean deeper areas".
  return Colormap("wall thickness (mm)",
                  {{0.0, {0.93f, 0.93f, 0.88f}},
                   {0.35, {0.30f, 0.75f, 0.30f}},
                   {0.65, {0.85f, 0.15f, 0.15f}},
                   {1.0, {0.15f, 0.25f, 0.85f}}},
                  0.0, max_mm);
}

ThresholdProjectionShader::ThresholdProjectionShader(const ThresholdProjectionParams& params, const PhongShader& base)
    : WallColorShader(base), params_(params), colormap_(threshold_depth_colormap(params.max_depth_mm)) {
  check_positive(params.step_mm, "threshold projection step (mm)");
  if (!std::isfinite(params.threshold_hu)) throw InvalidInput("threshold projection threshold must be finite");
  check_strength(params.strength, "threshold projection strength");
}

WallLook ThresholdProjectionShader::look(const ShadingPoint& point, const ShadingServices& services) const {
  const WorldSampler sampler(volume_of(services));
  const glm::dvec3 inward = inward_normal(point.hit);
  const glm::vec3 wall = probe_.wall_color();
  if (glm::dot(inward, inward) == 0.0) return {wall, 1.0f};
  const std::optional<double> depth = threshold_depth(sampler, point.hit.position, inward, params_.threshold_hu,
                                                      params_.max_depth_mm, params_.step_mm);
  if (!depth) return {wall, 1.0f};
  if (point.probe_depth_out) *point.probe_depth_out = static_cast<float>(*depth);
  return {glm::mix(wall, colormap_.linear_rgb(*depth), params_.strength), 1.0f};
}

WallThicknessShader::WallThicknessShader(const WallThicknessParams& params, const PhongShader& base)
    : WallColorShader(base), params_(params), colormap_(wall_thickness_colormap(params.colormap_max_mm)) {
  check_positive(params.step_mm, "wall thickness step (mm)");
  check_positive(params.max_depth_mm, "wall thickness max_depth (mm)");
  if (!std::isfinite(params.threshold_hu)) throw InvalidInput("wall thickness threshold must be finite");
  check_strength(params.strength, "wall thickness strength");
}

WallLook WallThicknessShader::look(const ShadingPoint& point, const ShadingServices& services) const {
  const WorldSampler sampler(volume_of(services));
  const glm::dvec3 inward = inward_normal(point.hit);
  const glm::vec3 wall = probe_.wall_color();
  if (glm::dot(inward, inward) == 0.0) return {wall, 1.0f};
  const std::optional<double> depth = wall_thickness_depth(sampler, point.hit.position, inward, params_.threshold_hu,
                                                           params_.max_depth_mm, params_.step_mm);
  // No exit within max_depth: the thickest colour (a fold or solid tissue).
  if (depth && point.probe_depth_out) *point.probe_depth_out = static_cast<float>(*depth);
  const double thickness = depth ? *depth : params_.max_depth_mm;
  return {glm::mix(wall, colormap_.linear_rgb(thickness), params_.strength), 1.0f};
}

std::size_t compute_wall_thickness(const Volume& hu_volume, SurfaceMesh& mesh, const WallThicknessParams& params) {
  check_positive(params.step_mm, "wall thickness step (mm)");
  check_positive(params.max_depth_mm, "wall thickness max_depth (mm)");
  if (!std::isfinite(params.threshold_hu)) throw InvalidInput("wall thickness threshold must be finite");
  if (!mesh.has_vertex_normals()) throw InvalidInput("wall thickness: the mesh has no vertex normals");
  const WorldSampler sampler(hu_volume);
  const auto handle = ensure_vertex_property<float>(mesh, vertex_property::kWallThickness);
  return tbb::parallel_reduce(
      tbb::blocked_range<std::size_t>(0, mesh.n_vertices(), 2048), std::size_t{0},
      [&](const tbb::blocked_range<std::size_t>& range, std::size_t open) {
        for (std::size_t vi = range.begin(); vi != range.end(); ++vi) {
          const SurfaceMesh::VertexHandle vh(static_cast<int>(vi));
          const auto& p = mesh.point(vh);
          const auto& n = mesh.normal(vh);
          glm::dvec3 inward(-n[0], -n[1], -n[2]);
          const double len = glm::length(inward);
          std::optional<double> depth;
          if (len > 0.0 && std::isfinite(len)) {
            depth = wall_thickness_depth(sampler, glm::dvec3(p[0], p[1], p[2]), inward / len, params.threshold_hu,
                                         params.max_depth_mm, params.step_mm);
          }
          mesh.property(handle, vh) = static_cast<float>(depth ? *depth : params.max_depth_mm);
          if (!depth) ++open;
        }
        return open;
      },
      [](std::size_t a, std::size_t b) { return a + b; });
}

}  // namespace colonray
