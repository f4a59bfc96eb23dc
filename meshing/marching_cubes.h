// Marching cubes: the iso-surface of a CT volume as a shared-vertex triangle soup.
//
// Lorensen & Cline 1987, with a case table derived from face rules so that it is
// watertight for every cell configuration, and ambiguous faces resolved by the
// asymptotic decider (Nielson & Hamann 1991). Runs in parallel as count -> prefix
// sum -> write over x-rows (as VTK's Flying Edges, Schroeder et al. 2015), so the
// output is identical for any thread count.
//
// How the case table is made (at static-initialisation time, not copied from a
// published table):
//  - A sample is "above" iff value >= iso (tissue side); otherwise (also NaN) it is
//    "below" (lumen side). A cell has 8 corner bits, corner c = x + 2y + 4z.
//  - On each of the 6 cube faces the crossed face edges are joined by segments. A face
//    whose diagonal corners are alike with 4 crossings is ambiguous; there the pairing
//    comes from the asymptotic decider: with g = value - iso (double) at the four
//    corners, the two above corners are joined through the face centre iff
//    g_below1 * g_below2 <= g_above1 * g_above2 (the sign of the bilinear saddle).
//    Both cells that share a face multiply the same two pairs of numbers, so they
//    always agree bit for bit.
//  - Every segment is oriented so that, seen from outside the cube, the below region
//    lies to its left (it starts on a crossed face edge whose counter-clockwise-first
//    corner is below). Every crossed cube edge then has one outgoing and one incoming
//    segment; the segments chain into closed loops.
//  - Each loop is fan-triangulated in traversal order, from the first vertex whose fan
//    has no diagonal lying in a cube face. Such a diagonal could be laid by the
//    neighbour cell too (four triangles on one edge). Loops that cross one face twice
//    (140 of the 1026 loops of the 656 distinct keys, with 8, 9 or 12 vertices) have no
//    such fan; they get the triangulation with the fewest diagonals in faces (dynamic
//    programming over the loop), no triangle lying entirely in a face, and diagonals
//    only in the ambiguous faces that a fixed rule (by the face's axis and corner
//    pattern, identical for both cells) gives to this cell rather than to its
//    neighbour. 116 loops need such diagonals; the surface stays watertight.
//    The traversal orientation makes every triangle's normal point toward the below
//    side in index space; the winding is flipped when the direction matrix is a
//    reflection (negative determinant), so it is right in world space too.
//  - Triangle lists are precomputed for all 256 corner cases x 2^6 face-decision bits;
//    a cell's key is its 8 corner bits plus one bit per ambiguous face.
//  - Interior (cube-centre) ambiguity is not resolved separately: two loops in one cell
//    are never joined by a tunnel (no MC33-style interior vertices), which is watertight
//    and consistent but may differ in topology from the trilinear interpolant inside a
//    cell.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <limits>
#include <memory>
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
  std::vector<glm::dvec3> positions;                    // world LPS mm; each crossed grid edge once
  std::vector<glm::vec3> normals;                       // unit, into the lumen: -grad f / |grad f|
  std::vector<std::array<std::uint32_t, 3>> triangles;  // winding: normal into the lumen

  std::size_t vertex_count() const { return positions.size(); }
  std::size_t triangle_count() const { return triangles.size(); }
};

// An edge vertex never lies closer than this fraction of its edge to either sample, so
// a sample exactly equal to the iso-value yields no coincident vertices and no
// zero-area triangles.
inline constexpr double kMinEdgeFraction = 1e-3;

// Extracts the iso-surface of `volume` at options.iso.
//
// Guarantees: one vertex per crossed grid edge, at t = (iso - v0) / (v1 - v0) along the
// edge clamped to [kMinEdgeFraction, 1 - kMinEdgeFraction], placed by world_from_voxel
// (spacing and direction matrix honoured, world LPS mm); consistent winding with
// counter-clockwise triangles seen from the lumen; no duplicate and no zero-area
// triangles; every edge interior to the volume shared by exactly two triangles, the
// surface open only on the volume's border. Vertex normals: the voxel gradients of
// Volume::gradient_at_voxel at the two edge samples interpolated by t, n = -g / |g|;
// where that gradient vanishes (|g| <= 1e-6 of the finite difference along the edge)
// or is not finite, the normal is the world edge direction towards the lower sample.
// Normals are always finite and unit.
//
// Order: vertices in row-major order of the voxel that owns their edge (each voxel
// owns its +x, +y, +z edges, in that order); triangles in row-major order of their
// cell. The output is identical for any thread count.
//
// `progress` (may be null) is advanced by marching_cubes_work_units(geometry) units in
// total, one per x-row in each of three passes.
//
// Throws InvalidInput if the volume has fewer than 2 samples on an axis, options.iso is
// not finite, or the surface needs more than 2^32 - 1 vertices.
IsoSurface marching_cubes(const Volume& volume, const MarchingCubesOptions& options,
                          Progress* progress = nullptr);

// The same, writing into `out` and reusing its capacity (its previous contents are
// replaced), for callers that extract surfaces repeatedly.
void marching_cubes(const Volume& volume, const MarchingCubesOptions& options, IsoSurface& out,
                    Progress* progress = nullptr);

// The part of marching_cubes(volume, options) that a region of world space can reach,
// for a frame that traces only that region (render/ray_reach.h): the same ids, vertex
// values and triangles, but written only for the cells whose world box the region may
// hold, and never touched elsewhere (neither computed nor paged in).
struct PartialIsoSurface {
  std::size_t vertex_count = 0;    // of the whole surface
  std::size_t triangle_count = 0;  // of the whole surface
  // Indexed by the whole surface's vertex and triangle ids; only the triangles of
  // `written` and the vertices they name hold values.
  std::unique_ptr<glm::dvec3[]> positions;
  std::unique_ptr<glm::vec3[]> normals;
  std::unique_ptr<std::array<std::uint32_t, 3>[]> triangles;
  // Written triangle ids as ascending, disjoint [begin, end) ranges.
  std::vector<std::array<std::size_t, 2>> written;
  // Bounds of every vertex of the whole surface (lo > hi when it has none).
  glm::dvec3 lo{std::numeric_limits<double>::infinity()};
  glm::dvec3 hi{-std::numeric_limits<double>::infinity()};
};

// True when no point of the world box [lo, hi] (mm) can be reached.
using WorldBoxExcluded = std::function<bool(const glm::dvec3& lo, const glm::dvec3& hi)>;

// Marching cubes over the cells `excluded` does not rule out: every triangle whose own
// bounding box `excluded` does not rule out is in a written range, with the vertices
// it names, exactly as marching_cubes gives them (ranges may hold more: cells are
// tested in runs of 16 along x). Classification and counting still read the whole
// volume, so the ids and the bounds are the whole surface's. Throws as marching_cubes.
PartialIsoSurface marching_cubes_within(const Volume& volume, const MarchingCubesOptions& options,
                                        const WorldBoxExcluded& excluded, Progress* progress = nullptr);

// Units marching_cubes advances a Progress by for a volume of this geometry.
std::size_t marching_cubes_work_units(const VolumeGeometry& geometry);

}  // namespace colonray
