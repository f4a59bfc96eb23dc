// Contrast fluid sticking to lesions (thesis §6.5, "Obtaining the small cluster contrast
// mask"): the voxels over 100 HU inside the wall mask of six lumen dilations, grouped into
// connected components; the clusters of 20-100 voxels are the thesis's flat-lesion
// candidates (its Appendix A: contrast films on flat lesions), larger ones are mostly
// contrast pools and tagged stool. The kept clusters are dilated like §6.4.2 (without the
// mean filter, which §6.5 found to degrade contrast) and coloured on the surface.
//
// Connectivity: 26 by default (the 3D analogue of the 8-connected 2D labelling the thesis
// describes); 6 is available. The size window is in voxels, as the thesis's: at
// 0.7 x 0.7 x 1.0 mm, 20-100 voxels are 9.8-49 mm³. Each cluster also reports its volume.
#pragma once

#include <cstddef>
#include <cstdint>
#include <limits>
#include <memory>
#include <vector>

#include <glm/glm.hpp>

#include "features/connected_components.h"
#include "features/dilation.h"
#include "features/wall_masks.h"
#include "meshing/surface_mesh.h"
#include "src/core/volume.h"

namespace colonray {

struct ContrastClusterParams {
  float threshold_hu = 100.0f;  // voxels strictly above this, HU
  int wall_layers = 6;          // the wall mask: layers 1..wall_layers of the WallMasks
  std::size_t min_voxels = 20;  // clusters smaller than this are dropped (noise)
  std::size_t max_voxels = 100; // clusters larger than this are dropped (pools) ...
  bool keep_large = false;      // ... unless keep_large (the variant of figure 6.19)
  Connectivity connectivity = Connectivity::k26;
  // Even with keep_large, clusters above this are dropped (counted in removed_large).
  std::size_t ceiling_voxels = std::numeric_limits<std::size_t>::max();
  // A cluster of at least bright_min_voxels but fewer than min_voxels is kept when its peak
  // lies more than bright_sigmas times the wall's noise σ (wall_noise_sigma_hu) above the
  // threshold (0: never).
  std::size_t bright_min_voxels = 0;
  double bright_sigmas = 0.0;
};


// The cluster chain in physical units, converted per volume by resolve_cluster_params: what
// scenes and `colonray candidates` use, so resampling a scan does not change what is found.
struct PhysicalClusterParams {
  float threshold_hu = 100.0f;
  // The wall mask: the thesis's six lumen dilations at its 0.78 mm, 4.69 mm deep.
  double wall_depth_mm = 6.0 * kThesisSpacingMm.x;
  // The thesis's 20-100 voxel window at its resolution: 11.0-54.9 mm³.
  double min_volume_mm3 = 20.0 * kThesisVoxelMm3;
  double max_volume_mm3 = 100.0 * kThesisVoxelMm3;
  // Clusters above max_volume_mm3 are kept (flagged `large`) up to ceiling_mm3: thick
  // tagging on a large flat lesion is real. false: the thesis's window (figure 6.15).
  bool keep_large = true;
  double ceiling_mm3 = 1500.0;
  Connectivity connectivity = Connectivity::k26;
  // Whatever the voxel size, a cluster needs this many voxels: on thick slices 11 mm³ is
  // 5 voxels of 0.9 x 0.9 x 2.5 mm, and 5 voxels of white noise over 100 HU in 40 HU wall
  // are common; a film is many voxels at any spacing.
  std::size_t min_voxels_floor = 10;
  // ... unless its peak is this many noise σ above the threshold: noise clusters of a few
  // voxels barely pass the threshold, a small film on thick slices has a bright core (the
  // two films the floor lost at 0.9 x 0.9 x 2.5 mm had 9 voxels and peaks 3.2 and 5.4 σ
  // above it; noise clusters of 5-14 voxels reached 1.9 σ). 0 turns this off.
  double floor_bright_sigmas = 2.5;
};

// The voxel parameters of `physical` on a grid whose wall masks are made with `masks`:
// wall_layers = the layers within wall_depth_mm (wall_layers_for_depth: round(depth /
// layer_mm), 6 for the defaults on any spacing), volumes / voxel volume rounded to the
// nearest count (at least 1). Throws InvalidInput for a non-positive or non-finite length
// or volume, min > max or max > ceiling.
ContrastClusterParams resolve_cluster_params(const PhysicalClusterParams& physical,
                                             const VolumeGeometry& geometry, const WallMaskParams& masks);

struct ContrastCluster {
  int id = 0;                       // 1..clusters.size(), raster order of the first voxel
  std::vector<std::size_t> voxels;  // linear indices, ascending
  double volume_mm3 = 0.0;          // voxels x voxel volume
  glm::dvec3 centroid{0.0};         // world LPS mm, unweighted mean of the voxel centres
  float peak_hu = 0.0f;             // largest sample
  glm::dvec3 peak_position{0.0};    // world LPS mm of that sample (first in raster order)
  bool large = false;               // above max_voxels (kept only with keep_large)
};

struct ContrastClusters {
  VolumeGeometry geometry;
  ContrastClusterParams params;
  std::vector<ContrastCluster> clusters;  // the kept ones
  std::size_t candidate_voxels = 0;       // voxels over the threshold in the wall mask
  std::size_t components = 0;             // all components before the size window
  std::size_t removed_small = 0;          // components below min_voxels
  std::size_t removed_large = 0;          // components above max_voxels (0 with keep_large)
  std::size_t kept_bright = 0;            // kept below min_voxels for their peak
  double noise_sigma_hu = 0.0;            // the wall's noise σ (estimated only for bright_sigmas > 0)
};

// The noise σ of the wall, HU: 1.4826 · median |v(x + 1) − v(x)| / √2 over the pairs of
// x-neighbours both in wall layers ceil(wall_layers / 2)..wall_layers (deep enough to miss
// the lumen edge's gradient). Exact for white noise on a smooth wall; correlated noise
// reads lower and structure higher. 0 without such pairs. Parallel; deterministic.
double wall_noise_sigma_hu(const Volume& volume, const WallMasks& masks, int wall_layers);

// Thresholds, masks, labels and filters by size. `masks` must come from
// layered_wall_masks on this volume with at least params.wall_layers layers. Throws
// InvalidInput for masks of other dimensions or with fewer layers, a non-finite threshold,
// wall_layers outside 1..255, or min_voxels > max_voxels. Deterministic.
ContrastClusters find_contrast_clusters(const Volume& volume, const WallMasks& masks,
                                        const ContrastClusterParams& params = {});

// The volume with the Gaussian of `splat` added around every voxel of every kept cluster
// (the §6.5 dilation; figure 6.15). `report` (may be null) gets the seed count and the
// largest raise. Throws InvalidInput for clusters of another geometry or bad parameters.
Volume dilate_clusters(const Volume& volume, const ContrastClusters& clusters,
                       const GaussianSplatParams& splat = {}, DilationReport* report = nullptr);

// The same with the contrast-weighted Gaussians of features/dilation.h: each cluster voxel
// weighted by its value minus the cluster threshold (the default in scenes).
Volume dilate_clusters_by_contrast(const Volume& volume, const ContrastClusters& clusters,
                                   const ContrastSplatParams& splat, DilationReport* report = nullptr);

// Writes the vertex properties `contrast` (int, the id of the cluster with the voxel
// nearest to the vertex, 0 = none) and `contrast_peak_hu` (float, that cluster's peak HU,
// 0 where none), considering cluster voxels within radius_mm of the vertex (world
// distance to the voxel centre). The default covers the ~2.8-4 mm by which the default
// dilation moves the surface away from the cluster. Returns the number of labelled
// vertices. Throws InvalidInput if radius_mm is not positive and finite. Parallel;
// deterministic (ties go to the smaller id).
std::size_t assign_contrast_properties(SurfaceMesh& mesh, const ContrastClusters& clusters,
                                       double radius_mm = 5.0);

// The same labelling for any world point (the implicit ray path labels hits with it): the
// cluster with the voxel nearest to the point within radius_mm, ties to the smaller id.
// Throws InvalidInput if radius_mm is not positive and finite. at() is thread-safe.
class ContrastLookup {
 public:
  struct Label {
    int id = 0;            // 0: no kept cluster voxel within the radius
    float peak_hu = 0.0f;  // the cluster's peak, 0 where none
  };
  ContrastLookup(const ContrastClusters& clusters, double radius_mm);
  ~ContrastLookup();
  ContrastLookup(ContrastLookup&&) noexcept;
  Label at(const glm::dvec3& world) const;

 private:
  struct Impl;
  std::unique_ptr<const Impl> impl_;
};

}  // namespace colonray
