// The mesh path's cost/accuracy knobs: a coarser marching-cubes grid ([surface] step)
// and quadric decimation ([surface] decimate). `colonray compare --sweep` reads their
// error against run time off the implicit reference.
#pragma once

#include <cstddef>

#include "meshing/marching_cubes.h"
#include "meshing/surface_mesh.h"
#include "src/core/volume.h"

namespace colonray {

class Progress;

// Marching cubes on every `step`-th sample along each index axis: the grid of samples
// (step·i, step·j, step·k), i.e. a volume with the same origin and direction matrix and
// spacing × step, so the surface stays in the same world place for any spacing and
// direction (a reflection keeps its winding rule). Samples past the last multiple of
// `step` on an axis (up to step − 1 of them) are left out of the coarse grid. Vertex
// normals come from the full-resolution volume: −g/|g| with g = Volume::gradient_trilinear
// at the vertex (the gradient the implicit path shades with); where that vanishes, the
// coarse grid's marching-cubes normal is kept. step = 1 is exactly marching_cubes().
// Throws InvalidInput if step < 1 or the coarse grid has fewer than 2 samples on an axis
// (the message names surface.step), and whatever marching_cubes() throws.
IsoSurface marching_cubes_stepped(const Volume& volume, const MarchingCubesOptions& options, int step,
                                  Progress* progress = nullptr);

struct DecimationReport {
  std::size_t faces_before = 0;
  std::size_t faces_after = 0;
};

// Decimates `mesh` to round(keep_fraction × faces) faces with OpenMesh's Decimater:
// quadric error metric (Garland & Heckbert 1997) as priority, normal-flipping module
// (no face turns by more than 90° in one collapse) as a veto. Collapses are half-edge
// collapses, so every remaining vertex is an original marching-cubes vertex (on the
// trilinear iso-surface); the Decimater only performs collapses that keep the mesh
// manifold, so a closed mesh stays closed. Afterwards vertex normals are re-taken from
// the volume gradient (as marching_cubes_stepped), not from the faces. The Decimater may
// stop above the target when no legal collapse is left. keep_fraction = 1 leaves the
// mesh untouched. Throws InvalidInput unless keep_fraction is in (0, 1] (the message
// names surface.decimate). `progress` (may be null) advances by one unit a collapse, up to
// decimation_work_units(faces, keep_fraction) in total.
DecimationReport decimate_mesh(SurfaceMesh& mesh, const Volume& volume, double keep_fraction,
                               Progress* progress = nullptr);
// Collapses needed to decimate `faces` faces to keep_fraction of them (each collapse on
// a closed mesh removes two faces).
std::size_t decimation_work_units(std::size_t faces, double keep_fraction);

// Sets every vertex normal of `mesh` to −g/|g|, g = volume.gradient_trilinear at the
// vertex (world mm); vertices where g vanishes or is not finite keep their normal.
void set_normals_from_volume(SurfaceMesh& mesh, const Volume& volume);

}  // namespace colonray
