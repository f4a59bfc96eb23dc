#include "features/lumen_mask.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <numeric>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "src/core/check.h"
#include "src/core/errors.h"

namespace colonray {

namespace {

// Connected components are labelled here rather than with ITK's
// ConnectedComponentImageFilter because ITK is linked only into src/io (DESIGN.md keeps
// features free of it) and because a run-based union-find touches each voxel once in a
// parallel pass and then only the runs (about 1 M for the full phantom against 118 M
// voxels), which a generic per-voxel labelling does not.

// A maximal run of air along x in one row.
struct Run {
  int x0 = 0, x1 = 0;  // inclusive
};

// Union-find over run indices with path halving and union by smaller index, so the root
// of every set is its smallest run index: deterministic for any order of unions.
class DisjointSets {
 public:
  explicit DisjointSets(std::size_t n) : parent_(n) {
    std::iota(parent_.begin(), parent_.end(), std::size_t{0});
  }
  std::size_t find(std::size_t a) {
    while (parent_[a] != a) {
      parent_[a] = parent_[parent_[a]];
      a = parent_[a];
    }
    return a;
  }
  void unite(std::size_t a, std::size_t b) {
    a = find(a);
    b = find(b);
    if (a == b) return;
    if (a < b) std::swap(a, b);
    parent_[a] = b;
  }

 private:
  std::vector<std::size_t> parent_;
};

struct RowRuns {
  std::vector<Run> runs;                // all runs, row by row
  std::vector<std::size_t> row_begin;  // runs of row r: [row_begin[r], row_begin[r + 1])
};

// Pass 1 (count), 2 (prefix sum), 3 (write): the air runs of every x-row, rows in
// storage order (row r = j + ny · k).
RowRuns find_runs(const Volume& volume, float threshold) {
  const glm::ivec3 d = volume.dims();
  const std::size_t rows = static_cast<std::size_t>(d.y) * static_cast<std::size_t>(d.z);
  const float* v = volume.samples().data();
  const std::size_t nx = static_cast<std::size_t>(d.x);
  auto is_air = [threshold](float value) { return value < threshold; };  // NaN: not air
  std::vector<std::size_t> counts(rows + 1, 0);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, rows), [&](const auto& range) {
    for (std::size_t r = range.begin(); r != range.end(); ++r) {
      const float* row = v + r * nx;
      std::size_t n = 0;
      bool inside = false;
      for (std::size_t i = 0; i < nx; ++i) {
        const bool air = is_air(row[i]);
        if (air && !inside) ++n;
        inside = air;
      }
      counts[r] = n;
    }
  });
  RowRuns out;
  out.row_begin.assign(rows + 1, 0);
  std::exclusive_scan(counts.begin(), counts.end(), out.row_begin.begin(), std::size_t{0});
  out.runs.resize(out.row_begin[rows]);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, rows), [&](const auto& range) {
    for (std::size_t r = range.begin(); r != range.end(); ++r) {
      const float* row = v + r * nx;
      std::size_t w = out.row_begin[r];
      int i = 0;
      while (i < d.x) {
        if (!is_air(row[i])) {
          ++i;
          continue;
        }
        const int start = i;
        while (i < d.x && is_air(row[i])) ++i;
        out.runs[w++] = Run{start, i - 1};
      }
      CHECK(w == out.row_begin[r + 1], "run count mismatch in row ", r);
    }
  });
  return out;
}

// Unites the runs of row `a` with those of row `b` that touch them: overlapping x
// ranges for a face neighbour, ranges within one voxel for an edge or corner neighbour
// (`widen` = 1).
void unite_rows(const RowRuns& rr, std::size_t a, std::size_t b, int widen, DisjointSets& sets) {
  std::size_t ia = rr.row_begin[a], ib = rr.row_begin[b];
  const std::size_t ea = rr.row_begin[a + 1], eb = rr.row_begin[b + 1];
  while (ia < ea && ib < eb) {
    const Run& ra = rr.runs[ia];
    const Run& rb = rr.runs[ib];
    if (ra.x1 + widen < rb.x0) {
      ++ia;
    } else if (rb.x1 + widen < ra.x0) {
      ++ib;
    } else {
      sets.unite(ia, ib);
      // Advance the run that ends first; the other may touch the next one too.
      if (ra.x1 < rb.x1) {
        ++ia;
      } else {
        ++ib;
      }
    }
  }
}

}  // namespace

