// Behind-the-wall probes and shaders (thesis §5.3, §6.3, §6.4.1, §3.3.3): what the CT
// volume holds behind the colon surface, shown on the wall.
//
// These read the HU volume (ShadingServices::volume) from the hit, so they work on both
// ray paths and with every camera (the march follows the primary ray, whichever camera
// made it). Units: mm and HU; directions are world LPS unit vectors; N is the hit's
// shading normal, which points into the lumen, so −N points into the tissue.
//
// Composition with the lighting, not a copy of it (as render/curvature_shader.h): a base
// PhongShader (its parameters and lights, whatever lights, shadows or AO the lighting work
// puts into it) is linear in the wall colour C before its final clamp,
// I(C) = C ⊙ D + S. PhongLightingProbe recovers D (ambient + diffuse light) and S (the
// highlight) in one pass of the base's lights, shadow rays and AO, and every shader here is
//   colour = clamp(C ⊙ D·g + S)
// with its own wall colour C (and light gain g, 1 except for the candidate lighting
// style), or, for plain transparency, the composite of lit samples described at
// TransparencyShader.
#pragma once

#include <cstdint>
#include <limits>
#include <memory>
#include <optional>
#include <span>
#include <vector>

#include <glm/glm.hpp>

#include "render/colormap.h"
#include "render/phong_shader.h"
#include "meshing/surface_mesh.h"
#include "render/shading.h"
#include "src/core/volume.h"

namespace colonray {

// ---------------------------------------------------------------------------------------
// Lighting of the base look.

struct WallLighting {
  glm::vec3 diffuse{0.0f};   // D: ambient + diffuse light, multiplies the wall colour
  glm::vec3 specular{0.0f};  // S: the highlight, added
};

class PhongLightingProbe {
 public:
  // The probes validate the base as PhongShader does (InvalidInput).
  explicit PhongLightingProbe(const PhongShader& base);
  WallLighting evaluate(const ShadingPoint& point, const ShadingServices& services) const;
  const glm::vec3& wall_color() const { return wall_color_; }
  const glm::vec3& background() const { return background_; }

 private:
  glm::vec3 wall_color_;
  glm::vec3 background_;
  std::unique_ptr<PhongShader> base_;  // D and S in one pass (PhongShader::shade_block_split)
};

// clamp(color ⊙ D·gain + S) per channel to [0, 1].
glm::vec3 lit_wall(const WallLighting& lighting, const glm::vec3& color, float gain = 1.0f);

// What a wall-colour shader gives a hit.
struct WallLook {
  glm::vec3 color{0.0f};  // C, linear RGB
  float light_gain = 1.0f;
};

// The base look with the wall colour of look() (the plain wall colour here; the
// behind-the-wall colour maps and the candidate tint override it).
class WallColorShader : public Shader {
 public:
  explicit WallColorShader(const PhongShader& base) : probe_(base) {}
  virtual WallLook look(const ShadingPoint& point, const ShadingServices& services) const;
  glm::vec3 shade(const ShadingPoint& point, const ShadingServices& services) const override;
  glm::vec3 background() const override { return probe_.background(); }
  const PhongLightingProbe& probe() const { return probe_; }

 protected:
  PhongLightingProbe probe_;
};

// ---------------------------------------------------------------------------------------
// Sampling the volume in world coordinates.

// Trilinear HU at world points (Volume::sample_trilinear, clamp to edge outside), with
// the voxel_from_world map inverted once. Holds a reference: the volume must outlive it.
class WorldSampler {
 public:
  explicit WorldSampler(const Volume& volume);
  float at(const glm::dvec3& world) const {
    return volume_->sample_trilinear(voxel_from_world_ * (world - origin_));
  }
  // The continuous voxel index of a world point, a world vector in index units, and the
  // value at an index: for marches that step in index space.
  glm::dvec3 index_of(const glm::dvec3& world) const { return voxel_from_world_ * (world - origin_); }
  glm::dvec3 index_vector(const glm::dvec3& world_vector) const { return voxel_from_world_ * world_vector; }
  float at_index(const glm::dvec3& index) const { return volume_->sample_trilinear(index); }
  double min_spacing() const { return volume_->geometry().min_spacing(); }

