// The lumen mask and the layered colon-wall masks of thesis §6.4.2 ("Obtaining the colon
// wall masks", figure 6.11).
//
// The lumen is the air below a threshold (−650 HU, the colon surface of DESIGN.md). The
// wall around it is cut into layers, each "the voxels at the same depth", and the wall mask
// is the union of the layers. Two ways to measure the depth:
//
//  - kDistance (the default): the exact Euclidean distance, mm, from the voxel's centre to
//    the nearest lumen voxel's centre (features/distance_transform.h, spacing per axis).
//    The wall reaches depth_mm on every axis of an anisotropic grid and layer k holds the
//    depths in ((k − 1)·layer_mm, k·layer_mm]. The defaults are the thesis's six dilations
//    of its 0.78 mm voxels: 4.69 mm in six layers of 0.78 mm. On a grid coarser than a
//    layer some layers are empty along that axis (on 2.5 mm slices the first slice above
//    the lumen is at depth 2.5 mm, layer 4); a depth below the largest spacing leaves the
//    first slice out of the wall along that axis.
//  - kVoxelSteps (the thesis read literally): repeated dilations alternating 26- and
//    6-connectivity (the thesis's 8 and 4 in 2D), each dilation minus everything before it
//    one layer. Along index axis a every layer is exactly one voxel, spacing[a] mm, thick
//    (0.7 mm in-plane and 1.0 mm between slices for the usual CT geometry; n layers are
//    n · spacing[a]); obliquely the alternating steps approximate a Euclidean distance in
//    voxel units within about 6 % (the octagonal distance). So on anisotropic data the same
//    layer count is thicker in millimetres along z than in-plane.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include <glm/glm.hpp>

#include "features/connected_components.h"
#include "src/core/volume.h"

namespace colonray {

// The thesis's data (§6.4.2: "512x512x500 voxels which equals approximately 400x400x450
// mm"): 0.78 x 0.78 x 0.9 mm, 0.549 mm³ a voxel. Its voxel parameters mean these lengths
// and volumes.
inline constexpr glm::dvec3 kThesisSpacingMm{400.0 / 512.0, 400.0 / 512.0, 450.0 / 500.0};
inline constexpr double kThesisVoxelMm3 = kThesisSpacingMm.x * kThesisSpacingMm.y * kThesisSpacingMm.z;

enum class WallMetric {
  kDistance,    // Euclidean depth in mm (the default)
  kVoxelSteps,  // alternating 26/6 dilations, one voxel step per layer
};

struct WallMaskParams {
  // Lumen: samples strictly below this, HU (NaN samples are never lumen).
  float lumen_threshold_hu = -650.0f;
  // Drop air components (6-connected) that touch the volume border: the air outside the
  // body, which the colon lumen never reaches in a CT colonography scan. Turn it off for
  // volumes cropped through the colon.
  bool exclude_border_air = true;
  WallMetric metric = WallMetric::kDistance;
  // kDistance: how deep the wall reaches from the lumen, mm, and the thickness of one
  // layer, mm (at most 255 layers).
  double depth_mm = 6.0 * kThesisSpacingMm.x;
  double layer_mm = kThesisSpacingMm.x;
  // kVoxelSteps: number of dilations, 1..255, and the connectivity of the first one (the
  // next ones alternate; the thesis lists "8 and 4", 26 then 6 in 3D).
  int layers = 6;
  Connectivity first_connectivity = Connectivity::k26;
};

struct WallMasks {
  VolumeGeometry geometry;
  std::vector<std::uint8_t> lumen;  // 1 = lumen, 0 = not; x fastest
  std::vector<std::uint8_t> layer;  // 0 = none (lumen or beyond the last layer), k = layer k
  // kDistance: the groups the masked wall filter averages within, "the voxels at the same
  // depth": the depth below the iso-surface itself (not the voxel-centre distance of
  // `layer`, which overstates it by up to a cell diagonal depending on how the grid sits on
  // the surface), in bands of layer_mm (1.., 0 outside the wall). So a film voxel is
  // averaged with voxels at its own depth under the surface on every grid, not with the
  // air-to-tissue edge. kVoxelSteps: empty (the layers are the steps).
  std::vector<std::uint8_t> shell;
  // The labels the masked filter groups by.
  const std::vector<std::uint8_t>& filter_groups() const { return shell.empty() ? layer : shell; }
  int layer_count = 0;
  WallMetric metric = WallMetric::kDistance;
  double layer_mm = 0.0;                         // kDistance: thickness of one layer
  std::vector<Connectivity> layer_connectivity;  // kVoxelSteps, [k - 1]: connectivity of dilation k
  std::vector<std::size_t> layer_voxels;         // [k - 1]: voxels in layer k
  std::size_t lumen_voxels = 0;
  std::size_t border_air_voxels = 0;  // air removed because it touches the border

  std::size_t index(int i, int j, int k) const {
    return static_cast<std::size_t>(i) +
           static_cast<std::size_t>(geometry.dims.x) *
               (static_cast<std::size_t>(j) +
                static_cast<std::size_t>(geometry.dims.y) * static_cast<std::size_t>(k));
  }
  // In the wall mask of the first `layers` layers (all layers by default).
  bool in_wall(std::size_t voxel, int layers = 255) const {
    return layer[voxel] != 0 && layer[voxel] <= layers;
  }
  std::size_t wall_voxels() const;
};

// The lumen mask alone: 1 where volume < threshold_hu, without the border air when
// exclude_border_air is set. `border_air_voxels` (may be null) receives the number of air
// voxels removed. Runs in parallel; deterministic.
std::vector<std::uint8_t> threshold_lumen_mask(const Volume& volume, float threshold_hu,
                                               bool exclude_border_air,
                                               std::size_t* border_air_voxels = nullptr);

// The lumen mask and the wall layers around it (see the file comment); the wall never
// leaves the grid. Throws InvalidInput if the depth or the layer thickness is not positive
// and finite or makes more than 255 layers (kDistance), params.layers is outside 1..255
// (kVoxelSteps), the threshold is not finite, or the lumen mask is empty (the message says
// whether border air was removed). kDistance runs the distance transform over the lumen's
// bounding box grown by the depth; kVoxelSteps runs over the frontier of the growing mask.
// Both run in parallel and are deterministic.
WallMasks layered_wall_masks(const Volume& volume, const WallMaskParams& params = {});

// How many layers of masks made with `params` lie within depth_mm of the lumen: round(depth /
// layer_mm) for kDistance; for kVoxelSteps round(depth / the smaller in-plane spacing) of
// `geometry` (in-plane only: along z each step is one slice). At least 1, at most 255.
int wall_layers_for_depth(const WallMaskParams& params, const VolumeGeometry& geometry, double depth_mm);

// The parameters with the wall reaching at least depth_mm (more layers, same thickness).
WallMaskParams deep_enough(WallMaskParams params, const VolumeGeometry& geometry, double depth_mm);

// Thickness of one kVoxelSteps layer along each index axis, mm: the spacing.
glm::dvec3 wall_layer_thickness_mm(const VolumeGeometry& geometry);

}  // namespace colonray
