#include "features/wall_masks.h"

#include <algorithm>
#include <atomic>
#include <iterator>
#include <cmath>
#include <numeric>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>

#include "src/core/check.h"
#include "src/core/errors.h"
#include "features/distance_transform.h"

namespace colonray {

std::size_t WallMasks::wall_voxels() const {
  return std::accumulate(layer_voxels.begin(), layer_voxels.end(), std::size_t{0});
}

glm::dvec3 wall_layer_thickness_mm(const VolumeGeometry& geometry) { return geometry.spacing; }

namespace {

// Neighbour steps of a connectivity (and, once a grid is known, their linear offsets).
struct Offsets {
  std::vector<glm::ivec3> steps;
  std::vector<std::ptrdiff_t> linear;
};

Offsets offsets_for(Connectivity connectivity) {
  Offsets o;
  for (int dz = -1; dz <= 1; ++dz) {
    for (int dy = -1; dy <= 1; ++dy) {
      for (int dx = -1; dx <= 1; ++dx) {
        const int manhattan = std::abs(dx) + std::abs(dy) + std::abs(dz);
        if (manhattan == 0) continue;
        if (connectivity == Connectivity::k6 && manhattan != 1) continue;
        o.steps.emplace_back(dx, dy, dz);
      }
    }
  }
  return o;
}

struct Grid {
  glm::ivec3 dims;
  std::size_t nx, nxy;
  explicit Grid(const glm::ivec3& d)
      : dims(d),
        nx(static_cast<std::size_t>(d.x)),
        nxy(static_cast<std::size_t>(d.x) * static_cast<std::size_t>(d.y)) {}
  // True if all 26 neighbours of c are inside the grid.
  bool interior(const glm::ivec3& c) const {
    return c.x > 0 && c.y > 0 && c.z > 0 && c.x < dims.x - 1 && c.y < dims.y - 1 &&
           c.z < dims.z - 1;
  }
  std::ptrdiff_t offset(const glm::ivec3& step) const {
    return static_cast<std::ptrdiff_t>(step.x) +
           static_cast<std::ptrdiff_t>(nx) * step.y + static_cast<std::ptrdiff_t>(nxy) * step.z;
  }
  glm::ivec3 coord(std::size_t i) const {
    const std::size_t z = i / nxy;
    const std::size_t rem = i - z * nxy;
    const std::size_t y = rem / nx;
    return {static_cast<int>(rem - y * nx), static_cast<int>(y), static_cast<int>(z)};
  }
  std::size_t index(const glm::ivec3& c) const {
    return static_cast<std::size_t>(c.x) + nx * static_cast<std::size_t>(c.y) +
           nxy * static_cast<std::size_t>(c.z);
  }
  bool inside(const glm::ivec3& c) const {
    return c.x >= 0 && c.y >= 0 && c.z >= 0 && c.x < dims.x && c.y < dims.y && c.z < dims.z;
  }
};

// Runs `work(begin, end, out)` over [0, n) in fixed chunks in parallel and concatenates
// the per-chunk outputs in chunk order.
template <typename Work>
std::vector<std::size_t> parallel_collect(std::size_t n, std::size_t grain, Work&& work) {
  const std::size_t chunks = (n + grain - 1) / grain;
  std::vector<std::vector<std::size_t>> parts(chunks);
  tbb::parallel_for(std::size_t{0}, chunks, [&](std::size_t c) {
    work(c * grain, std::min(n, (c + 1) * grain), parts[c]);
  });
  std::size_t total = 0;
  for (const auto& p : parts) total += p.size();
  std::vector<std::size_t> out;
  out.reserve(total);
  for (const auto& p : parts) out.insert(out.end(), p.begin(), p.end());
  return out;
}

}  // namespace

std::vector<std::uint8_t> threshold_lumen_mask(const Volume& volume, float threshold_hu,
                                               bool exclude_border_air,
                                               std::size_t* border_air_voxels) {
  if (!std::isfinite(threshold_hu)) {
    throw InvalidInput(concat("lumen mask: threshold ", threshold_hu, " HU is not finite"));
  }
  const std::span<const float> v = volume.samples();
  std::vector<std::uint8_t> air(v.size(), 0);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, v.size(), 1 << 16),
                    [&](const tbb::blocked_range<std::size_t>& r) {
                      for (std::size_t i = r.begin(); i != r.end(); ++i) {
                        air[i] = v[i] < threshold_hu ? 1 : 0;  // NaN compares false
                      }
                    });
  std::size_t removed = 0;
  if (exclude_border_air) {
    const Components comps = connected_components(volume.dims(), air, Connectivity::k6);
    const std::vector<std::uint8_t> border = components_touching_border(comps);
    const std::size_t nx = static_cast<std::size_t>(volume.dims().x);
    const std::size_t ny = static_cast<std::size_t>(volume.dims().y);
    for (std::size_t r = 0; r < comps.runs.size(); ++r) {
      if (!border[comps.run_component[r] - 1]) continue;
      const VoxelRun& run = comps.runs[r];
      const std::size_t base =
          nx * (static_cast<std::size_t>(run.y) + ny * static_cast<std::size_t>(run.z));
      std::fill(air.begin() + static_cast<std::ptrdiff_t>(base + static_cast<std::size_t>(run.x_begin)),
                air.begin() + static_cast<std::ptrdiff_t>(base + static_cast<std::size_t>(run.x_end)),
                std::uint8_t{0});
      removed += static_cast<std::size_t>(run.length());
    }
  }
  if (border_air_voxels) *border_air_voxels = removed;
  return air;
}