 private:
  const Volume* volume_;
  glm::dmat3 voxel_from_world_;
  glm::dvec3 origin_;
};

// An orthonormal basis (u, v) of the plane orthogonal to the unit vector n, continuous
// except at n.z = −1 (Duff et al. 2017, "Building an orthonormal basis, revisited").
void plane_basis(const glm::dvec3& n, glm::dvec3& u, glm::dvec3& v);

// ---------------------------------------------------------------------------------------
// Wall-parallel filtering (§6.4.1).

enum class WallFilter : std::uint8_t { kNone, kMean3, kGaussian5 };

// A square 2D filter laid in the plane orthogonal to the surface normal: tap (a, b),
// a, b ∈ [−r, r], sits at p + (a·u + b·v)·spacing_mm. kMean3: 3 × 3, weights 1/9.
// kGaussian5: 5 × 5, weights exp(−(a² + b²)/(2σ²)) normalised to sum 1, σ in taps (the
// thesis's σ 2.0 "voxels" with spacing_mm one voxel). kNone: the centre tap alone. As in
// the thesis the filter is isotropic in the plane (it ignores anisotropic voxels); the
// default tap spacing is the volume's smallest spacing.
class WallParallelKernel {
 public:
  // Throws InvalidInput unless spacing_mm and sigma_taps are positive and finite.
  WallParallelKernel(WallFilter filter, double spacing_mm, double sigma_taps = 2.0);

  // Σ w_ab · sample(p + (a·u + b·v)·spacing): every tap lies in the plane through p
  // spanned by u and v (never along the normal).
  template <typename Sample>
  double apply(Sample&& sample, const glm::dvec3& p, const glm::dvec3& u, const glm::dvec3& v) const {
    double sum = 0.0;
    for (const Tap& t : taps_) sum += t.weight * static_cast<double>(sample(p + t.a * u + t.b * v));
    return sum;
  }
  // The taps as offsets a·u + b·v (mm, world) with their weights, for callers that map
  // them once into another space.
  struct Offset {
    glm::dvec3 offset;
    double weight;
  };
  std::vector<Offset> offsets(const glm::dvec3& u, const glm::dvec3& v) const;
  WallFilter filter() const { return filter_; }
  int size() const { return size_; }  // 1, 3 or 5
  double weight(int a, int b) const;  // 0 outside the kernel

 private:
  struct Tap {
    double a, b;  // offsets along u and v, mm
    double weight;
    int ia, ib;
  };
  WallFilter filter_;
  int size_ = 1;
  std::vector<Tap> taps_;
};

// ---------------------------------------------------------------------------------------
// Transfer function (§5.3.2, figure 5.27).

// HU in [hu_lo, hu_hi) gets `color` (linear RGB) and `opacity`: the opacity of 1 mm of
// that tissue, in [0, 1]. A step of Δ mm at depth weight f takes the opacity
// 1 − (1 − opacity)^(f·Δ / 1 mm), so the composite converges as the step shrinks and
// does not depend on the step for a homogeneous slab.
struct TransferRange {
  double hu_lo = 0.0;
  double hu_hi = 0.0;
  glm::vec3 color{0.0f};
  double opacity = 0.0;
};

class TransferFunction {
 public:
  // Throws InvalidInput (naming the range by index) unless each range has finite
  // bounds with lo < hi, colours finite and >= 0, opacity in [0, 1], and the ranges are
  // sorted and do not overlap. HU outside every range is fully transparent.
  explicit TransferFunction(std::vector<TransferRange> ranges);
  // The range holding hu, or null.
  const TransferRange* find(double hu) const;
  std::span<const TransferRange> ranges() const { return ranges_; }

  // The scale of figure 5.27 as its text describes it: air transparent, fat faint
  // yellow, the colon wall partly transparent pink, muscle (from its 40 HU of §5.3.1) and
  // blood slightly opaque red, contrast (from the 100 HU of §6.5) and bone opaque white.
  // The table and each choice the text leaves open: docs/behind-the-wall.md.
  static TransferFunction default_scale();

