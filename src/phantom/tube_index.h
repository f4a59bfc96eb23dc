// A grid of cells over a volume that answers "which centerline segment is closest to
// this voxel" exactly, with a handful of segment tests per voxel.
//
// The dense centerline polyline is grouped into chunks of consecutive segments, each
// with a bounding sphere (for cells) and a bounding capsule around its chord (for
// voxels). For every cell of about 4 mm, chunks that cannot hold the
// closest point of any voxel in the cell are dropped by bounds (a chunk whose lower
// bound exceeds the best upper bound plus the cell's diameter), and cells farther than
// `reach_mm` from the curve are marked far. A voxel then walks its cell's candidates in
// increasing lower bound and stops as soon as no remaining chunk can be closer, so the
// result equals the brute-force closest point (ties aside) at a fraction of the cost.
// Local items (bounding spheres) are binned into the cells they may touch.
//
// Hand-written rather than an Embree point query or a CGAL AABB tree: the query is
// per voxel on a regular grid, so per-cell candidate lists amortise the search over
// about a hundred voxels and keep src/phantom free of render and CGAL dependencies.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include <glm/glm.hpp>

#include "src/core/volume.h"
#include "src/phantom/centerline_curve.h"
#include "src/phantom/phantom_anatomy.h"

namespace colonray {

class TubeIndex {
 public:
  // `curve` and the geometry must outlive the index; the geometry's direction must be
  // the identity (the phantom's). Runs in parallel; deterministic.
  TubeIndex(const CenterlineCurve& curve, const VolumeGeometry& grid, double reach_mm,
            std::span<const ItemBounds> items, double cell_mm = 4.0);

  std::size_t cell_of(int i, int j, int k) const {
    return static_cast<std::size_t>(i / cell_voxels_.x) +
           static_cast<std::size_t>(cell_dims_.x) *
               (static_cast<std::size_t>(j / cell_voxels_.y) +
                static_cast<std::size_t>(cell_dims_.y) *
                    static_cast<std::size_t>(k / cell_voxels_.z));
  }
  // False when every voxel of the cell is farther than reach_mm from the curve.
  bool near(std::size_t cell) const { return chunk_offsets_[cell + 1] > chunk_offsets_[cell]; }
  // The closest point of the curve to `p`, which must lie in `cell` (a near cell).
  // `hint`, a segment that is probably close (the previous voxel's), only speeds up the
  // search. A closest point at a shared sample is reported on the later segment (t = 0),
  // so the answer does not depend on the hint.
  CenterlineProjection closest(const glm::dvec3& p, std::size_t cell,
                               std::size_t hint = kNoHint) const;
  static constexpr std::size_t kNoHint = static_cast<std::size_t>(-1);
  // Items whose bounds may touch the cell.
  std::span<const std::uint32_t> items(std::size_t cell) const {
    return {item_ids_.data() + item_offsets_[cell], item_ids_.data() + item_offsets_[cell + 1]};
  }

  const glm::ivec3& cell_dims() const { return cell_dims_; }
  std::size_t near_cell_count() const;
  // Mean number of candidate chunks over near cells.
  double mean_candidates() const;

 private:
  struct Chunk {
    glm::dvec3 center{0.0};  // bounding sphere of the chunk's samples
    double radius = 0.0;
    glm::dvec3 chord_start{0.0}, chord{0.0};  // first sample, last minus first
    double chord_len_sq = 0.0;
    double deviation = 0.0;  // largest distance of a sample from the chord
    std::uint32_t first_segment = 0, end_segment = 0;
  };
  struct Candidate {
    std::uint32_t chunk = 0;
    double lower_bound = 0.0;  // cell centre to chunk sphere minus the cell's half diagonal
  };

  static double chord_distance_sq(const Chunk& chunk, const glm::dvec3& p);

  const CenterlineCurve& curve_;
  glm::ivec3 cell_voxels_{1}, cell_dims_{1};
  std::vector<Chunk> chunks_;
  std::vector<std::size_t> chunk_offsets_;  // per cell, into candidates_ (size cells + 1)
  std::vector<Candidate> candidates_;
  std::vector<std::size_t> item_offsets_;
  std::vector<std::uint32_t> item_ids_;
};

}  // namespace colonray