namespace {

int distance_layer_count(const WallMaskParams& params) {
  if (!std::isfinite(params.depth_mm) || !(params.depth_mm > 0.0)) {
    throw InvalidInput(concat("wall masks: depth of ", params.depth_mm, " mm; expected a positive, finite value"));
  }
  if (!std::isfinite(params.layer_mm) || !(params.layer_mm > 0.0)) {
    throw InvalidInput(
        concat("wall masks: layer thickness of ", params.layer_mm, " mm; expected a positive, finite value"));
  }
  const double n = std::ceil(params.depth_mm / params.layer_mm - 1e-9);
  if (n > 255.0) {
    throw InvalidInput(concat("wall masks: a depth of ", params.depth_mm, " mm in layers of ", params.layer_mm,
                              " mm makes ", n, " layers; at most 255"));
  }
  return std::max(1, static_cast<int>(n));
}

// The squared depths of a box of the grid (origin lo, dims bd; x fastest), mm².
struct BoxDistances {
  glm::ivec3 lo{0}, bd{0};
  std::vector<float> d2;
};

// Layers by Euclidean depth: the exact distance transform of "not lumen" over the lumen's
// bounding box grown by the depth (nothing farther can be in the wall), layer k the depths
// in ((k - 1) t, k t]. Returns the box's squared distances.
BoxDistances distance_layers(const WallMaskParams& params, int count, WallMasks& masks) {
  const VolumeGeometry& g = masks.geometry;
  const glm::ivec3 d = g.dims;
  const Grid grid(d);
  glm::ivec3 lo = d, hi(-1);
  for (int z = 0; z < d.z; ++z)
    for (int y = 0; y < d.y; ++y) {
      const std::uint8_t* row = masks.lumen.data() + grid.index({0, y, z});
      const std::uint8_t* first = std::find(row, row + d.x, std::uint8_t{1});
      if (first == row + d.x) continue;
      const std::uint8_t* last = std::find(std::make_reverse_iterator(row + d.x), std::make_reverse_iterator(row),
                                           std::uint8_t{1}).base() - 1;
      lo = glm::min(lo, glm::ivec3(static_cast<int>(first - row), y, z));
      hi = glm::max(hi, glm::ivec3(static_cast<int>(last - row), y, z));
    }
  CHECK(hi.x >= lo.x);
  for (int a = 0; a < 3; ++a) {
    const int grow = static_cast<int>(std::ceil(params.depth_mm / g.spacing[a]));
    lo[a] = std::max(0, lo[a] - grow);
    hi[a] = std::min(d[a] - 1, hi[a] + grow);
  }
  const glm::ivec3 bd = hi - lo + 1;
  const std::size_t bnx = static_cast<std::size_t>(bd.x), bnxy = bnx * static_cast<std::size_t>(bd.y);
  const std::size_t box_size = bnxy * static_cast<std::size_t>(bd.z);
  std::vector<std::uint8_t> tissue(box_size);
  tbb::parallel_for(0, bd.z, [&](int z) {
    for (int y = 0; y < bd.y; ++y) {
      const std::uint8_t* src = masks.lumen.data() + grid.index(glm::ivec3(lo.x, lo.y + y, lo.z + z));
      std::uint8_t* dst = tissue.data() + bnxy * static_cast<std::size_t>(z) + bnx * static_cast<std::size_t>(y);
      for (std::size_t x = 0; x < bnx; ++x) dst[x] = src[x] ? 0 : 1;
    }
  });
  BoxDistances box{lo, bd, squared_distance_to_background_mm2(tissue, bd, g.spacing)};
  const std::vector<float>& d2 = box.d2;
  tissue = std::vector<std::uint8_t>();
  // The squared distances are float: depths within 1e-5 of a band's edge count as on it.
  const double depth2 = params.depth_mm * params.depth_mm * (1.0 + 2e-5);
  const double inv_layer = 1.0 / params.layer_mm;
  using Counts = std::vector<std::size_t>;
  const Counts counts = tbb::parallel_reduce(
      tbb::blocked_range<int>(0, bd.z), Counts(static_cast<std::size_t>(count), 0),
      [&](const tbb::blocked_range<int>& r, Counts c) {
        for (int z = r.begin(); z != r.end(); ++z)
          for (int y = 0; y < bd.y; ++y) {
            const float* src = d2.data() + bnxy * static_cast<std::size_t>(z) + bnx * static_cast<std::size_t>(y);
            std::uint8_t* dst = masks.layer.data() + grid.index(glm::ivec3(lo.x, lo.y + y, lo.z + z));
            for (std::size_t x = 0; x < bnx; ++x) {
              const double q = src[x];
              if (!(q > 0.0) || q > depth2) continue;
              const int k = std::clamp(static_cast<int>(std::ceil(std::sqrt(q) * inv_layer - 1e-5)), 1, count);
              dst[x] = static_cast<std::uint8_t>(k);
              ++c[static_cast<std::size_t>(k - 1)];
            }
          }
        return c;
      },
      [](Counts a, const Counts& b) {
        for (std::size_t k = 0; k < a.size(); ++k) a[k] += b[k];
        return a;
      });
  masks.layer_voxels = counts;
  masks.layer_count = count;
  masks.layer_mm = params.layer_mm;
  return box;
}

// The filter's groups for distance layers: the wall voxel's depth below the iso-surface
// itself, in bands of layer_mm. The distance to the nearest lumen voxel's centre overstates
// that depth by up to a cell diagonal, by how the grid happens to sit on the surface, and
// the first voxels under the surface span the whole air-to-tissue edge (hundreds of HU per
// 0.1 mm): grouped by that distance, or by voxel steps, a film voxel is averaged with edge
// voxels of another true depth, and what it is averaged with changes with the spacing. So
// each voxel walks from its centre towards the lumen (down the distance's gradient) to where
// the trilinear interpolant drops below the threshold; that length is its depth. The walk
// starts a cell diagonal short of the voxel-centre distance (every cell nearer is all
// tissue) and ends a diagonal past it; a voxel on a ridge of the distance (no gradient) or
// whose walk finds no crossing keeps the voxel-centre distance.
void iso_depth_groups(const Volume& volume, float threshold_hu, double layer_mm, const BoxDistances& box,
                      WallMasks& masks) {
  const VolumeGeometry& g = masks.geometry;
  const glm::dvec3 sp = g.spacing;
  const double step = 0.5 * g.min_spacing(), diag = glm::length(sp);
  const glm::ivec3 lo = box.lo, bd = box.bd;
  const std::size_t bnx = static_cast<std::size_t>(bd.x), bnxy = bnx * static_cast<std::size_t>(bd.y);
  const Grid grid(g.dims);
  masks.shell.assign(volume.size(), 0);
  tbb::parallel_for(0, bd.z, [&](int z) {
    auto depth_at = [&](int x, int y, int zz) {
      x = std::clamp(x, 0, bd.x - 1);
      y = std::clamp(y, 0, bd.y - 1);
      zz = std::clamp(zz, 0, bd.z - 1);
      return std::sqrt(static_cast<double>(box.d2[bnxy * static_cast<std::size_t>(zz) + bnx * static_cast<std::size_t>(y) +
                                                  static_cast<std::size_t>(x)]));
    };
    for (int y = 0; y < bd.y; ++y)
      for (int x = 0; x < bd.x; ++x) {
        const glm::ivec3 v = lo + glm::ivec3(x, y, z);
        const std::size_t i = grid.index(v);
        if (masks.layer[i] == 0) continue;
        const double dc = depth_at(x, y, z);
        double depth = dc;
        const glm::dvec3 grad((depth_at(x + 1, y, z) - depth_at(x - 1, y, z)) / (2.0 * sp.x),
                              (depth_at(x, y + 1, z) - depth_at(x, y - 1, z)) / (2.0 * sp.y),
                              (depth_at(x, y, z + 1) - depth_at(x, y, z - 1)) / (2.0 * sp.z));
        const double len = glm::length(grad);
        if (len > 1e-9) {
          const glm::dvec3 p0(v);
          const glm::dvec3 du = -grad / (len * sp);  // index units per mm towards the lumen
          auto above = [&](double t) { return volume.sample_trilinear(p0 + t * du) >= threshold_hu; };
          double t_lo = std::max(0.0, dc - diag);
          if (!above(t_lo)) t_lo = 0.0;
          double t_hi = -1.0;
          for (double t = t_lo + step; t <= dc + diag; t += step) {
            if (!above(t)) {
              t_hi = t;
              break;
            }
            t_lo = t;
          }
          if (t_hi > 0.0) {
            while (t_hi - t_lo > 1e-3) {
              const double mid = 0.5 * (t_lo + t_hi);
              (above(mid) ? t_lo : t_hi) = mid;
            }
            depth = 0.5 * (t_lo + t_hi);
          }
        }
        masks.shell[i] = static_cast<std::uint8_t>(std::clamp(static_cast<int>(std::ceil(depth / layer_mm)), 1, 255));
      }
  });
}

}  // namespace

