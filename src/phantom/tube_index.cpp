#include "src/phantom/tube_index.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "src/core/check.h"

namespace colonray {

namespace {
constexpr std::uint32_t kSegmentsPerChunk = 8;
}  // namespace

double TubeIndex::chord_distance_sq(const Chunk& c, const glm::dvec3& p) {
  const glm::dvec3 ap = p - c.chord_start;
  double t = c.chord_len_sq > 0.0 ? glm::dot(ap, c.chord) / c.chord_len_sq : 0.0;
  t = t < 0.0 ? 0.0 : (t > 1.0 ? 1.0 : t);
  const glm::dvec3 r = ap - t * c.chord;
  return glm::dot(r, r);
}

TubeIndex::TubeIndex(const CenterlineCurve& curve, const VolumeGeometry& grid, double reach_mm,
                     std::span<const ItemBounds> items, double cell_mm)
    : curve_(curve) {
  CHECK(curve.segment_count() > 0, "empty centerline");
  CHECK(grid.direction == glm::dmat3(1.0), "tube index needs an axis-aligned grid");
  for (int a = 0; a < 3; ++a) {
    cell_voxels_[a] = std::max(1, static_cast<int>(std::lround(cell_mm / grid.spacing[a])));
    cell_dims_[a] = (grid.dims[a] + cell_voxels_[a] - 1) / cell_voxels_[a];
  }
  // Chunks of consecutive segments with bounding spheres of their sample points (a
  // segment lies in the convex hull of its end points, so in the sphere).
  const std::vector<CenterlineSample>& samples = curve.samples();
  const std::uint32_t segments = static_cast<std::uint32_t>(curve.segment_count());
  for (std::uint32_t first = 0; first < segments; first += kSegmentsPerChunk) {
    Chunk c;
    c.first_segment = first;
    c.end_segment = std::min(first + kSegmentsPerChunk, segments);
    glm::dvec3 sum(0.0);
    for (std::uint32_t n = first; n <= c.end_segment; ++n) sum += samples[n].position;
    c.center = sum / static_cast<double>(c.end_segment - first + 1);
    for (std::uint32_t n = first; n <= c.end_segment; ++n) {
      c.radius = std::max(c.radius, glm::length(samples[n].position - c.center));
    }
    // The polyline of the chunk lies within `deviation` of its chord (the capsule is
    // convex and holds every sample).
    c.chord_start = samples[first].position;
    c.chord = samples[c.end_segment].position - c.chord_start;
    c.chord_len_sq = glm::dot(c.chord, c.chord);
    for (std::uint32_t n = first; n <= c.end_segment; ++n) {
      c.deviation = std::max(c.deviation, std::sqrt(chord_distance_sq(c, samples[n].position)));
    }
    chunks_.push_back(c);
  }

  // Per layer of cells (along z) in parallel: candidate chunks and items of each cell;
  // layers are then concatenated in order, so the result does not depend on threads.
  const int layers = cell_dims_.z;
  const std::size_t per_layer =
      static_cast<std::size_t>(cell_dims_.x) * static_cast<std::size_t>(cell_dims_.y);
  struct Layer {
    std::vector<std::size_t> chunk_counts, item_counts;
    std::vector<Candidate> candidates;
    std::vector<std::uint32_t> items;
  };
  std::vector<Layer> out(static_cast<std::size_t>(layers));
  tbb::parallel_for(
      tbb::blocked_range<int>(0, layers, 1), [&](const tbb::blocked_range<int>& range) {
        std::vector<Candidate> scratch;
        std::vector<double> lower(chunks_.size());
        for (int ck = range.begin(); ck != range.end(); ++ck) {
          Layer& layer = out[static_cast<std::size_t>(ck)];
          layer.chunk_counts.assign(per_layer, 0);
          layer.item_counts.assign(per_layer, 0);
          for (int cj = 0; cj < cell_dims_.y; ++cj) {
            for (int ci = 0; ci < cell_dims_.x; ++ci) {
              const glm::ivec3 c(ci, cj, ck);
              const glm::ivec3 lo_v = c * cell_voxels_;
              const glm::ivec3 hi_v = glm::min(lo_v + cell_voxels_, grid.dims) - 1;
              const glm::dvec3 lo = grid.origin + grid.spacing * glm::dvec3(lo_v);
              const glm::dvec3 hi = grid.origin + grid.spacing * glm::dvec3(hi_v);
              const glm::dvec3 q = 0.5 * (lo + hi);
              const double h = 0.5 * glm::length(hi - lo);
              const std::size_t slot =
                  static_cast<std::size_t>(ci) +
                  static_cast<std::size_t>(cell_dims_.x) * static_cast<std::size_t>(cj);

              // Pass 1: bounds. best_upper bounds the distance from q to the curve.
              double best_upper = std::numeric_limits<double>::infinity();
              double best_lower = std::numeric_limits<double>::infinity();
              scratch.clear();
              for (std::size_t n = 0; n < chunks_.size(); ++n) {
                const double dc = glm::length(q - chunks_[n].center);
                best_upper = std::min(best_upper, dc + chunks_[n].radius);
                const double lb = std::max(0.0, dc - chunks_[n].radius);
                best_lower = std::min(best_lower, lb);
                lower[n] = lb;
              }
              // Pass 2: a far cell has no candidates; otherwise keep every chunk that may
              // hold the closest point of some voxel in the cell.
              if (best_lower - h <= reach_mm) {
                for (std::size_t n = 0; n < chunks_.size(); ++n) {
                  if (lower[n] <= best_upper + 2.0 * h) {
                    scratch.push_back({static_cast<std::uint32_t>(n), lower[n] - h});
                  }
                }
                std::sort(scratch.begin(), scratch.end(),
                          [](const Candidate& x, const Candidate& y) {
                            return x.lower_bound < y.lower_bound ||
                                   (x.lower_bound == y.lower_bound && x.chunk < y.chunk);
                          });
              }
              layer.chunk_counts[slot] = scratch.size();
              layer.candidates.insert(layer.candidates.end(), scratch.begin(), scratch.end());
              // Items whose bounding sphere meets the cell's.
              std::size_t item_count = 0;
              if (!scratch.empty()) {
                for (std::size_t n = 0; n < items.size(); ++n) {
                  if (glm::length(q - items[n].center) <= items[n].radius_mm + h) {
                    layer.items.push_back(static_cast<std::uint32_t>(n));
                    ++item_count;
                  }
                }
              }
              layer.item_counts[slot] = item_count;
            }
          }
        }
      });
  // Prefix sums over all cells, then copy the layers in order.
  const std::size_t cells = per_layer * static_cast<std::size_t>(layers);
  chunk_offsets_.assign(cells + 1, 0);
  item_offsets_.assign(cells + 1, 0);
  std::size_t cell = 0;
  for (const Layer& layer : out) {
    for (std::size_t n = 0; n < per_layer; ++n, ++cell) {
      chunk_offsets_[cell + 1] = chunk_offsets_[cell] + layer.chunk_counts[n];
      item_offsets_[cell + 1] = item_offsets_[cell] + layer.item_counts[n];
    }
    candidates_.insert(candidates_.end(), layer.candidates.begin(), layer.candidates.end());
    item_ids_.insert(item_ids_.end(), layer.items.begin(), layer.items.end());
  }
  CHECK(candidates_.size() == chunk_offsets_.back() && item_ids_.size() == item_offsets_.back(),
        "tube index offsets");
}

CenterlineProjection TubeIndex::closest(const glm::dvec3& p, std::size_t cell,
                                        std::size_t hint) const {
  CenterlineProjection best;
  best.distance_sq = std::numeric_limits<double>::infinity();
  if (hint < curve_.segment_count()) best = curve_.project_segment(p, hint);
  for (std::size_t n = chunk_offsets_[cell]; n < chunk_offsets_[cell + 1]; ++n) {
    const Candidate& cand = candidates_[n];
    // Candidates are sorted by a lower bound valid for every voxel of the cell.
    if (cand.lower_bound > 0.0 && cand.lower_bound * cand.lower_bound > best.distance_sq) break;
    const Chunk& chunk = chunks_[cand.chunk];
    const double lb = std::sqrt(chord_distance_sq(chunk, p)) - chunk.deviation;
    if (lb > 0.0 && lb * lb > best.distance_sq) continue;
    for (std::uint32_t s = chunk.first_segment; s < chunk.end_segment; ++s) {
      const CenterlineProjection c = curve_.project_segment(p, s);
      if (c.distance_sq < best.distance_sq ||
          (c.distance_sq == best.distance_sq && c.segment < best.segment)) {
        best = c;
      }
    }
  }
  DCHECK(best.distance_sq < std::numeric_limits<double>::infinity());
  // A shared sample belongs to the later segment, whichever segment found it.
  if (best.t >= 1.0 && best.segment + 1 < curve_.segment_count()) {
    best = curve_.project_segment(p, best.segment + 1);
  }
  return best;
}

std::size_t TubeIndex::near_cell_count() const {
  std::size_t n = 0;
  for (std::size_t c = 0; c + 1 < chunk_offsets_.size(); ++c) n += near(c) ? 1 : 0;
  return n;
}

double TubeIndex::mean_candidates() const {
  const std::size_t near_cells = near_cell_count();
  return near_cells == 0
             ? 0.0
             : static_cast<double>(candidates_.size()) / static_cast<double>(near_cells);
}

}  // namespace colonray
