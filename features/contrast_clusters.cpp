#include "features/contrast_clusters.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <tuple>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>

#include "src/core/check.h"
#include "src/core/errors.h"

namespace colonray {

namespace {

glm::dvec3 voxel_world(const VolumeGeometry& g, std::size_t i) {
  const std::size_t nx = static_cast<std::size_t>(g.dims.x);
  const std::size_t nxy = nx * static_cast<std::size_t>(g.dims.y);
  const std::size_t z = i / nxy;
  const std::size_t rem = i - z * nxy;
  const std::size_t y = rem / nx;
  return g.world_from_voxel(glm::dvec3(static_cast<double>(rem - y * nx), static_cast<double>(y),
                                       static_cast<double>(z)));
}

bool same_grid(const VolumeGeometry& a, const VolumeGeometry& b) {
  return a.dims == b.dims && a.spacing == b.spacing && a.origin == b.origin &&
         a.direction == b.direction;
}

// A sorted spatial hash of the cluster voxels: a uniform grid of cells `cell_mm` wide,
// entries ordered by (cell key, cluster id, voxel). Hand-written because the only
// nearest-neighbour structure in the project's libraries is CGAL's, which is confined to
// one translation unit (shared/LIBS.md); a fixed-radius query needs no more than this.
class VoxelHash {
 public:
  struct Entry {
    std::uint64_t key;
    glm::dvec3 position;
    int cluster;
    float peak_hu;
  };

  VoxelHash(const ContrastClusters& clusters, double cell_mm) : inv_cell_(1.0 / cell_mm) {
    for (const ContrastCluster& c : clusters.clusters) {
      for (const std::size_t v : c.voxels) {
        const glm::dvec3 p = voxel_world(clusters.geometry, v);
        entries_.push_back({key_of(cell_of(p)), p, c.id, c.peak_hu});
      }
    }
    // Stable: within a key, entries stay in cluster id order, then voxel order.
    std::stable_sort(entries_.begin(), entries_.end(),
                     [](const Entry& a, const Entry& b) { return a.key < b.key; });
  }

  glm::ivec3 cell_of(const glm::dvec3& p) const {
    return glm::ivec3(glm::floor(p * inv_cell_));
  }
  static std::uint64_t key_of(const glm::ivec3& c) {
    constexpr std::int64_t kBias = std::int64_t{1} << 20;
    auto part = [&](int v) {
      return static_cast<std::uint64_t>(std::clamp<std::int64_t>(v + kBias, 0, 2 * kBias - 1));
    };
    return part(c.x) | (part(c.y) << 21) | (part(c.z) << 42);
  }
  // The entries of one cell.
  std::pair<const Entry*, const Entry*> cell(const glm::ivec3& c) const {
    const std::uint64_t key = key_of(c);
    const auto lo = std::lower_bound(entries_.begin(), entries_.end(), key,
                                     [](const Entry& e, std::uint64_t k) { return e.key < k; });
    auto hi = lo;
    while (hi != entries_.end() && hi->key == key) ++hi;
    return {entries_.data() + (lo - entries_.begin()), entries_.data() + (hi - entries_.begin())};
  }
  bool empty() const { return entries_.empty(); }

