#include "render/behind_wall.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <tbb/blocked_range.h>
#include <tbb/parallel_reduce.h>

#include "src/core/check.h"
#include "src/core/errors.h"

namespace colonray {
namespace {

// The wall colour of the ambient + diffuse probe: D·kDiffuseProbe stays below Phong's
// clamp at 1 for D < 1/kDiffuseProbe (four times the ViewForum light).
constexpr float kDiffuseProbe = 0.25f;


void check_positive(double v, const char* what) {
  if (!std::isfinite(v) || !(v > 0.0)) {
    throw InvalidInput(concat(what, " ", v, "; expected a positive, finite value"));
  }
}

void check_strength(float s, const char* what) {
  if (!(s >= 0.0f && s <= 1.0f)) throw InvalidInput(concat(what, " ", s, "; expected 0 to 1"));
}

void check_color(const glm::vec3& c, const char* what) {
  for (int i = 0; i < 3; ++i) {
    if (!std::isfinite(c[i]) || c[i] < 0.0f) {
      throw InvalidInput(concat(what, " (", c.r, ", ", c.g, ", ", c.b, ") must be finite and non-negative"));
    }
  }
}

const Volume& volume_of(const ShadingServices& services) {
  CHECK(services.volume != nullptr, "behind-the-wall shading needs the HU volume in ShadingServices");
  return *services.volume;
}

// The unit normal into the tissue at a hit (−N; N points into the lumen).
glm::dvec3 inward_normal(const SurfaceHit& hit) {
  const double len = glm::length(hit.normal);
  if (!(len > 0.0) || !std::isfinite(len)) return glm::dvec3(0.0);
  return -hit.normal / len;
}

// Linear interpolation of the depth where the value crosses `level` between the samples
// (d0, v0) and (d1, v1); d1 if they are equal.
double crossing(double d0, double v0, double d1, double v1, double level) {
  const double dv = v1 - v0;
  if (!(std::abs(dv) > 0.0)) return d1;
  return d0 + (d1 - d0) * std::clamp((level - v0) / dv, 0.0, 1.0);
}

}  // namespace

// ---------------------------------------------------------------------------------------

PhongLightingProbe::PhongLightingProbe(const PhongShader& base)
    : wall_color_(base.params().wall_color),
      background_(base.params().background),
      base_(std::make_unique<PhongShader>(base)) {}

WallLighting PhongLightingProbe::evaluate(const ShadingPoint& point, const ShadingServices& services) const {
  const ShadingPoint* one[1] = {&point};
  glm::vec3 diffuse, specular;
  base_->shade_block_split(one, services, kDiffuseProbe, std::span<glm::vec3>(&diffuse, 1),
                           std::span<glm::vec3>(&specular, 1));
  return {diffuse / kDiffuseProbe, specular};
}

glm::vec3 lit_wall(const WallLighting& lighting, const glm::vec3& color, float gain) {
  return glm::clamp(color * lighting.diffuse * gain + lighting.specular, glm::vec3(0.0f), glm::vec3(1.0f));
}

WallLook WallColorShader::look(const ShadingPoint&, const ShadingServices&) const {
  return {probe_.wall_color(), 1.0f};
}

glm::vec3 WallColorShader::shade(const ShadingPoint& point, const ShadingServices& services) const {
  const WallLook l = look(point, services);
  return lit_wall(probe_.evaluate(point, services), l.color, l.light_gain);
}

// ---------------------------------------------------------------------------------------

WorldSampler::WorldSampler(const Volume& volume)
    : volume_(&volume),
      voxel_from_world_(glm::inverse(volume.geometry().linear_world_from_voxel())),
      origin_(volume.geometry().origin) {}

void plane_basis(const glm::dvec3& n, glm::dvec3& u, glm::dvec3& v) {
  const double sign = std::copysign(1.0, n.z);
  const double a = -1.0 / (sign + n.z);
  const double b = n.x * n.y * a;
  u = glm::dvec3(1.0 + sign * n.x * n.x * a, sign * b, -sign * n.x);
  v = glm::dvec3(b, sign + n.y * n.y * a, -n.y);
}

// ---------------------------------------------------------------------------------------

WallParallelKernel::WallParallelKernel(WallFilter filter, double spacing_mm, double sigma_taps) : filter_(filter) {
  check_positive(spacing_mm, "wall-parallel filter spacing (mm)");
  check_positive(sigma_taps, "wall-parallel filter sigma (taps)");
  size_ = filter == WallFilter::kMean3 ? 3 : filter == WallFilter::kGaussian5 ? 5 : 1;
  const int r = size_ / 2;
  double total = 0.0;
  for (int b = -r; b <= r; ++b) {
    for (int a = -r; a <= r; ++a) {
      const double w = filter == WallFilter::kGaussian5
                           ? std::exp(-(a * a + b * b) / (2.0 * sigma_taps * sigma_taps))
                           : 1.0;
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

TransferFunction::TransferFunction(std::vector<TransferRange> ranges) : ranges_(std::move(ranges)) {
  for (std::size_t i = 0; i < ranges_.size(); ++i) {
    const TransferRange& r = ranges_[i];
    const std::string what = concat("transfer function range ", i, " [", r.hu_lo, ", ", r.hu_hi, ") HU");
    if (!std::isfinite(r.hu_lo) || !std::isfinite(r.hu_hi) || !(r.hu_lo < r.hu_hi)) {
      throw InvalidInput(concat(what, ": expected finite bounds with low < high"));
    }
    check_color(r.color, (what + ": colour").c_str());
    if (!(r.opacity >= 0.0 && r.opacity <= 1.0)) {
      throw InvalidInput(concat(what, ": opacity ", r.opacity, "; expected 0 to 1 (per mm)"));
    }
    if (i > 0 && r.hu_lo < ranges_[i - 1].hu_hi) {
      throw InvalidInput(concat(what, ": ranges must be sorted by HU and must not overlap (the previous ends at ",
                                ranges_[i - 1].hu_hi, " HU)"));
    }
    lower_.push_back(static_cast<float>(r.hu_lo));
  }
}

const TransferRange* TransferFunction::find(double hu) const {
  if (!std::isfinite(hu)) return nullptr;
  // The last range starting at or below hu.
  auto it = std::upper_bound(ranges_.begin(), ranges_.end(), hu,
                             [](double value, const TransferRange& r) { return value < r.hu_lo; });
  if (it == ranges_.begin()) return nullptr;
  --it;
  return hu < it->hu_hi ? &*it : nullptr;
}

TransferFunction TransferFunction::default_scale() {
  // Figure 5.27 from the text around it (§5.3.2), the choices the text leaves open in
  // docs/behind-the-wall.md. Air (below the lumen threshold of −650 HU, §6.4.2) and the
  // partial-volume layer down to −150 HU lie outside every range: transparent.
  return TransferFunction({
      {-150.0, -30.0, {0.85f, 0.70f, 0.20f}, 0.05},  // fat: visualized ("all blood and fat"), faint yellow
      {-30.0, 40.0, {0.85f, 0.55f, 0.48f}, 0.12},    // colon wall: "partly transparent", pink
      {40.0, 100.0, {0.90f, 0.06f, 0.04f}, 0.30},    // muscle (40 HU, §5.3.1), blood: "slightly opaque", red
      {100.0, 4000.0, {1.00f, 1.00f, 1.00f}, 0.95},  // contrast (> 100 HU, §6.5), bone: white as on the scan
  });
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

// ---------------------------------------------------------------------------------------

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
  if (depth && point.probe_depth_out) *point.probe_depth_out = static_cast<float>(*depth);
  // No exit within max_depth: the thickest colour (a fold or solid tissue).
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

TransparencyShader::TransparencyShader(const TransparencyParams& params, TransferFunction transfer,
                                       const PhongShader& base)
    : WallColorShader(base), params_(params), transfer_(std::move(transfer)) {
  check_march_params(params.march);
  check_color(params.behind_color, "transparency behind colour");
}

Composite TransparencyShader::composite(const ShadingPoint& point, const ShadingServices& services) const {
  const Volume& volume = volume_of(services);
  const WorldSampler sampler(volume);
  const MarchParams m = march_in_mm(params_.march, sampler.min_spacing());
  std::optional<WallParallelKernel> kernel;
  if (m.filter != WallFilter::kNone) {
    kernel.emplace(m.filter, m.filter_spacing_mm > 0.0 ? m.filter_spacing_mm : sampler.min_spacing(), m.filter_sigma);
  }
  return composite_behind(sampler, transfer_, point.hit.position, point.ray.direction, point.hit.normal, m,
                          kernel ? &*kernel : nullptr);
}

WallLook TransparencyShader::look(const ShadingPoint& point, const ShadingServices& services) const {
  const Composite c = composite(point, services);
  if (point.probe_depth_out) *point.probe_depth_out = c.depth_mm;
  return {c.color + (1.0f - c.opacity) * probe_.wall_color(), 1.0f};
}

glm::vec3 TransparencyShader::shade(const ShadingPoint& point, const ShadingServices& services) const {
  if (params_.mode == TransparencyMode::kColorMapping) return WallColorShader::shade(point, services);
  const Composite c = composite(point, services);
  if (point.probe_depth_out) *point.probe_depth_out = c.depth_mm;
  const WallLighting l = probe_.evaluate(point, services);
  const glm::vec3 color = c.color * l.diffuse + c.opacity * l.specular + (1.0f - c.opacity) * params_.behind_color;
  return glm::clamp(color, glm::vec3(0.0f), glm::vec3(1.0f));
}

// ---------------------------------------------------------------------------------------

MagicLensShader::MagicLensShader(const MagicLensParams& params, std::unique_ptr<Shader> inside,
                                 std::unique_ptr<Shader> outside)
    : params_(params), inside_(std::move(inside)), outside_(std::move(outside)) {
  if (!inside_ || !outside_) throw InvalidInput("magic lens: both shaders are required");
  check_positive(params.shape == MagicLensParams::Shape::kDisc ? params.radius_px : params.radius_mm,
                 "magic lens radius");
}

bool MagicLensShader::in_lens(const ShadingPoint& point) const {
  if (params_.shape == MagicLensParams::Shape::kDisc) {
    const glm::dvec2 pixel(point.pixel_x + 0.5, point.pixel_y + 0.5);
    const glm::dvec2 d = pixel - params_.center_px;
    return glm::dot(d, d) < params_.radius_px * params_.radius_px;
  }
  const glm::dvec3 d = point.hit.position - params_.center;
  return glm::dot(d, d) < params_.radius_mm * params_.radius_mm;
}

glm::vec3 MagicLensShader::shade(const ShadingPoint& point, const ShadingServices& services) const {
  return in_lens(point) ? inside_->shade(point, services) : outside_->shade(point, services);
}

}  // namespace colonray
