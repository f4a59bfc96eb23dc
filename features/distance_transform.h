// Exact Euclidean distance transform of a binary voxel mask, in millimetres.
//
// Felzenszwalb & Huttenlocher, "Distance Transforms of Sampled Functions" (Theory of
// Computing 8, 2012): the squared distance is separable, so three 1D passes (x, then y,
// then z), each the lower envelope of parabolas (q·h − p·h)² + f(p) with the axis's
// spacing h, give the exact squared distance between voxel centres in physical units
// for any anisotropic spacing (as Saito & Toriwaki 1994). Linear in the voxel count;
// lines run in parallel, and the output is the same for any thread count.
//
// The distance is between sample centres along orthogonal axes: for a volume whose
// direction matrix is a rotation (orthonormal columns, as DICOM direction cosines) it is
// the world distance. Voxels outside the grid are not background: only mask voxels with
// value 0 count.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include <glm/glm.hpp>

namespace colonray {

// For every voxel, the squared distance (mm²) from its centre to the centre of the
// nearest voxel with mask value 0 (0 for those voxels themselves); +inf everywhere when
// the mask has no 0. `mask` is x fastest, then y, then z, of size dims.x·dims.y·dims.z.
// Throws InvalidInput if a dimension is not positive, the mask size does not match or
// a spacing is not positive and finite.
std::vector<float> squared_distance_to_background_mm2(std::span<const std::uint8_t> mask,
                                                      const glm::ivec3& dims,
                                                      const glm::dvec3& spacing_mm);

// The square root of the above, mm.
std::vector<float> distance_to_background_mm(std::span<const std::uint8_t> mask,
                                             const glm::ivec3& dims, const glm::dvec3& spacing_mm);

}  // namespace colonray
