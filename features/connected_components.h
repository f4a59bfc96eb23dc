// Connected-component labelling of a binary voxel mask, in runs.
//
// Used for the contrast clusters of thesis §6.5 (Shapiro & Stockman's two-pass labelling,
// "Computer Vision" 2002, §3.4) and for removing the air outside the body from the lumen
// mask. The labelling works on x-runs of foreground voxels instead of single voxels (the
// run-based variant of the same two-pass scheme, as in He et al. 2008): pass 1 finds the
// runs of every x-row in parallel (count -> prefix sum -> write), pass 2 joins runs of
// neighbouring rows in a union-find forest, pass 3 numbers the components.
//
// Why not ITK's ConnectedComponentImageFilter, the well-kept choice (rejected on purpose):
//  - memory: it writes one label per voxel. On the full 512 x 512 x 450 volume that is
//    470 MB (uint32) or 940 MB (ITK's default unsigned long) for masks that hold a few
//    thousand contrast voxels, plus an itk::Image copy of the mask (118 MB); the lumen
//    border-air pass labels ~10^7 air voxels. Runs cost 16 bytes per run: a few MB. The
//    whole lesion chain must stay well under 4 GB next to the volume, two dilated copies
//    and the mesh (bench/README.md, "Lesions": 2.2 GB peak).
//  - layering: ITK is confined to src/io (DESIGN.md: features depend on src/core only;
//    shared/LIBS.md: 6-9 s and ~400 MB to compile per ITK translation unit), and the
//    filter would make colonray_features link all of ITK.
// The labelling is checked against a breadth-first flood fill on random masks for both
// connectivities (tests/test_contrast_clusters.cpp, ConnectedComponents.*).
//
// Component ids are 1..count, in raster order (z, then y, then x) of each component's
// first voxel: the same mask gives the same ids on any number of threads.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include <glm/glm.hpp>

namespace colonray {

// 6: voxels sharing a face; 26: sharing a face, an edge or a corner (the 3D analogue of
// the thesis's 8-connectivity in 2D).
enum class Connectivity : int { k6 = 6, k26 = 26 };

// "6" or "26".
const char* connectivity_name(Connectivity connectivity);

// Foreground voxels x_begin <= x < x_end of row (y, z).
struct VoxelRun {
  std::int32_t x_begin = 0;
  std::int32_t x_end = 0;
  std::int32_t y = 0;
  std::int32_t z = 0;
  std::int32_t length() const { return x_end - x_begin; }
};

struct Components {
  glm::ivec3 dims{0};
  std::vector<VoxelRun> runs;                   // every run, raster order
  std::vector<std::uint32_t> run_component;     // per run: its component id, 1..count()
  std::vector<std::uint64_t> component_voxels;  // [id - 1]: voxels in component id

  std::size_t count() const { return component_voxels.size(); }
};

// Labels the non-zero voxels of `mask` (x fastest, then y, then z; dims.x * dims.y *
// dims.z entries). Throws InvalidInput if a dimension is not positive, the mask size does
// not match or a dimension exceeds 2^31 - 1. Runs in parallel; deterministic.
Components connected_components(const glm::ivec3& dims, std::span<const std::uint8_t> mask,
                                Connectivity connectivity);

// Per component ([id - 1]): 1 if any of its voxels lies on the grid's border (x, y or z
// equal to 0 or to dims - 1), else 0.
std::vector<std::uint8_t> components_touching_border(const Components& components);

// Per component ([id - 1]): the linear voxel indices (x + dims.x * (y + dims.y * z)),
// ascending, of every component whose `select[id - 1]` is non-zero; an empty list for the
// others. `select` must have count() entries (throws InvalidInput otherwise).
std::vector<std::vector<std::size_t>> component_voxel_lists(const Components& components,
                                                            std::span<const std::uint8_t> select);

}  // namespace colonray