 private:
  std::vector<TransferRange> ranges_;
  std::vector<float> lower_;  // ranges_[i].hu_lo, for the binary search
};

// ---------------------------------------------------------------------------------------
// Probes.

struct MarchParams {
  double step_mm = 0.25;          // > 0
  double max_depth_mm = 20.0;     // > 0: the march ends here
  double falloff_mm = 0.0;        // 0: none; else opacity weight f(d) = max(0, 1 − d/falloff)
                                  // and the march ends at min(max_depth, falloff)
  double termination_opacity = 0.99;  // early ray termination, (0, 1]
  WallFilter filter = WallFilter::kNone;
  double filter_spacing_mm = 0.0;  // 0: the volume's smallest spacing
  double filter_sigma = 2.0;       // kGaussian5, in taps
  // Voxel units (the thesis's "falloff of 5 voxels"): when > 0 these replace step_mm and
  // falloff_mm, times the volume's smallest spacing (TransparencyShader, at shade time).
  double step_vox = 0.0;
  double falloff_vox = 0.0;
};
// The parameters with step_vox / falloff_vox (if set) turned into mm for a volume whose
// smallest spacing is min_spacing_mm.
MarchParams march_in_mm(const MarchParams& params, double min_spacing_mm);
// Throws InvalidInput naming the parameter if a length is not positive and finite (the
// falloffs and the voxel-unit lengths may be 0), the termination opacity is outside (0, 1] or sigma is not positive.
void check_march_params(const MarchParams& params);

struct Composite {
  glm::vec3 color{0.0f};  // premultiplied: Σ_k T_k α_k c_k
  float opacity = 0.0f;   // A = 1 − Π_k (1 − α_k)
  int samples = 0;
  // The probed depth of the composite: the opacity-weighted mean depth Σ_k T_k α_k d_k / A
  // (mm), where the light it shows comes from on average; NaN when A = 0.
  float depth_mm = std::numeric_limits<float>::quiet_NaN();
};

// Front-to-back compositing from `origin` along the unit `direction`: sample k at depth
// d_k = (k + 1/2)·step (the midpoint of its step, so the depth weight f is integrated
// exactly for the linear falloff), HU filtered by `kernel` in the plane orthogonal to
// `normal` when given, colour c_k and opacity α_k from the transfer function (above),
// C += T·α_k·c_k, T ·= 1 − α_k; stops past max_depth (or the falloff), or once
// 1 − T >= termination_opacity.
Composite composite_behind(const WorldSampler& sampler, const TransferFunction& transfer,
                           const glm::dvec3& origin, const glm::dvec3& direction, const glm::dvec3& normal,
                           const MarchParams& params, const WallParallelKernel* kernel);

// Threshold projection (§5.3.1): the depth (mm) along the unit `inward` direction from
// `origin` of the first sample above threshold_hu, samples every step_mm from step_mm to
// max_depth_mm, refined by linear interpolation between the last two samples (within one
// step of the true crossing). Empty if no sample within max_depth_mm is above it.
std::optional<double> threshold_depth(const WorldSampler& sampler, const glm::dvec3& origin,
                                      const glm::dvec3& inward, double threshold_hu, double max_depth_mm,
                                      double step_mm);

// Wall thickness (§6.3): from the surface at `origin` along `inward`, the depth (mm) where
// the value, having risen to threshold_hu or above (entering the wall), first falls below
// it again (leaving the wall into fat), interpolated between samples like
// threshold_depth. Empty if either does not happen within max_depth_mm.
std::optional<double> wall_thickness_depth(const WorldSampler& sampler, const glm::dvec3& origin,
                                           const glm::dvec3& inward, double threshold_hu,
                                           double max_depth_mm, double step_mm);

// ---------------------------------------------------------------------------------------
// Shaders. Each needs ShadingServices::volume at shade time (InternalError without it).
// Each writes the depth its probe found to ShadingPoint::probe_depth_out when asked: the
// threshold depth, the wall thickness (only where the wall ends within max_depth), the
// composite's depth_mm; nothing where the probe finds nothing.

// Colour maps of the depth shaders (render/colormap.h): sequential, 0 mm … max_mm.
// Threshold depth: shallow dark red → deep light yellow (ColorBrewer YlOrRd reversed):
// tissue close to the wall stands out. Wall thickness: thin light grey-green → thick
// through green, red and blue (the colours of figure 6.6).
Colormap threshold_depth_colormap(double max_mm);
Colormap wall_thickness_colormap(double max_mm);

struct ThresholdProjectionParams {
  double threshold_hu = 40.0;  // the thesis's muscle value
  double max_depth_mm = 6.0;
  double step_mm = 0.25;
  float strength = 0.85f;      // C = mix(wall, map(depth), strength); wall where none found
};

class ThresholdProjectionShader final : public WallColorShader {
 public:
  // Throws InvalidInput for non-positive/non-finite lengths or a strength outside [0, 1].
  ThresholdProjectionShader(const ThresholdProjectionParams& params, const PhongShader& base);
  WallLook look(const ShadingPoint& point, const ShadingServices& services) const override;
  const Colormap& colormap() const { return colormap_; }

