#include "features/connected_components.h"

#include <algorithm>
#include <cstring>
#include <limits>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "src/core/check.h"
#include "src/core/errors.h"

namespace colonray {

const char* connectivity_name(Connectivity connectivity) {
  return connectivity == Connectivity::k6 ? "6" : "26";
}

namespace {

// Union-find over run indices with path halving; the root of a set is its smallest
// member, so roots (and therefore ids) do not depend on the order of the unions.
class RunForest {
 public:
  explicit RunForest(std::size_t n) : parent_(n) {
    for (std::size_t i = 0; i < n; ++i) parent_[i] = static_cast<std::uint32_t>(i);
  }
  std::uint32_t find(std::uint32_t a) {
    while (parent_[a] != a) {
      parent_[a] = parent_[parent_[a]];
      a = parent_[a];
    }
    return a;
  }
  void unite(std::uint32_t a, std::uint32_t b) {
    a = find(a);
    b = find(b);
    if (a == b) return;
    if (a < b) {
      parent_[b] = a;
    } else {
      parent_[a] = b;
    }
  }

 private:
  std::vector<std::uint32_t> parent_;
};

// Joins every pair of runs of rows `a` and `b` (ranges into the run list) that touch:
// overlap in x, widened by `slack` voxels (0 for face neighbours, 1 for the diagonal
// neighbours of 26-connectivity). Both ranges are sorted by x; a two-pointer sweep.
void join_rows(const std::vector<VoxelRun>& runs, std::size_t a_begin, std::size_t a_end,
               std::size_t b_begin, std::size_t b_end, int slack, RunForest& forest) {
  std::size_t i = a_begin, j = b_begin;
  while (i < a_end && j < b_end) {
    const VoxelRun& ra = runs[i];
    const VoxelRun& rb = runs[j];
    if (ra.x_begin < rb.x_end + slack && rb.x_begin < ra.x_end + slack) {
      forest.unite(static_cast<std::uint32_t>(i), static_cast<std::uint32_t>(j));
    }
    // Advance the run that ends first; the other may still touch the next one.
    if (ra.x_end < rb.x_end) {
      ++i;
    } else {
      ++j;
    }
  }
}

}  // namespace

Components connected_components(const glm::ivec3& dims, std::span<const std::uint8_t> mask,
                                Connectivity connectivity) {
  if (dims.x <= 0 || dims.y <= 0 || dims.z <= 0) {
    throw InvalidInput(concat("connected components: grid of ", dims.x, " x ", dims.y, " x ",
                              dims.z, " voxels; expected positive dimensions"));
  }
  const std::size_t nx = static_cast<std::size_t>(dims.x);
  const std::size_t rows = static_cast<std::size_t>(dims.y) * static_cast<std::size_t>(dims.z);
  if (mask.size() != nx * rows) {
    throw InvalidInput(concat("connected components: mask has ", mask.size(),
                              " entries for a grid of ", dims.x, " x ", dims.y, " x ", dims.z,
                              " voxels"));
  }
  Components out;
  out.dims = dims;

  // Pass 1: runs per x-row, counted, prefix-summed and written, rows in parallel.
  auto for_each_run = [&](std::size_t row, auto emit) {
    const std::uint8_t* line = mask.data() + row * nx;
    std::size_t x = 0;
    while (x < nx) {
      while (x < nx && line[x] == 0) ++x;
      if (x == nx) break;
      const std::size_t begin = x;
      while (x < nx && line[x] != 0) ++x;
      emit(begin, x);
    }
  };
  std::vector<std::size_t> row_offset(rows + 1, 0);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, rows, 64),
                    [&](const tbb::blocked_range<std::size_t>& r) {
                      for (std::size_t row = r.begin(); row != r.end(); ++row) {
                        std::size_t n = 0;
                        for_each_run(row, [&](std::size_t, std::size_t) { ++n; });
                        row_offset[row + 1] = n;
                      }
                    });
  for (std::size_t row = 0; row < rows; ++row) row_offset[row + 1] += row_offset[row];
  const std::size_t run_count = row_offset[rows];
  if (run_count >= std::numeric_limits<std::uint32_t>::max()) {
    throw InvalidInput(concat("connected components: ", run_count,
                              " runs; at most 2^32 - 2 are supported"));
  }
  out.runs.resize(run_count);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, rows, 64),
                    [&](const tbb::blocked_range<std::size_t>& r) {
                      for (std::size_t row = r.begin(); row != r.end(); ++row) {
                        std::size_t at = row_offset[row];
                        const auto y = static_cast<std::int32_t>(row % static_cast<std::size_t>(dims.y));
                        const auto z = static_cast<std::int32_t>(row / static_cast<std::size_t>(dims.y));
                        for_each_run(row, [&](std::size_t b, std::size_t e) {
                          out.runs[at++] = VoxelRun{static_cast<std::int32_t>(b),
                                                    static_cast<std::int32_t>(e), y, z};
                        });
                      }
                    });

  // Pass 2: join touching runs of each row with the rows before it in raster order
  // (serial: a union-find over ~10^6 runs takes milliseconds).
  RunForest forest(run_count);
  const int slack = connectivity == Connectivity::k26 ? 1 : 0;
  auto row_of = [&](int y, int z) {
    return static_cast<std::size_t>(y) + static_cast<std::size_t>(dims.y) * static_cast<std::size_t>(z);
  };
  for (int z = 0; z < dims.z; ++z) {
    for (int y = 0; y < dims.y; ++y) {
      const std::size_t row = row_of(y, z);
      const std::size_t b = row_offset[row], e = row_offset[row + 1];
      if (b == e) continue;
      auto join = [&](int ny, int nz) {
        if (ny < 0 || ny >= dims.y || nz < 0) return;
        const std::size_t other = row_of(ny, nz);
        join_rows(out.runs, b, e, row_offset[other], row_offset[other + 1], slack, forest);
      };
      join(y - 1, z);
      join(y, z - 1);
      if (connectivity == Connectivity::k26) {
        join(y - 1, z - 1);
        join(y + 1, z - 1);
      }
    }
  }

  // Pass 3: ids in order of each component's first run.
  out.run_component.assign(run_count, 0);
  for (std::size_t r = 0; r < run_count; ++r) {
    const std::uint32_t root = forest.find(static_cast<std::uint32_t>(r));
    if (root == r) {
      out.component_voxels.push_back(0);
      out.run_component[r] = static_cast<std::uint32_t>(out.component_voxels.size());
    } else {
      // The root is the smallest run of the set, so it already has its id.
      DCHECK(root < r);
      out.run_component[r] = out.run_component[root];
    }
    out.component_voxels[out.run_component[r] - 1] +=
        static_cast<std::uint64_t>(out.runs[r].length());
  }
  return out;
}