namespace {

// Alternating 26/6 dilations of the lumen: layer[i] = the step that first reached voxel i
// (1..max_steps), over voxels that are not lumen and, when `allowed` is given, have
// allowed[i] != 0. Returns the voxels added per step; `log` (may be null) receives the
// connectivity of each. With stop_when_empty the steps end when one adds nothing.
std::vector<std::size_t> dilation_steps(const glm::ivec3& dims, const std::uint8_t* lumen, const std::uint8_t* allowed,
                                        std::uint8_t* layer, Connectivity first, int max_steps, bool stop_when_empty,
                                        std::vector<Connectivity>* log) {
  const Grid grid(dims);
  auto offsets_in_grid = [&](Connectivity c) {
    Offsets o = offsets_for(c);
    for (const glm::ivec3& step : o.steps) o.linear.push_back(grid.offset(step));
    return o;
  };
  const Offsets all = offsets_in_grid(Connectivity::k26);

  // Frontier: voxels of the grown set S (lumen and the layers so far) with a 26-neighbour
  // outside S. Every voxel a dilation can add is a neighbour of the frontier, so each layer
  // costs O(frontier), not O(grid). The frontier's order is irrelevant to the result.
  // Voxels a step may not claim count as in S, so they never keep a voxel on the frontier.
  auto in_set = [&](std::size_t i) {
    return lumen[i] != 0 || layer[i] != 0 || (allowed != nullptr && allowed[i] == 0);
  };
  // Neighbour loops take the linear offsets away from the grid's border (almost every
  // voxel) and check coordinates only on it.
  auto on_frontier = [&](std::size_t i) {
    const glm::ivec3 c = grid.coord(i);
    if (grid.interior(c)) {
      for (const std::ptrdiff_t o : all.linear) {
        if (!in_set(static_cast<std::size_t>(static_cast<std::ptrdiff_t>(i) + o))) return true;
      }
      return false;
    }
    for (const glm::ivec3& s : all.steps) {
      const glm::ivec3 q = c + s;
      if (grid.inside(q) && !in_set(grid.index(q))) return true;
    }
    return false;
  };
  const std::size_t rows = static_cast<std::size_t>(grid.dims.y) * static_cast<std::size_t>(grid.dims.z);
  std::vector<std::size_t> frontier =
      parallel_collect(rows, 16, [&](std::size_t b, std::size_t e, std::vector<std::size_t>& out) {
        for (std::size_t row = b; row < e; ++row) {
          const std::size_t base = row * grid.nx;
          // Skip rows without lumen quickly: most of the grid is not near the colon.
          if (std::find(lumen + base, lumen + base + grid.nx, std::uint8_t{1}) == lumen + base + grid.nx) {
            continue;
          }
          for (std::size_t x = 0; x < grid.nx; ++x) {
            if (lumen[base + x] && on_frontier(base + x)) out.push_back(base + x);
          }
        }
      });

  Connectivity connectivity = first;
  std::vector<std::size_t> counts;
  for (int L = 1; L <= max_steps; ++L) {
    const Offsets steps = offsets_in_grid(connectivity);
    const auto label = static_cast<std::uint8_t>(L);
    // Pass 1: claim every unlabelled neighbour of the frontier for layer L. Several
    // frontier voxels may reach the same voxel; the compare-exchange lets exactly one of
    // them list it, and all of them would write the same label, so the mask does not
    // depend on the schedule.
    std::vector<std::size_t> added = parallel_collect(
        frontier.size(), 4096, [&](std::size_t b, std::size_t e, std::vector<std::size_t>& out) {
          auto claim = [&](std::size_t qi) {
            if (lumen[qi] || (allowed != nullptr && allowed[qi] == 0)) return;
            std::atomic_ref<std::uint8_t> slot(layer[qi]);
            std::uint8_t expected = 0;
            if (slot.load(std::memory_order_relaxed) != 0) return;
            if (slot.compare_exchange_strong(expected, label, std::memory_order_relaxed)) {
              out.push_back(qi);
            }
          };
          for (std::size_t f = b; f < e; ++f) {
            const std::size_t i = frontier[f];
            const glm::ivec3 c = grid.coord(i);
            if (grid.interior(c)) {
              for (const std::ptrdiff_t o : steps.linear) {
                claim(static_cast<std::size_t>(static_cast<std::ptrdiff_t>(i) + o));
              }
              continue;
            }
            for (const glm::ivec3& s : steps.steps) {
              const glm::ivec3 q = c + s;
              if (grid.inside(q)) claim(grid.index(q));
            }
          }
        });
    if (added.empty() && stop_when_empty) break;
    counts.push_back(added.size());
    if (log) log->push_back(connectivity);
    if (L == max_steps) break;
    // Pass 2: the new frontier, from the old one and the new layer.
    frontier.insert(frontier.end(), added.begin(), added.end());
    frontier = parallel_collect(
        frontier.size(), 4096, [&](std::size_t b, std::size_t e, std::vector<std::size_t>& out) {
          for (std::size_t f = b; f < e; ++f) {
            if (on_frontier(frontier[f])) out.push_back(frontier[f]);
          }
        });
    connectivity = connectivity == Connectivity::k26 ? Connectivity::k6 : Connectivity::k26;
  }
  return counts;
}

}  // namespace