 private:
  ThresholdProjectionParams params_;
  Colormap colormap_;
};

struct WallThicknessParams {
  double threshold_hu = -30.0;  // between wall (~40 HU) and fat (~−100 HU)
  double max_depth_mm = 15.0;
  double step_mm = 0.1;
  double colormap_max_mm = 8.0;
  float strength = 0.85f;       // as ThresholdProjectionParams
};

// The same probe per vertex: writes `wall_thickness` (float, mm) on every vertex of `mesh`,
// probing the HU volume from the vertex along −normal (the mesh's normals point into the
// lumen) as WallThicknessShader does at a hit, max_depth_mm where the wall does not end
// within it. Returns the number of such vertices. Throws InvalidInput for the parameters
// WallThicknessShader rejects. Parallel over vertices; deterministic.
std::size_t compute_wall_thickness(const Volume& hu_volume, SurfaceMesh& mesh, const WallThicknessParams& params);

class WallThicknessShader final : public WallColorShader {
 public:
  WallThicknessShader(const WallThicknessParams& params, const PhongShader& base);
  WallLook look(const ShadingPoint& point, const ShadingServices& services) const override;
  const Colormap& colormap() const { return colormap_; }

 private:
  WallThicknessParams params_;
  Colormap colormap_;
};

enum class TransparencyMode : std::uint8_t {
  kTransparent,  // §5.3.2
  kColorMapping  // §5.3.3
};

struct TransparencyParams {
  TransparencyMode mode = TransparencyMode::kTransparent;
  MarchParams march;
  glm::vec3 behind_color{0.0f};  // what shows through where the composite is transparent
};

// The march runs along the primary ray into the tissue from the hit. Each sample is lit
// like the wall at the hit (its D and S: tissue behind a thin wall gets the wall's light;
// gradients in noisy tissue are no normals), so with the composite (C, A):
//   kTransparent:  clamp(C ⊙ D + A·S + (1 − A)·behind_color)
//   kColorMapping: clamp((C + (1 − A)·wall colour) ⊙ D + S)   — the wall stays opaque,
//                  the composite is its texture, the Phong shading keeps the shape.
// A transfer function that is opaque at the first sample with the wall colour gives the
// base Phong image exactly (both modes).
class TransparencyShader final : public WallColorShader {
 public:
  TransparencyShader(const TransparencyParams& params, TransferFunction transfer, const PhongShader& base);
  WallLook look(const ShadingPoint& point, const ShadingServices& services) const override;
  glm::vec3 shade(const ShadingPoint& point, const ShadingServices& services) const override;
  Composite composite(const ShadingPoint& point, const ShadingServices& services) const;
  const TransparencyParams& params() const { return params_; }

 private:
  TransparencyParams params_;
  TransferFunction transfer_;
  std::optional<WallParallelKernel> kernel_;
};

// Magic lens (§3.3.3): `inside` within a screen-space disc (pixel centre distance to
// center_px below radius_px) or a world-space sphere (hit within radius_mm of center);
// `outside` elsewhere, so pixels outside are exactly the outside shader's.
struct MagicLensParams {
  enum class Shape : std::uint8_t { kDisc, kSphere } shape = Shape::kDisc;
  glm::dvec2 center_px{256.0, 256.0};
  double radius_px = 96.0;
  glm::dvec3 center{0.0};
  double radius_mm = 10.0;
};

class MagicLensShader final : public Shader {
 public:
  // Throws InvalidInput for a null shader or a radius that is not positive and finite.
  MagicLensShader(const MagicLensParams& params, std::unique_ptr<Shader> inside, std::unique_ptr<Shader> outside);
  bool in_lens(const ShadingPoint& point) const;
  glm::vec3 shade(const ShadingPoint& point, const ShadingServices& services) const override;
  glm::vec3 background() const override { return outside_->background(); }
  std::uint32_t required_attributes() const override {
    return inside_->required_attributes() | outside_->required_attributes();
  }

 private:
  MagicLensParams params_;
  std::unique_ptr<Shader> inside_;
  std::unique_ptr<Shader> outside_;
};

}  // namespace colonray
