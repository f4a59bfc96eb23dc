// Mesh invariants: counts that say whether a triangle mesh is a closed, consistently
// oriented 2-manifold, plus its area and enclosed volume.
//
// Used by the tests (marching cubes must give a watertight, consistently oriented
// surface with the Euler characteristic of its topology) and by `colonray info`.
#pragma once

#include <cstddef>
#include <cstdint>

#include "meshing/surface_mesh.h"

namespace colonray {

struct IsoSurface;

struct MeshTopology {
  std::size_t vertices = 0;  // all vertices, also those no face uses
  std::size_t edges = 0;     // distinct undirected vertex pairs of the faces
  std::size_t faces = 0;
  std::size_t boundary_edges = 0;      // used by exactly one face
  std::size_t non_manifold_edges = 0;  // used by more than two faces
  // Edges that two of their faces traverse in the same direction (for an edge with
  // more than two faces: some direction used twice). Zero on an orientable,
  // consistently wound mesh.
  std::size_t inconsistent_edges = 0;
  // Faces with area < kDegenerateFaceArea mm^2 or a vertex index used twice (such
  // faces count in `faces`, and their distinct edges in `edges`).
  std::size_t degenerate_faces = 0;
  // Faces over the same vertex set as an earlier face (counted once per extra copy).
  std::size_t duplicate_faces = 0;
  std::size_t isolated_vertices = 0;  // vertices no face uses
  // Connected components of the faces (faces sharing a vertex are connected).
  std::size_t components = 0;
  // V - E + F: 2 for a sphere, 0 for a torus, 2 - 2g for a closed surface of genus g;
  // summed over components.
  std::int64_t euler_characteristic = 0;
  double area_mm2 = 0.0;
  // Signed volume by the divergence theorem, (1/6) sum (p0 . (p1 x p2)) with the face
  // normal given by the right-hand rule on the winding. Positive when the normals point
  // out of the enclosed region. Marching-cubes normals point into the lumen, so a tissue
  // ball in air (a polyp) has positive volume and an air ball inside tissue (the colon
  // lumen) has negative volume whose magnitude is the lumen volume. Meaningful for
  // closed meshes; computed about the centre of the bounding box, so it does not depend
  // on where the mesh sits in world space.
  double enclosed_volume_mm3 = 0.0;

  // Every edge has exactly two faces, traversed in opposite directions.
  bool closed_and_consistent() const {
    return boundary_edges == 0 && non_manifold_edges == 0 && inconsistent_edges == 0;
  }
};

// Faces smaller than this are degenerate, mm^2.
inline constexpr double kDegenerateFaceArea = 1e-12;

// Counts of an iso-surface (its positions and triangles; indices must be in range, else
// InvalidInput). Deterministic, O(V + F) apart from per-vertex sorting of a few entries.
MeshTopology analyze_topology(const IsoSurface& surface);

// The same for a SurfaceMesh (deleted faces and vertices, if any, are skipped).
MeshTopology analyze_topology(const SurfaceMesh& mesh);

}  // namespace colonray
