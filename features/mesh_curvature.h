// Mesh-based shape index and curvedness: a local polynomial (jet) fitted to each vertex's
// k-ring neighbourhood, read off in Monge form (Cazals & Pouget 2005, "Estimating
// differential quantities using polynomial fitting of osculating jets"; CGAL's
// Monge_via_jet_fitting). The mesh counterpart of features/shape_index.h, for surfaces
// that come without a volume (decimated, dilated or imported meshes) and to compare the
// two estimates.
//
// Conventions as features/shape_index.h (DESIGN.md): vertex normals point into the
// lumen; a principal curvature is positive where the surface bends away from the
// lumen-side viewer (a cap); k1 >= k2; SI and CV from shape_index() and curvedness().
// CGAL's Monge form counts curvature positive where the surface bends towards its
// normal, so the fit is oriented with comply_wrt_given_normal(−n) (n the vertex normal):
// its k1, k2 and directions are then ours as they stand. Where a vertex normal is zero or
// not finite, the area-weighted normal of the incident faces (counter-clockwise seen from
// the lumen, so also into the lumen) orients the fit.
//
// Accuracy (shared/LIBS.md, measured on marching-cubes spheres; re-measured in
// tests/test_mesh_curvature.cpp): 3 rings at degree 2 gives about 2 % relative error of
// k1; 2 rings 4 %; 1 ring is unusable (45 %); degree 4 is worse. About 20 µs a vertex on
// one thread (bench/bench_curvature.cpp), against about 2.3 µs for the volumetric estimate.
// On near-axis-aligned stretches of a 1 mm-slice mesh the marching-cubes staircase shows
// through the 3-ring (curvedness errors of 10–25 % there on the test torus, median 4 %).
//
// Output properties: the same names as the volumetric estimate (shape_index, curvedness,
// k1, k2, k1_direction, k2_direction of meshing/surface_mesh.h) so shaders and exports
// read either; a property_suffix (e.g. "_mesh") keeps a second set beside the first.
#pragma once

#include <string>

#include "features/shape_index.h"
#include "meshing/surface_mesh.h"

namespace colonray {

class Progress;

struct MeshCurvatureOptions {
  // Neighbourhood: the vertex and every vertex within this many edges, 1 to 8.
  int rings = 3;
  // Degree of the fitted jet, 2 to 4 (principal curvatures need at least 2).
  int fitting_degree = 2;
  bool write_principal_curvatures = true;   // k1, k2
  bool write_principal_directions = false;  // k1_direction, k2_direction (Vec3f)
  std::string property_suffix{};            // as VolumetricCurvatureOptions
};

// Fits every vertex of `mesh` and writes the float properties shape_index and curvedness
// (+ k1, k2, and the unit tangent Vec3f directions as asked; names from
// meshing/surface_mesh.h plus the suffix, persistent). A vertex whose neighbourhood has
// fewer points than the jet has coefficients ((d + 1)(d + 2)/2: 6 at degree 2; isolated
// vertices, tiny components), or whose fit is not finite, or that has no usable normal,
// gets the planar values (SI 0.5, CV 0, k1 = k2 = 0, directions a fixed tangent pair or
// zero) and is counted in CurvatureReport::undefined. Runs in parallel over vertices; the
// result is identical for any thread count. `progress` (may be null) advances by one unit
// per vertex. Throws InvalidInput if rings or fitting_degree is out of range, or the mesh
// holds deleted vertices (call garbage_collection() first).
CurvatureReport compute_mesh_curvature(SurfaceMesh& mesh, const MeshCurvatureOptions& options = {},
                                       Progress* progress = nullptr);

}  // namespace colonray
