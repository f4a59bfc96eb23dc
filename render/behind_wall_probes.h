// Behind-the-wall probes (thesis §5.3, §6.3, §6.4.1): sampling the HU volume in world
// coordinates, the wall-parallel filter, and the marches into the tissue behind a hit.
// Units: mm and HU; directions are world LPS unit vectors.
#pragma once

#include <cstdint>
#include <limits>
#include <optional>
#include <vector>

#include <glm/glm.hpp>

#include "render/transfer_function.h"
#include "src/core/volume.h"

namespace colonray {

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

}  // namespace colonray