std::vector<std::uint8_t> components_touching_border(const Components& components) {
  std::vector<std::uint8_t> touches(components.count(), 0);
  const glm::ivec3& d = components.dims;
  for (std::size_t r = 0; r < components.runs.size(); ++r) {
    const VoxelRun& run = components.runs[r];
    if (run.x_begin == 0 || run.x_end == d.x || run.y == 0 || run.y == d.y - 1 || run.z == 0 ||
        run.z == d.z - 1) {
      touches[components.run_component[r] - 1] = 1;
    }
  }
  return touches;
}

std::vector<std::vector<std::size_t>> component_voxel_lists(const Components& components,
                                                            std::span<const std::uint8_t> select) {
  if (select.size() != components.count()) {
    throw InvalidInput(concat("component voxel lists: ", select.size(),
                              " selection flags for ", components.count(), " components"));
  }
  std::vector<std::vector<std::size_t>> lists(components.count());
  for (std::size_t c = 0; c < components.count(); ++c) {
    if (select[c]) lists[c].reserve(static_cast<std::size_t>(components.component_voxels[c]));
  }
  const std::size_t nx = static_cast<std::size_t>(components.dims.x);
  const std::size_t ny = static_cast<std::size_t>(components.dims.y);
  // Runs are in raster order, so every list comes out ascending.
  for (std::size_t r = 0; r < components.runs.size(); ++r) {
    const std::size_t c = components.run_component[r] - 1;
    if (!select[c]) continue;
    const VoxelRun& run = components.runs[r];
    const std::size_t base =
        nx * (static_cast<std::size_t>(run.y) + ny * static_cast<std::size_t>(run.z));
    for (std::int32_t x = run.x_begin; x < run.x_end; ++x) {
      lists[c].push_back(base + static_cast<std::size_t>(x));
    }
  }
  return lists;
}

}  // namespace colonray
