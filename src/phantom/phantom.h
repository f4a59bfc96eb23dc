// The built-in colon phantom: a seeded CT colonography volume with exact ground truth.
//
// A body (elliptical cylinder of soft tissue, outside air around it) holds a closed,
// curved air tube along a smooth centerline: lumen (-1000 HU), a 3 mm wall (40 HU),
// fat (-100 HU) and soft tissue beyond. Haustral folds (rings and crescents), sessile
// and pedunculated polyps, flat lesions (some under a thin contrast film, tuned to the
// thesis's §6.5 clusters: peaks of 100-400 HU, 20-100 voxels above 100 HU at the default
// spacing), a gravity-dependent contrast pool with a flat fluid level, tagged and
// untagged stool on the dependent wall and blood in the fat are placed without overlap.
// Boundaries carry the exact Gaussian blur of a planar edge, Φ(distance / blur), then
// Gaussian white noise is added. Every size has the "hero" lesion: a contrast-covered
// flat lesion between two folds on the side wall of the first limb, identical for every
// seed (the seed perturbs the anatomy only away from it).
//
// Deterministic: the same parameters give bit-identical volumes and truth on any number
// of threads (counter-based noise per voxel, see src/core/random.h).
#pragma once

#include <memory>

#include <glm/glm.hpp>

#include "src/core/progress.h"
#include "src/core/volume.h"
#include "src/phantom/phantom_params.h"
#include "src/phantom/phantom_truth.h"

namespace colonray {

struct Phantom {
  Volume volume;  // float32 HU, geometry phantom_geometry(params)
  PhantomTruth truth;
};

// Generates the phantom. `progress`, if given, advances by one unit per z slice
// (phantom_geometry(params).dims.z units in all); `timings`, if given, receives the
// stages "phantom layout", "phantom tube index" and "phantom voxels". Throws
// InvalidInput for invalid params (see validate_phantom_params). Runs in parallel (TBB).
Phantom make_phantom(const PhantomParams& params, Progress* progress = nullptr,
                     Timings* timings = nullptr);

// The truth make_phantom would return, without generating the volume (milliseconds even
// for the full size). Throws InvalidInput for invalid params.
PhantomTruth make_phantom_truth(const PhantomParams& params);

struct PhantomAnatomy;

// The phantom's analytic HU field without noise: the blurred anatomy make_phantom samples
// at the voxel centres (before the white noise). Its iso-surface is the surface both ray
// paths approximate, so distances to it measure what the sampled volume, the trilinear
// model and the gradient normals lose, independently of either path. Thread-safe.
class PhantomField {
 public:
  // Throws InvalidInput for invalid params.
  explicit PhantomField(const PhantomParams& params);
  ~PhantomField();
  PhantomField(const PhantomField&) = delete;
  PhantomField& operator=(const PhantomField&) = delete;

  // Noise-free HU at a world point (mm). Brute force over the centerline: microseconds
  // a point, for measurements, not for volumes.
  double hu(const glm::dvec3& world_mm) const;
  // HU gradient (HU/mm, physical units) by central differences of `h_mm`.
  glm::dvec3 gradient(const glm::dvec3& world_mm, double h_mm = 0.02) const;
  // Signed distance from `world_mm` to the field's iso-surface at `iso_hu`, to first
  // order: (hu − iso) / |∇hu| (mm; > 0 on the tissue side). NaN where the gradient
  // vanishes (far from every boundary).
  double iso_distance_mm(const glm::dvec3& world_mm, double iso_hu) const;

 private:
  std::unique_ptr<const PhantomAnatomy> anatomy_;
  std::vector<std::pair<glm::dvec3, double>> item_bounds_;  // centre, radius (mm)
  double sigma_mm_ = 0.0;
  double reach_mm_ = 0.0;
};

}  // namespace colonray
