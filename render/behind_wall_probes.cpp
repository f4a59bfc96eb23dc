#include "render/behind_wall_probes.h"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <vector>

#include "render/behind_wall_internal.h"
#include "src/core/gaussian.h"
#include "src/core/geometry.h"
#include "src/core/errors.h"

namespace colonray {
namespace {

using behind_wall_internal::check_positive;

// Linear interpolation of the depth where the value crosses `level` between the samples
// (d0, v0) and (d1, v1); d1 if they are equal.
double crossing(double d0, double v0, double d1, double v1, double level) {
  const double dv = v1 - v0;
  if (!(std::abs(dv) > 0.0)) return d1;
  return d0 + (d1 - d0) * std::clamp((level - v0) / dv, 0.0, 1.0);
}

}  // namespace

WorldSampler::WorldSampler(const Volume& volume)
    : volume_(&volume),
      voxel_from_world_(glm::inverse(volume.geometry().linear_world_from_voxel())),
      origin_(volume.geometry().origin) {}

void plane_basis(const glm::dvec3& n, glm::dvec3& u, glm::dvec3& v) { orthonormal_basis(n, u, v); }

// ---------------------------------------------------------------------------------------

WallParallelKernel::WallParallelKernel(WallFilter filter, double spacing_mm, double sigma_taps) : filter_(filter) {
  check_positive(spacing_mm, "wall-parallel filter spacing (mm)");
  check_positive(sigma_taps, "wall-parallel filter sigma (taps)");
  size_ = filter == WallFilter::kMean3 ? 3 : filter == WallFilter::kGaussian5 ? 5 : 1;
  const int r = size_ / 2;
  // The 2D Gaussian is separable: w(a, b) = g(a)·g(b) with g the 1D weights; equal
  // weights otherwise.
  const std::vector<double> g =
      filter == WallFilter::kGaussian5 ? gaussian_weights(r, sigma_taps) : std::vector<double>();
  const auto g_at = [&](int i) { return g.empty() ? 1.0 : g[static_cast<std::size_t>(i + r)]; };
  double total = 0.0;
  for (int b = -r; b <= r; ++b) {
    for (int a = -r; a <= r; ++a) {
      const double w = g_at(a) * g_at(b);
      taps_.push_back({a * spacing_mm, b * spacing_mm, w, a, b});
      total += w;
    }
  }
  for (Tap& t : taps_) t.weight /= total;
}

std::vector<WallParallelKernel::Offset> WallParallelKernel::offsets(const glm::dvec3& u, const glm::dvec3& v) const {
  std::vector<Offset> out;
  out.reserve(taps_.size());
  for (const Tap& t : taps_) out.push_back({t.a * u + t.b * v, t.weight});
  return out;
}

double WallParallelKernel::weight(int a, int b) const {
  for (const Tap& t : taps_) {
    if (t.ia == a && t.ib == b) return t.weight;
  }
  return 0.0;
}

// ---------------------------------------------------------------------------------------

MarchParams march_in_mm(const MarchParams& params, double min_spacing_mm) {
  MarchParams p = params;
  if (p.step_vox > 0.0) p.step_mm = p.step_vox * min_spacing_mm;
  if (p.falloff_vox > 0.0) p.falloff_mm = p.falloff_vox * min_spacing_mm;
  p.step_vox = p.falloff_vox = 0.0;
  return p;
}

void check_march_params(const MarchParams& p) {
  for (double v : {p.step_vox, p.falloff_vox}) {
    if (!std::isfinite(v) || v < 0.0) {
      throw InvalidInput(concat("transparency step_vox / falloff_vox ", v, "; expected 0 (unset) or a positive value"));
    }
  }
  if (p.step_vox > 0.0 || p.falloff_vox > 0.0) return check_march_params(march_in_mm(p, 1.0));  // as if 1 mm voxels
  check_positive(p.step_mm, "transparency step (mm)");
  check_positive(p.max_depth_mm, "transparency max_depth (mm)");
  if (!std::isfinite(p.falloff_mm) || p.falloff_mm < 0.0) {
    throw InvalidInput(concat("transparency falloff ", p.falloff_mm, " mm; expected 0 (none) or a positive value"));
  }
  if (!(p.termination_opacity > 0.0 && p.termination_opacity <= 1.0)) {
    throw InvalidInput(concat("transparency termination opacity ", p.termination_opacity, "; expected (0, 1]"));
  }
  if (!std::isfinite(p.filter_spacing_mm) || p.filter_spacing_mm < 0.0) {
    throw InvalidInput(concat("wall-parallel filter spacing ", p.filter_spacing_mm,
                              " mm; expected 0 (the smallest voxel spacing) or a positive value"));
  }
  check_positive(p.filter_sigma, "wall-parallel filter sigma (taps)");
  // A march of more than ~10^6 samples per pixel is a typo, not a setting.
  if (std::min(p.max_depth_mm, p.falloff_mm > 0.0 ? p.falloff_mm : p.max_depth_mm) / p.step_mm > 1e6) {
    throw InvalidInput(concat("transparency step ", p.step_mm, " mm is too small for a depth of ", p.max_depth_mm,
                              " mm (more than 10^6 samples a ray)"));
  }
}

Composite composite_behind(const WorldSampler& sampler, const TransferFunction& transfer, const glm::dvec3& origin,
                           const glm::dvec3& direction, const glm::dvec3& normal, const MarchParams& params,
                           const WallParallelKernel* kernel) {
  Composite out;
  const double end = params.falloff_mm > 0.0 ? std::min(params.max_depth_mm, params.falloff_mm) : params.max_depth_mm;
  glm::dvec3 u(0.0), v(0.0);
  const bool filtered = kernel != nullptr && kernel->size() > 1 && glm::dot(normal, normal) > 0.0;
  // The march and the filter taps step in index space: the taps' offsets are mapped once
  // (WorldSampler::at would map every tap of every sample through the matrix).
  std::vector<WallParallelKernel::Offset> taps;
  if (filtered) {
    plane_basis(glm::normalize(normal), u, v);
    taps = kernel->offsets(u, v);
    for (WallParallelKernel::Offset& t : taps) t.offset = sampler.index_vector(t.offset);
  }
  const glm::dvec3 index0 = sampler.index_of(origin);
  const glm::dvec3 index_step = sampler.index_vector(direction);
  double transmittance = 1.0;
  glm::dvec3 color(0.0);
  double weighted_depth = 0.0;
  const double stop_transmittance = 1.0 - params.termination_opacity;
  for (int k = 0;; ++k) {
    const double d = (k + 0.5) * params.step_mm;
    if (d > end) break;
    const glm::dvec3 index = index0 + d * index_step;
    double hu = 0.0;
    if (filtered) {
      for (const WallParallelKernel::Offset& t : taps) hu += t.weight * static_cast<double>(sampler.at_index(index + t.offset));
    } else {
      hu = sampler.at_index(index);
    }
    ++out.samples;
    const TransferRange* r = transfer.find(hu);
    if (r == nullptr || !(r->opacity > 0.0)) continue;
    const double weight = params.falloff_mm > 0.0 ? std::max(0.0, 1.0 - d / params.falloff_mm) : 1.0;
    if (!(weight > 0.0)) continue;
    const double alpha = 1.0 - std::pow(1.0 - r->opacity, weight * params.step_mm);
    color += transmittance * alpha * glm::dvec3(r->color);
    weighted_depth += transmittance * alpha * d;
    transmittance *= 1.0 - alpha;
    if (transmittance <= stop_transmittance) break;
  }
  out.color = glm::vec3(color);
  out.opacity = static_cast<float>(1.0 - transmittance);
  if (transmittance < 1.0) out.depth_mm = static_cast<float>(weighted_depth / (1.0 - transmittance));
  return out;
}

std::optional<double> threshold_depth(const WorldSampler& sampler, const glm::dvec3& origin, const glm::dvec3& inward,
                                      double threshold_hu, double max_depth_mm, double step_mm) {
  if (!(step_mm > 0.0) || !(max_depth_mm > 0.0)) return std::nullopt;
  double d0 = 0.0, v0 = sampler.at(origin);
  for (int k = 1;; ++k) {
    const double d = std::min(k * step_mm, max_depth_mm);
    const double value = sampler.at(origin + d * inward);
    if (value > threshold_hu) return crossing(d0, v0, d, value, threshold_hu);
    if (d >= max_depth_mm) return std::nullopt;
    d0 = d;
    v0 = value;
  }
}

std::optional<double> wall_thickness_depth(const WorldSampler& sampler, const glm::dvec3& origin,
                                           const glm::dvec3& inward, double threshold_hu, double max_depth_mm,
                                           double step_mm) {
  if (!(step_mm > 0.0) || !(max_depth_mm > 0.0)) return std::nullopt;
  double d0 = 0.0, v0 = sampler.at(origin);
  bool in_wall = v0 >= threshold_hu;
  for (int k = 1;; ++k) {
    const double d = std::min(k * step_mm, max_depth_mm);
    const double value = sampler.at(origin + d * inward);
    if (!in_wall) {
      in_wall = value >= threshold_hu;
    } else if (value < threshold_hu) {
      return crossing(d0, v0, d, value, threshold_hu);
    }
    if (d >= max_depth_mm) return std::nullopt;
    d0 = d;
    v0 = value;
  }
}

}  // namespace colonray
