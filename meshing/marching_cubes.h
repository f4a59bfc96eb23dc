// Marching cubes: the iso-surface of a CT volume as a shared-vertex triangle soup.
//
// Lorensen & Cline 1987, with a case table derived from face rules so that it is
// watertight for every cell configuration, and ambiguous faces resolved by the
// asymptotic decider (Nielson & Hamann 1991). Runs in parallel as count -> prefix
// sum -> write over x-rows (as VTK's Flying Edges), so the output is identical for any
// thread count.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include <glm/glm.hpp>

#include "src/core/volume.h"

namespace colonray {

class Progress;

struct MarchingCubesOptions {
  // Iso-value in HU. Samples with value >= iso are "above" (tissue side), samples
  // below are the lumen side.
  float iso = -650.0f;
};

// Shared-vertex triangle mesh straight out of marching cubes.
struct IsoSurface {
  std::vector<glm::dvec3> positions;  // world LPS mm; each crossed grid edge once
  std::vector<glm::vec3> normals;     // unit, into the lumen: -grad f / |grad f|
  std::vector<std::array<std::uint32_t, 3>> triangles;  // winding: normal into the lumen

  std::size_t vertex_count() const { return positions.size(); }
  std::size_t triangle_count() const { return triangles.size(); }
};

// Extracts the iso-surface of `volume` at options.iso.
//
// Guarantees: one vertex per crossed grid edge, lying on the linear interpolant along
// the edge (moved at most kMinEdgeFraction of the edge away from a sample whose value
// equals the iso-value, so no triangle degenerates); consistent winding with
// counter-clockwise triangles seen from the lumen; no duplicate and no zero-area
// triangles; every interior edge shared by exactly two triangles. Vertex normals come
// from the trilinear volume gradient (Volume::gradient_at_voxel interpolated along the
// edge); where that gradient vanishes, the normal points along the edge towards the
// lower sample. Throws InvalidInput if the volume has fewer than 2 samples on an axis
// or options.iso is not finite.
IsoSurface marching_cubes(const Volume& volume, const MarchingCubesOptions& options,
                          Progress* progress = nullptr);

}  // namespace colonray
