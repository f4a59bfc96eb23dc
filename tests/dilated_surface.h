// The surface of figure 6.14 for tests and benchmarks: marching cubes of a dilated volume,
// its OpenMesh surface and the displacement against the original, as the pipeline's
// "dilated surface", "mesh build" and "mesh attributes" stages compute it.
#pragma once

#include "features/dilation.h"
#include "meshing/marching_cubes.h"
#include "src/core/errors.h"

namespace colonray {

struct DilatedSurface {
  SurfaceMesh mesh;  // with the displacement property
  MeshBuildReport build;
  DisplacementReport displacement;
};

// The volumes must have the same geometry (throws InvalidInput otherwise).
inline DilatedSurface extract_dilated_surface(const Volume& original, const Volume& dilated, float iso,
                                              const DisplacementParams& params = {}) {
  const VolumeGeometry& a = original.geometry();
  const VolumeGeometry& b = dilated.geometry();
  if (a.dims != b.dims || a.spacing != b.spacing || a.origin != b.origin || a.direction != b.direction) {
    throw InvalidInput("dilated surface: the original and dilated volumes differ in geometry");
  }
  DilatedSurface out;
  MarchingCubesOptions options;
  options.iso = iso;
  const IsoSurface surface = marching_cubes(dilated, options);
  out.mesh = to_surface_mesh(surface, &out.build);
  out.displacement = compute_displacement(original, out.mesh, iso, params);
  return out;
}

}  // namespace colonray
