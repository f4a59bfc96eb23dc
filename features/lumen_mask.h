// The colon lumen as a voxel mask: the air inside the body.
//
// Air is every sample below the threshold (−650 HU, the colon surface of DESIGN.md; NaN
// is not air). Air connected to the border of the volume is the air around the body and
// is never lumen. Of the remaining air components the lumen is the one that contains a
// seed point when one is given, else the largest one (most voxels; ties go to the
// component met first in storage order). Components are found by run-based
// connected-component labelling (x-runs of air found in parallel, joined by union-find
// across rows), and the result is the same for any thread count.
//
// Used by the centerline (features/centerline.h) and anything that needs "inside the
// colon" as a set of voxels. Indices are voxel indices of the source volume; the mask
// is stored cropped to the lumen's bounding box plus a one-voxel margin of background,
// so neighbour lookups inside the crop never leave it.
#pragma once

#include <cstddef>
#include <cstdint>
#include <optional>
#include <vector>

#include <glm/glm.hpp>

#include "src/core/volume.h"

namespace colonray {

// Which voxels touch: 6 (faces) or 26 (faces, edges and corners).
enum class VoxelConnectivity { k6 = 6, k26 = 26 };

struct LumenMaskOptions {
  // Air is value < threshold_hu.
  float threshold_hu = -650.0f;
  // World LPS mm. When set, the lumen is the inside-air component of the voxel nearest
  // to it; when empty, the largest inside-air component.
  std::optional<glm::dvec3> seed_world;
  // 6 keeps air apart across a wall that is one voxel thick diagonally; 26 joins it.
  VoxelConnectivity connectivity = VoxelConnectivity::k6;
};

// One connected air component that does not touch the volume border.
struct AirComponent {
  std::size_t voxels = 0;
  glm::ivec3 lo{0}, hi{0};  // inclusive voxel bounding box
};

// A binary mask over a box of the source volume's voxels.
struct LumenMask {
  VolumeGeometry source;  // geometry of the volume the mask came from
  glm::ivec3 offset{0};   // voxel index in the source of the mask's voxel (0, 0, 0)
  glm::ivec3 dims{0};     // size of the cropped box, voxels
  std::vector<std::uint8_t> voxels;  // 1 = lumen, x fastest; size dims.x · dims.y · dims.z
  std::size_t lumen_voxels = 0;      // number of 1s
  // Every inside-air component (the chosen one among them), largest first.
  std::vector<AirComponent> components;
  std::size_t chosen = 0;  // index into components

  std::size_t index(int i, int j, int k) const {
    return static_cast<std::size_t>(i) +
           static_cast<std::size_t>(dims.x) *
               (static_cast<std::size_t>(j) + static_cast<std::size_t>(dims.y) *
                                                  static_cast<std::size_t>(k));
  }
  // Mask value at a voxel index of the SOURCE volume; false outside the crop.
  bool contains_source_voxel(const glm::ivec3& v) const;
  // World LPS mm of the mask voxel (i, j, k) (crop indices).
  glm::dvec3 world_from_mask_voxel(const glm::dvec3& ijk) const {
    return source.world_from_voxel(ijk + glm::dvec3(offset));
  }
  glm::dvec3 mask_voxel_from_world(const glm::dvec3& world) const {
    return source.voxel_from_world(world) - glm::dvec3(offset);
  }
};

// Extracts the lumen mask of `volume`. Parallel (threshold and run finding per x-row);
// the result does not depend on the number of threads.
// Throws InvalidInput if the threshold is not finite, if there is no air component
// inside the body (every air voxel touches the border, or there is no air), or if the
// seed lies outside the volume or its nearest voxel is not inside-air (the message gives
// the seed, the voxel and its HU).
LumenMask extract_lumen_mask(const Volume& volume, const LumenMaskOptions& options = {});

}  // namespace colonray