bool LumenMask::contains_source_voxel(const glm::ivec3& v) const {
  const glm::ivec3 c = v - offset;
  if (c.x < 0 || c.y < 0 || c.z < 0 || c.x >= dims.x || c.y >= dims.y || c.z >= dims.z) {
    return false;
  }
  return voxels[index(c.x, c.y, c.z)] != 0;
}

LumenMask extract_lumen_mask(const Volume& volume, const LumenMaskOptions& options) {
  if (!std::isfinite(options.threshold_hu)) {
    throw InvalidInput(concat("lumen mask: threshold ", options.threshold_hu,
                              " HU is not finite; expected the air/tissue threshold (-650 HU)"));
  }
  if (volume.empty()) throw InvalidInput("lumen mask: the volume is empty");
  const glm::ivec3 d = volume.dims();
  const std::size_t ny = static_cast<std::size_t>(d.y);

  // Passes 1-3: runs of air per row.
  const RowRuns rr = find_runs(volume, options.threshold_hu);

  // Pass 4: unite runs of neighbouring rows. Each row looks back at the rows with a
  // smaller (j, k) that can touch it: (j-1, k) and (j, k-1) always, the diagonal rows
  // (j±1, k-1), (j-1, k) widened, (j-1, k-1) for 26-connectivity.
  DisjointSets sets(rr.runs.size());
  const bool full = options.connectivity == VoxelConnectivity::k26;
  const int widen = full ? 1 : 0;
  for (int k = 0; k < d.z; ++k) {
    for (int j = 0; j < d.y; ++j) {
      const std::size_t r = static_cast<std::size_t>(j) + ny * static_cast<std::size_t>(k);
      if (rr.row_begin[r] == rr.row_begin[r + 1]) continue;
      // Runs in the same row never touch (they are maximal); neighbours in y and z do.
      if (j > 0) unite_rows(rr, r, r - 1, widen, sets);
      if (k > 0) unite_rows(rr, r, r - ny, widen, sets);
      if (full && k > 0) {
        if (j > 0) unite_rows(rr, r, r - ny - 1, 1, sets);
        if (j + 1 < d.y) unite_rows(rr, r, r - ny + 1, 1, sets);
      }
    }
  }

  // Pass 5: per root, the voxel count, the bounding box and whether it touches the border.
  struct Stats {
    std::size_t voxels = 0;
    glm::ivec3 lo{std::numeric_limits<int>::max()}, hi{std::numeric_limits<int>::min()};
    bool border = false;
  };
  std::vector<std::size_t> root(rr.runs.size());
  std::vector<std::size_t> root_slot(rr.runs.size(), SIZE_MAX);
  std::vector<Stats> stats;
  for (int k = 0; k < d.z; ++k) {
    for (int j = 0; j < d.y; ++j) {
      const std::size_t r = static_cast<std::size_t>(j) + ny * static_cast<std::size_t>(k);
      for (std::size_t n = rr.row_begin[r]; n < rr.row_begin[r + 1]; ++n) {
        const std::size_t top = sets.find(n);
        if (root_slot[top] == SIZE_MAX) {
          root_slot[top] = stats.size();
          stats.emplace_back();
        }
        root[n] = root_slot[top];
        Stats& s = stats[root[n]];
        const Run& run = rr.runs[n];
        s.voxels += static_cast<std::size_t>(run.x1 - run.x0 + 1);
        s.lo = glm::min(s.lo, glm::ivec3(run.x0, j, k));
        s.hi = glm::max(s.hi, glm::ivec3(run.x1, j, k));
        if (run.x0 == 0 || run.x1 == d.x - 1 || j == 0 || j == d.y - 1 || k == 0 ||
            k == d.z - 1) {
          s.border = true;
        }
      }
    }
  }

  // Inside-air components, largest first (ties: first met in storage order).
  std::vector<std::size_t> inside;
  for (std::size_t c = 0; c < stats.size(); ++c) {
    if (!stats[c].border) inside.push_back(c);
  }
  if (inside.empty()) {
    throw InvalidInput(concat("lumen mask: no air (< ", options.threshold_hu,
                              " HU) inside the body: ", stats.size(),
                              " air component(s), all touching the volume border; expected an "
                              "air-filled colon surrounded by tissue"));
  }
  std::stable_sort(inside.begin(), inside.end(), [&](std::size_t a, std::size_t b) {
    return stats[a].voxels > stats[b].voxels;
  });

  std::size_t chosen_slot = 0;  // index into `inside`
  if (options.seed_world) {
    const glm::dvec3 seed = *options.seed_world;
    const glm::dvec3 idx = volume.geometry().voxel_from_world(seed);
    const glm::ivec3 v(static_cast<int>(std::lround(idx.x)), static_cast<int>(std::lround(idx.y)),
                       static_cast<int>(std::lround(idx.z)));
    if (!std::isfinite(idx.x) || !std::isfinite(idx.y) || !std::isfinite(idx.z) || v.x < 0 ||
        v.y < 0 || v.z < 0 || v.x >= d.x || v.y >= d.y || v.z >= d.z) {
      throw InvalidInput(concat("lumen mask: seed (", seed.x, ", ", seed.y, ", ", seed.z,
                                ") mm lies outside the volume; expected a world LPS point in the "
                                "colon lumen"));
    }
    const float hu = volume.at(v.x, v.y, v.z);
    // The run of the row that holds the seed voxel, if the voxel is air.
    const std::size_t r = static_cast<std::size_t>(v.y) + ny * static_cast<std::size_t>(v.z);
    std::size_t found = SIZE_MAX;
    for (std::size_t n = rr.row_begin[r]; n < rr.row_begin[r + 1]; ++n) {
      if (rr.runs[n].x0 <= v.x && v.x <= rr.runs[n].x1) found = root[n];
    }
    const auto it = found == SIZE_MAX ? inside.end() : std::find(inside.begin(), inside.end(), found);
    if (it == inside.end()) {
      throw InvalidInput(concat(
          "lumen mask: seed (", seed.x, ", ", seed.y, ", ", seed.z, ") mm is at voxel (", v.x, ", ",
          v.y, ", ", v.z, ") with ", hu, " HU, which is ",
          found == SIZE_MAX ? "not air" : "air connected to the volume border (outside the body)",
          "; expected a point in the air of the colon lumen (< ", options.threshold_hu, " HU)"));
    }
    chosen_slot = static_cast<std::size_t>(it - inside.begin());
  }

  LumenMask mask;
  mask.source = volume.geometry();
  for (std::size_t c : inside) mask.components.push_back({stats[c].voxels, stats[c].lo, stats[c].hi});
  mask.chosen = chosen_slot;
  const std::size_t chosen = inside[chosen_slot];
  const Stats& s = stats[chosen];
  // The lumen never touches the border, so the one-voxel margin stays inside the volume.
  mask.offset = s.lo - glm::ivec3(1);
  mask.dims = s.hi - s.lo + glm::ivec3(3);
  mask.voxels.assign(static_cast<std::size_t>(mask.dims.x) * static_cast<std::size_t>(mask.dims.y) *
                         static_cast<std::size_t>(mask.dims.z),
                     0);
  mask.lumen_voxels = s.voxels;
  // Pass 6: write the chosen component's runs, rows in parallel (disjoint writes).
  tbb::parallel_for(tbb::blocked_range<int>(s.lo.z, s.hi.z + 1), [&](const auto& range) {
    for (int k = range.begin(); k != range.end(); ++k) {
      for (int j = s.lo.y; j <= s.hi.y; ++j) {
        const std::size_t r = static_cast<std::size_t>(j) + ny * static_cast<std::size_t>(k);
        for (std::size_t n = rr.row_begin[r]; n < rr.row_begin[r + 1]; ++n) {
          if (root[n] != chosen) continue;
          const Run& run = rr.runs[n];
          const std::size_t base =
              mask.index(run.x0 - mask.offset.x, j - mask.offset.y, k - mask.offset.z);
          std::fill_n(mask.voxels.begin() + static_cast<std::ptrdiff_t>(base), run.x1 - run.x0 + 1,
                      std::uint8_t{1});
        }
      }
    }
  });
  return mask;
}

}  // namespace colonray