 private:
  double inv_cell_;
  std::vector<Entry> entries_;
};

}  // namespace

ContrastClusters find_contrast_clusters(const Volume& volume, const WallMasks& masks,
                                        const ContrastClusterParams& params) {
  if (masks.geometry.dims != volume.dims() || masks.layer.size() != volume.size()) {
    throw InvalidInput(concat("contrast clusters: wall masks of ", masks.geometry.dims.x, " x ",
                              masks.geometry.dims.y, " x ", masks.geometry.dims.z,
                              " voxels given for a volume of ", volume.dims().x, " x ",
                              volume.dims().y, " x ", volume.dims().z));
  }
  if (!std::isfinite(params.threshold_hu)) {
    throw InvalidInput(
        concat("contrast clusters: threshold ", params.threshold_hu, " HU is not finite"));
  }
  if (params.wall_layers < 1 || params.wall_layers > 255) {
    throw InvalidInput(concat("contrast clusters: wall_layers ", params.wall_layers,
                              "; expected 1 to 255"));
  }
  if (params.wall_layers > masks.layer_count) {
    throw InvalidInput(concat("contrast clusters: the wall mask of ", params.wall_layers,
                              " dilations is needed but the masks have ", masks.layer_count,
                              " layers"));
  }
  if (params.min_voxels > params.max_voxels) {
    throw InvalidInput(concat("contrast clusters: min_voxels ", params.min_voxels,
                              " exceeds max_voxels ", params.max_voxels));
  }
  ContrastClusters out;
  out.geometry = volume.geometry();
  out.params = params;

  // The high values inside the wall mask (the binary AND of §6.5.1).
  const std::span<const float> v = volume.samples();
  std::vector<std::uint8_t> mask(v.size(), 0);
  const auto layers = static_cast<std::uint8_t>(params.wall_layers);
  out.candidate_voxels = tbb::parallel_reduce(
      tbb::blocked_range<std::size_t>(0, v.size(), 1 << 16), std::size_t{0},
      [&](const tbb::blocked_range<std::size_t>& r, std::size_t n) {
        for (std::size_t i = r.begin(); i != r.end(); ++i) {
          const std::uint8_t l = masks.layer[i];
          if (l != 0 && l <= layers && v[i] > params.threshold_hu) {
            mask[i] = 1;
            ++n;
          }
        }
        return n;
      },
      [](std::size_t a, std::size_t b) { return a + b; });

  // Labelling, then the size window (steps 1-3 of §6.5.1).
  const Components comps = connected_components(volume.dims(), mask, params.connectivity);
  out.components = comps.count();
  // Peaks of the components that only their peak can keep (below the voxel floor).
  const bool bright = params.bright_sigmas > 0.0 && params.bright_min_voxels < params.min_voxels;
  std::vector<float> bright_peak(comps.count(), -std::numeric_limits<float>::infinity());
  double bright_hu = std::numeric_limits<double>::infinity();
  if (bright) {
    out.noise_sigma_hu = wall_noise_sigma_hu(volume, masks, params.wall_layers);
    bright_hu = params.threshold_hu + params.bright_sigmas * out.noise_sigma_hu;
    const std::size_t nx = static_cast<std::size_t>(volume.dims().x);
    const std::size_t ny = static_cast<std::size_t>(volume.dims().y);
    for (std::size_t r = 0; r < comps.runs.size(); ++r) {
      const std::size_t c = comps.run_component[r] - 1;
      const std::uint64_t size = comps.component_voxels[c];
      if (size >= params.min_voxels || size < params.bright_min_voxels) continue;
      const VoxelRun& run = comps.runs[r];
      const std::size_t base = nx * (static_cast<std::size_t>(run.y) + ny * static_cast<std::size_t>(run.z));
      for (int x = run.x_begin; x < run.x_end; ++x) {
        bright_peak[c] = std::max(bright_peak[c], v[base + static_cast<std::size_t>(x)]);
      }
    }
  }
  std::vector<std::uint8_t> keep(comps.count(), 0);
  for (std::size_t c = 0; c < comps.count(); ++c) {
    const std::uint64_t size = comps.component_voxels[c];
    if (size < params.min_voxels &&
        !(size >= params.bright_min_voxels && bright_peak[c] > bright_hu)) {
      ++out.removed_small;
    } else if ((size > params.max_voxels && !params.keep_large) || size > params.ceiling_voxels) {
      ++out.removed_large;
    } else {
      keep[c] = 1;
      if (size < params.min_voxels) ++out.kept_bright;
    }
  }
  std::vector<std::vector<std::size_t>> lists = component_voxel_lists(comps, keep);
  const VolumeGeometry& g = volume.geometry();
  const double voxel_mm3 = g.spacing.x * g.spacing.y * g.spacing.z * std::abs(glm::determinant(g.direction));
  for (std::size_t c = 0; c < comps.count(); ++c) {
    if (!keep[c]) continue;
    ContrastCluster cluster;
    cluster.id = static_cast<int>(out.clusters.size()) + 1;
    cluster.voxels = std::move(lists[c]);
    cluster.volume_mm3 = static_cast<double>(cluster.voxels.size()) * voxel_mm3;
    cluster.large = cluster.voxels.size() > params.max_voxels;
    glm::dvec3 sum(0.0);
    cluster.peak_hu = -std::numeric_limits<float>::infinity();
    for (const std::size_t i : cluster.voxels) {
      const glm::dvec3 p = voxel_world(g, i);
      sum += p;
      if (v[i] > cluster.peak_hu) {
        cluster.peak_hu = v[i];
        cluster.peak_position = p;
      }
    }
    CHECK(!cluster.voxels.empty());
    cluster.centroid = sum / static_cast<double>(cluster.voxels.size());
    out.clusters.push_back(std::move(cluster));
  }
  return out;
}

double wall_noise_sigma_hu(const Volume& volume, const WallMasks& masks, int wall_layers) {
  if (masks.layer.size() != volume.size()) {
    throw InvalidInput("wall noise: the wall masks belong to a volume of another size");
  }
  const auto hi = static_cast<std::uint8_t>(std::clamp(wall_layers, 1, 255));
  const auto lo = static_cast<std::uint8_t>((hi + 1) / 2);
  const glm::ivec3 d = volume.dims();
  const std::size_t nx = static_cast<std::size_t>(d.x);
  const std::size_t rows = static_cast<std::size_t>(d.y) * static_cast<std::size_t>(d.z);
  const float* v = volume.samples().data();
  const std::uint8_t* layer = masks.layer.data();
  auto in = [&](std::size_t i) { return layer[i] >= lo && layer[i] <= hi; };
  // Per row chunk, its differences; concatenated in chunk order (the median does not
  // depend on the order anyway).
  const std::size_t grain = 256;
  std::vector<std::vector<float>> parts((rows + grain - 1) / grain);
  tbb::parallel_for(std::size_t{0}, parts.size(), [&](std::size_t c) {
    for (std::size_t row = c * grain; row < std::min(rows, (c + 1) * grain); ++row) {
      const std::size_t base = row * nx;
      for (std::size_t x = 0; x + 1 < nx; ++x) {
        const std::size_t i = base + x;
        if (in(i) && in(i + 1)) {
          const float diff = std::abs(v[i + 1] - v[i]);
          if (std::isfinite(diff)) parts[c].push_back(diff);
        }
      }
    }
  });
  std::vector<float> all;
  for (const auto& p : parts) all.insert(all.end(), p.begin(), p.end());
  if (all.empty()) return 0.0;
  const auto mid = all.begin() + static_cast<std::ptrdiff_t>(all.size() / 2);
  std::nth_element(all.begin(), mid, all.end());
  return 1.4826 * static_cast<double>(*mid) / std::sqrt(2.0);
}

ContrastClusterParams resolve_cluster_params(const PhysicalClusterParams& physical,
                                             const VolumeGeometry& geometry, const WallMaskParams& masks) {
  auto positive = [](double v, const char* name) {
    if (!std::isfinite(v) || !(v > 0.0)) {
      throw InvalidInput(concat("contrast clusters: ", name, " is ", v, "; expected a positive, finite value"));
    }
  };
  positive(physical.wall_depth_mm, "wall_depth_mm");
  positive(physical.max_volume_mm3, "max_volume_mm3");
  positive(physical.ceiling_mm3, "ceiling_mm3");
  if (!std::isfinite(physical.min_volume_mm3) || physical.min_volume_mm3 < 0.0) {
    throw InvalidInput(concat("contrast clusters: min_volume_mm3 is ", physical.min_volume_mm3,
                              "; expected a finite value >= 0"));
  }
  if (physical.min_volume_mm3 > physical.max_volume_mm3 || physical.max_volume_mm3 > physical.ceiling_mm3) {
    throw InvalidInput(concat("contrast clusters: expected min_volume_mm3 (", physical.min_volume_mm3,
                              ") <= max_volume_mm3 (", physical.max_volume_mm3, ") <= ceiling_mm3 (",
                              physical.ceiling_mm3, ")"));
  }
  const double voxel_mm3 =
      geometry.spacing.x * geometry.spacing.y * geometry.spacing.z * std::abs(glm::determinant(geometry.direction));
  auto count = [&](double mm3) {
    return static_cast<std::size_t>(std::max(1.0, std::round(std::min(mm3 / voxel_mm3, 1e15))));
  };
  ContrastClusterParams p;
  p.threshold_hu = physical.threshold_hu;
  p.wall_layers = wall_layers_for_depth(masks, geometry, physical.wall_depth_mm);
  p.min_voxels = std::max(physical.min_volume_mm3 > 0.0 ? count(physical.min_volume_mm3) : std::size_t{0},
                          physical.min_voxels_floor);
  p.max_voxels = std::max(p.min_voxels, count(physical.max_volume_mm3));
  p.keep_large = physical.keep_large;
  p.ceiling_voxels = physical.keep_large ? std::max(p.max_voxels, count(physical.ceiling_mm3))
                                         : std::numeric_limits<std::size_t>::max();
  p.connectivity = physical.connectivity;
  if (!std::isfinite(physical.floor_bright_sigmas) || physical.floor_bright_sigmas < 0.0) {
    throw InvalidInput(concat("contrast clusters: floor_bright_sigmas is ", physical.floor_bright_sigmas,
                              "; expected a finite value >= 0"));
  }
  p.bright_sigmas = physical.floor_bright_sigmas;
  p.bright_min_voxels = physical.min_volume_mm3 > 0.0 ? count(physical.min_volume_mm3) : std::size_t{1};
  return p;
}

Volume dilate_clusters(const Volume& volume, const ContrastClusters& clusters,
                       const GaussianSplatParams& splat, DilationReport* report) {
  if (!same_grid(volume.geometry(), clusters.geometry)) {
    throw InvalidInput("contrast dilation: the clusters were found in a volume of another geometry");
  }
  std::vector<std::size_t> seeds;
  for (const ContrastCluster& c : clusters.clusters) seeds.insert(seeds.end(), c.voxels.begin(), c.voxels.end());
  std::sort(seeds.begin(), seeds.end());
  CHECK(std::adjacent_find(seeds.begin(), seeds.end()) == seeds.end(), "clusters overlap");
  Volume out = volume;
  const double max_raise = add_gaussians(out, seeds, splat);
  if (report) {
    report->wall_voxels = clusters.candidate_voxels;
    report->seed_voxels = seeds.size();
    report->max_raise_hu = max_raise;
  }
  return out;
}

Volume dilate_clusters_by_contrast(const Volume& volume, const ContrastClusters& clusters,
                                   const ContrastSplatParams& splat, DilationReport* report) {
  if (!same_grid(volume.geometry(), clusters.geometry)) {
    throw InvalidInput("contrast dilation: the clusters were found in a volume of another geometry");
  }
  std::vector<std::pair<std::size_t, float>> seeds;
  const std::span<const float> v = volume.samples();
  for (const ContrastCluster& c : clusters.clusters)
    for (const std::size_t i : c.voxels) seeds.emplace_back(i, v[i] - clusters.params.threshold_hu);
  std::sort(seeds.begin(), seeds.end());
  std::vector<std::size_t> index(seeds.size());
  std::vector<float> excess(seeds.size());
  for (std::size_t n = 0; n < seeds.size(); ++n) std::tie(index[n], excess[n]) = seeds[n];
  Volume out = volume;
  const double max_raise = add_contrast_gaussians(out, index, excess, splat);
  if (report) {
    report->wall_voxels = clusters.candidate_voxels;
    report->seed_voxels = seeds.size();
    report->max_raise_hu = max_raise;
  }
  return out;
}

struct ContrastLookup::Impl {
  Impl(const ContrastClusters& clusters, double radius) : hash(clusters, radius), r2(radius * radius) {}
  VoxelHash hash;
  double r2;
};

ContrastLookup::ContrastLookup(const ContrastClusters& clusters, double radius_mm) {
  if (!std::isfinite(radius_mm) || radius_mm <= 0.0) {
    throw InvalidInput(
        concat("contrast colouring: radius ", radius_mm, " mm; expected a positive, finite value"));
  }
  impl_ = std::make_unique<const Impl>(clusters, radius_mm);
}

ContrastLookup::~ContrastLookup() = default;
ContrastLookup::ContrastLookup(ContrastLookup&&) noexcept = default;

ContrastLookup::Label ContrastLookup::at(const glm::dvec3& p) const {
  const VoxelHash& hash = impl_->hash;
  Label best;
  if (hash.empty()) return best;
  double best_d2 = std::numeric_limits<double>::infinity();
  const glm::ivec3 c = hash.cell_of(p);
  for (int dz = -1; dz <= 1; ++dz)
    for (int dy = -1; dy <= 1; ++dy)
      for (int dx = -1; dx <= 1; ++dx) {
        const auto [b, e] = hash.cell(c + glm::ivec3(dx, dy, dz));
        for (const auto* it = b; it != e; ++it) {
          const glm::dvec3 dv = it->position - p;
          const double d2 = glm::dot(dv, dv);
          if (d2 > impl_->r2) continue;
          if (best.id == 0 || d2 < best_d2 || (d2 == best_d2 && it->cluster < best.id)) {
            best_d2 = d2;
            best.id = it->cluster;
            best.peak_hu = it->peak_hu;
          }
        }
      }
  return best;
}

std::size_t assign_contrast_properties(SurfaceMesh& mesh, const ContrastClusters& clusters,
                                       double radius_mm) {
  const ContrastLookup lookup(clusters, radius_mm);
  const auto id_handle = ensure_vertex_property<int>(mesh, vertex_property::kContrast);
  const auto peak_handle = ensure_vertex_property<float>(mesh, vertex_property::kContrastPeak);
  const std::size_t nv = mesh.n_vertices();
  return tbb::parallel_reduce(
      tbb::blocked_range<std::size_t>(0, nv, 2048), std::size_t{0},
      [&](const tbb::blocked_range<std::size_t>& range, std::size_t labelled) {
        for (std::size_t vi = range.begin(); vi != range.end(); ++vi) {
          const SurfaceMesh::VertexHandle vh(static_cast<int>(vi));
          const SurfaceMesh::Point& pp = mesh.point(vh);
          const ContrastLookup::Label label = lookup.at(glm::dvec3(pp[0], pp[1], pp[2]));
          mesh.property(id_handle, vh) = label.id;
          mesh.property(peak_handle, vh) = label.id != 0 ? label.peak_hu : 0.0f;
          if (label.id != 0) ++labelled;
        }
        return labelled;
      },
      [](std::size_t a, std::size_t b) { return a + b; });
}

}  // namespace colonray