int wall_layers_for_depth(const WallMaskParams& params, const VolumeGeometry& geometry, double depth_mm) {
  if (!std::isfinite(depth_mm) || !(depth_mm > 0.0)) {
    throw InvalidInput(concat("wall masks: depth of ", depth_mm, " mm; expected a positive, finite value"));
  }
  const double step = params.metric == WallMetric::kDistance ? params.layer_mm
                                                              : std::min(geometry.spacing.x, geometry.spacing.y);
  if (!std::isfinite(step) || !(step > 0.0)) {
    throw InvalidInput(concat("wall masks: layer thickness of ", step, " mm; expected a positive, finite value"));
  }
  return static_cast<int>(std::clamp(std::round(depth_mm / step), 1.0, 255.0));
}

WallMaskParams deep_enough(WallMaskParams params, const VolumeGeometry& geometry, double depth_mm) {
  const int layers = wall_layers_for_depth(params, geometry, depth_mm);
  if (params.metric == WallMetric::kDistance) {
    params.depth_mm = std::max(params.depth_mm, layers * params.layer_mm);
  } else {
    params.layers = std::max(params.layers, layers);
  }
  return params;
}

WallMasks layered_wall_masks(const Volume& volume, const WallMaskParams& params) {
  int distance_layers_count = 0;
  if (params.metric == WallMetric::kDistance) {
    distance_layers_count = distance_layer_count(params);
  } else if (params.layers < 1 || params.layers > 255) {
    throw InvalidInput(concat("wall masks: ", params.layers, " layers; expected 1 to 255"));
  }
  WallMasks masks;
  masks.metric = params.metric;
  masks.geometry = volume.geometry();
  masks.lumen = threshold_lumen_mask(volume, params.lumen_threshold_hu, params.exclude_border_air,
                                     &masks.border_air_voxels);
  masks.lumen_voxels = static_cast<std::size_t>(
      std::count(masks.lumen.begin(), masks.lumen.end(), std::uint8_t{1}));
  if (masks.lumen_voxels == 0) {
    throw InvalidInput(concat(
        "wall masks: no lumen: no sample below ", params.lumen_threshold_hu, " HU",
        params.exclude_border_air
            ? concat(" outside the air that touches the volume border (", masks.border_air_voxels,
                     " voxels removed; set exclude_border_air = false for a volume cropped "
                     "through the colon)")
            : std::string()));
  }
  const std::size_t n = volume.size();
  masks.layer.assign(n, 0);
  if (params.metric == WallMetric::kDistance) {
    const BoxDistances box = distance_layers(params, distance_layers_count, masks);
    iso_depth_groups(volume, params.lumen_threshold_hu, params.layer_mm, box, masks);
    return masks;
  }
  masks.layer_voxels = dilation_steps(volume.dims(), masks.lumen.data(), nullptr, masks.layer.data(),
                                      params.first_connectivity, params.layers, false, &masks.layer_connectivity);
  masks.layer_count = params.layers;
  CHECK(static_cast<int>(masks.layer_voxels.size()) == masks.layer_count);
  return masks;
}

}  // namespace colonray
