// The scene's lesion analysis: [lesions] (wall masks, masked filter, flat-lesion dilation,
// contrast clusters, candidates; thesis §6.4.2, §6.5, §8.3) and where the rendered surface
// comes from ([surface] source). docs/scene-reference.md lists every key; docs/lesions.md
// describes the method.
#pragma once

#include <string_view>

#include "features/candidates.h"
#include "features/contrast_clusters.h"
#include "features/dilation.h"
#include "features/wall_masks.h"

namespace colonray {

// [surface] source: the volume marching cubes (and the implicit caster) work on.
enum class SurfaceSource {
  kOriginal,         // the HU volume as read
  kDilatedLesions,   // §6.4.2: Gaussians added around filtered wall voxels over the threshold
  kDilatedClusters,  // §6.5: Gaussians added around the voxels of the kept contrast clusters
};
std::string_view to_string(SurfaceSource source);  // "original", "dilated_lesions", "dilated_clusters"

// [lesions]
struct LesionSpec {
  // Wall masks; lumen_threshold_hu is set from [surface] iso.
  WallMaskParams masks{};
  // §6.4.2: filter (filter_wall, filter kind/size/σ), threshold and Gaussian.
  DilationParams dilation{};
  // §6.5 in physical units: threshold, wall depth, volume window, keep_large, ceiling,
  // connectivity, converted per volume (resolve_cluster_params). The clusters are dilated
  // with dilation.splat.
  PhysicalClusterParams clusters{};
  // Vertices within this distance of a kept cluster voxel carry its id and peak, mm.
  double contrast_radius_mm = 5.0;
  // Displacement search along the normal, mm.
  DisplacementParams displacement{};
  // contrast-elevated candidates: gravity and the score threshold.
  glm::dvec3 gravity{0.0, 1.0, 0.0};
  double min_score = 0.5;

  // The candidate parameters these settings give (masks, clusters, gravity, min_score),
  // with iso_hu the colon surface.
  CandidateParams candidate_params(float iso_hu) const;
};

}  // namespace colonray
