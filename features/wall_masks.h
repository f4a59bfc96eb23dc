// The lumen mask and the layered colon-wall masks of thesis §6.4.2 ("Obtaining the colon
// wall masks", figure 6.11).
//
// The lumen is the air below a threshold (−650 HU, the colon surface of DESIGN.md). The
// wall is grown from it by repeated dilations that alternate 26- and 6-connectivity (the
// thesis's 8 and 4 in 2D), each dilation minus everything before it stored as its own
// layer; the wall mask is the union of the layers.
//
// Anisotropic spacing: the layers are voxel steps, as in the thesis, not a physical
// distance. Along index axis a every layer is exactly one voxel thick, spacing[a] mm
// (0.7 mm in-plane and 1.0 mm between slices for the usual CT geometry); the cumulative
// thickness of n layers along axis a is n · spacing[a]. Obliquely, the alternating
// 26/6 steps approximate a Euclidean distance in voxel units within about 6 % (the
// octagonal distance: after n steps the extent along a voxel diagonal is 1.06 n in
// voxel units against n along an axis). So a layer stands for "one voxel deeper into the
// wall", and the same layer is thicker in millimetres along z than in-plane. That is
// what the masked filter needs (one layer = the voxels at the same depth, whatever their
// spacing) and it keeps the thesis's parameters (6 dilations, 5 x 5 x 5 filters)
// meaningful in voxels. wall_layer_thickness_mm() reports the thickness per axis.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include <glm/glm.hpp>

#include "features/connected_components.h"
#include "src/core/volume.h"

namespace colonray {

struct WallMaskParams {
  // Lumen: samples strictly below this, HU (NaN samples are never lumen).
  float lumen_threshold_hu = -650.0f;
  // Drop air components (6-connected) that touch the volume border: the air outside the
  // body, which the colon lumen never reaches in a CT colonography scan. Turn it off for
  // volumes cropped through the colon.
  bool exclude_border_air = true;
  // Number of dilations, 1..255. The contrast clusters of §6.5 use 6.
  int layers = 6;
  // Connectivity of the first dilation; the next ones alternate. The thesis lists "8 and
  // 4" (26 then 6 in 3D).
  Connectivity first_connectivity = Connectivity::k26;
};

struct WallMasks {
  VolumeGeometry geometry;
  std::vector<std::uint8_t> lumen;  // 1 = lumen, 0 = not; x fastest
  std::vector<std::uint8_t> layer;  // 0 = none (lumen or beyond the last layer), k = layer k
  int layer_count = 0;
  std::vector<Connectivity> layer_connectivity;  // [k - 1]: connectivity of dilation k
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

// The lumen mask and params.layers wall layers around it. Dilation never leaves the grid.
// Throws InvalidInput if params.layers is outside 1..255, the threshold is not finite, or
// the lumen mask is empty (the message says whether border air was removed).
// Runs in parallel over the frontier of the growing mask, never over the whole grid per
// layer; deterministic.
WallMasks layered_wall_masks(const Volume& volume, const WallMaskParams& params = {});

// Thickness of one layer along each index axis, mm: the spacing (see the file comment).
glm::dvec3 wall_layer_thickness_mm(const VolumeGeometry& geometry);

}  // namespace colonray
