#include "features/contrast_clusters.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <queue>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "features/connected_components.h"
#include "meshing/marching_cubes.h"
#include "src/core/errors.h"
#include "src/core/parallel.h"
#include "src/core/random.h"

namespace colonray {
namespace {

constexpr float kAir = -1000.0f;
constexpr float kTissue = 40.0f;

std::string str(const glm::dvec3& v) { return concat("(", v.x, ", ", v.y, ", ", v.z, ")"); }

// ---- connected components -------------------------------------------------------------

// Reference labelling: breadth-first search from every unlabelled voxel in raster order,
// so ids come out in the order of each component's first voxel, like the run labelling.
std::vector<std::uint32_t> bfs_labels(const glm::ivec3& d, const std::vector<std::uint8_t>& mask,
                                      Connectivity c) {
  std::vector<std::uint32_t> label(mask.size(), 0);
  std::uint32_t next = 0;
  auto index = [&](int x, int y, int z) {
    return static_cast<std::size_t>(x + d.x * (y + d.y * z));
  };
  for (int z = 0; z < d.z; ++z)
    for (int y = 0; y < d.y; ++y)
      for (int x = 0; x < d.x; ++x) {
        if (!mask[index(x, y, z)] || label[index(x, y, z)]) continue;
        ++next;
        std::queue<glm::ivec3> q;
        q.push({x, y, z});
        label[index(x, y, z)] = next;
        while (!q.empty()) {
          const glm::ivec3 p = q.front();
          q.pop();
          for (int dz = -1; dz <= 1; ++dz)
            for (int dy = -1; dy <= 1; ++dy)
              for (int dx = -1; dx <= 1; ++dx) {
                const int m = std::abs(dx) + std::abs(dy) + std::abs(dz);
                if (m == 0 || (c == Connectivity::k6 && m > 1)) continue;
                const glm::ivec3 n = p + glm::ivec3(dx, dy, dz);
                if (n.x < 0 || n.y < 0 || n.z < 0 || n.x >= d.x || n.y >= d.y || n.z >= d.z) continue;
                const std::size_t ni = index(n.x, n.y, n.z);
                if (!mask[ni] || label[ni]) continue;
                label[ni] = next;
                q.push(n);
              }
        }
      }
  return label;
}

std::vector<std::uint32_t> run_labels(const Components& comps) {
  const glm::ivec3 d = comps.dims;
  std::vector<std::uint32_t> label(static_cast<std::size_t>(d.x) * d.y * d.z, 0);
  for (std::size_t r = 0; r < comps.runs.size(); ++r) {
    const VoxelRun& run = comps.runs[r];
    for (int x = run.x_begin; x < run.x_end; ++x)
      label[static_cast<std::size_t>(x + d.x * (run.y + d.y * run.z))] = comps.run_component[r];
  }
  return label;
}

TEST(ConnectedComponents, MatchesBreadthFirstSearchOnRandomMasks) {
  const glm::ivec3 d(23, 17, 13);
  for (const double density : {0.2, 0.35, 0.5}) {
    std::vector<std::uint8_t> mask(static_cast<std::size_t>(d.x) * d.y * d.z);
    for (std::size_t i = 0; i < mask.size(); ++i) mask[i] = Rng(42, 1, i).uniform() < density;
    for (const Connectivity c : {Connectivity::k6, Connectivity::k26}) {
      const Components comps = connected_components(d, mask, c);
      const std::vector<std::uint32_t> expected = bfs_labels(d, mask, c);
      ASSERT_EQ(run_labels(comps), expected)
          << "density " << density << ", connectivity " << connectivity_name(c);
      const std::uint32_t count = *std::max_element(expected.begin(), expected.end());
      ASSERT_EQ(comps.count(), count);
      std::vector<std::uint64_t> sizes(count, 0);
      for (const std::uint32_t l : expected)
        if (l) ++sizes[l - 1];
      EXPECT_EQ(comps.component_voxels, sizes);
    }
  }
}

TEST(ConnectedComponents, DiagonalNeighboursJoinOnlyWith26) {
  const glm::ivec3 d(4, 4, 4);
  std::vector<std::uint8_t> mask(64, 0);
  mask[1 + 4 * (1 + 4 * 1)] = 1;  // (1, 1, 1)
  mask[2 + 4 * (2 + 4 * 2)] = 1;  // (2, 2, 2): corner neighbour
  EXPECT_EQ(connected_components(d, mask, Connectivity::k26).count(), 1u);
  EXPECT_EQ(connected_components(d, mask, Connectivity::k6).count(), 2u);
  const Components c6 = connected_components(d, mask, Connectivity::k6);
  const std::vector<std::uint8_t> border = components_touching_border(c6);
  EXPECT_EQ(border, (std::vector<std::uint8_t>{0, 0}));
  mask[3 + 4 * (0 + 4 * 2)] = 1;  // on the border
  const Components c = connected_components(d, mask, Connectivity::k6);
  ASSERT_EQ(c.count(), 3u);
  EXPECT_EQ(components_touching_border(c), (std::vector<std::uint8_t>{0, 1, 0}));
  const std::vector<std::uint8_t> select{1, 1, 0};
  const auto lists = component_voxel_lists(c, select);
  EXPECT_EQ(lists[0], (std::vector<std::size_t>{1 + 4 * (1 + 4 * 1)}));
  EXPECT_EQ(lists[1], (std::vector<std::size_t>{3 + 4 * (0 + 4 * 2)}));
  EXPECT_TRUE(lists[2].empty());
  EXPECT_THROW(connected_components(d, std::vector<std::uint8_t>(63, 0), Connectivity::k6),
               InvalidInput);
  EXPECT_THROW(component_voxel_lists(c, std::vector<std::uint8_t>(2, 1)), InvalidInput);
}

// ---- contrast clusters ------------------------------------------------------------------

// A closed air tube along x (radius 7 mm) inside tissue; no border air.
struct Colon {
  Volume volume;
  WallMasks masks;
};

Colon tube() {
  VolumeGeometry g;
  g.dims = {64, 44, 40};
  g.spacing = {0.7, 0.7, 1.0};
  Colon c;
  c.volume = Volume(g, kTissue);
  const double cy = 21.5 * 0.7, cz = 19.5;
  for (int k = 0; k < g.dims.z; ++k)
    for (int j = 0; j < g.dims.y; ++j)
      for (int i = 8; i < 56; ++i) {
        const double dy = j * 0.7 - cy, dz = k * 1.0 - cz;
        if (dy * dy + dz * dz < 49.0) c.volume.at(i, j, k) = kAir;
      }
  WallMaskParams m;
  m.metric = WallMetric::kVoxelSteps;  // layers one voxel step apart, as the tests count them
  c.masks = layered_wall_masks(c.volume, m);
  return c;
}

// The `count` voxels of layers 1..max_layer nearest to `point` (world mm; ties by index).
std::vector<std::size_t> nearest_wall_voxels(const Colon& c, const glm::dvec3& point,
                                             std::size_t count, int max_layer) {
  std::vector<std::pair<double, std::size_t>> all;
  const VolumeGeometry& g = c.volume.geometry();
  for (int k = 0; k < g.dims.z; ++k)
    for (int j = 0; j < g.dims.y; ++j)
      for (int i = 0; i < g.dims.x; ++i) {
        const std::size_t id = c.volume.index(i, j, k);
        if (c.masks.layer[id] == 0 || c.masks.layer[id] > max_layer) continue;
        all.emplace_back(glm::length(g.world_from_voxel(glm::dvec3(i, j, k)) - point), id);
      }
  std::sort(all.begin(), all.end());
  std::vector<std::size_t> out;
  for (std::size_t n = 0; n < count; ++n) out.push_back(all[n].second);
  std::sort(out.begin(), out.end());
  return out;
}

struct Planted {
  Colon colon;
  std::vector<std::size_t> film, pool, speck;
};

// A 50-voxel contrast film (300 HU, layers 1-2) on the upper wall, a 500-voxel pool
// (500 HU, layers 1-6) on the lower wall and a 5-voxel speck (250 HU) between them.
Planted planted() {
  Planted p;
  p.colon = tube();
  const double cy = 21.5 * 0.7, cz = 19.5;
  p.film = nearest_wall_voxels(p.colon, {20.0, cy, cz + 7.5}, 50, 2);
  p.pool = nearest_wall_voxels(p.colon, {20.0, cy, cz - 7.5}, 500, 6);
  p.speck = nearest_wall_voxels(p.colon, {30.0, cy + 7.5, cz}, 5, 1);
  for (const std::size_t i : p.film) p.colon.volume.samples()[i] = 300.0f;
  for (const std::size_t i : p.pool) p.colon.volume.samples()[i] = 500.0f;
  for (const std::size_t i : p.speck) p.colon.volume.samples()[i] = 250.0f;
  p.colon.volume.samples()[p.film.front()] = 320.0f;  // the film's peak
  return p;
}

TEST(ContrastClusters, KeepsTheFilmAndRemovesThePool) {
  const Planted p = planted();
  const ContrastClusters c = find_contrast_clusters(p.colon.volume, p.colon.masks);
  EXPECT_EQ(c.candidate_voxels, 555u);
  EXPECT_EQ(c.components, 3u);
  EXPECT_EQ(c.removed_small, 1u);
  EXPECT_EQ(c.removed_large, 1u);
  ASSERT_EQ(c.clusters.size(), 1u);
  const ContrastCluster& film = c.clusters[0];
  EXPECT_EQ(film.id, 1);
  EXPECT_EQ(film.voxels, p.film);
  EXPECT_FLOAT_EQ(film.peak_hu, 320.0f);
  EXPECT_FALSE(film.large);
  EXPECT_NEAR(film.volume_mm3, 50 * 0.7 * 0.7 * 1.0, 1e-9);
  glm::dvec3 mean(0.0);
  const VolumeGeometry& g = p.colon.volume.geometry();
  for (const std::size_t i : p.film) {
    const glm::ivec3 ijk(static_cast<int>(i % 64), static_cast<int>(i / 64 % 44), static_cast<int>(i / (64 * 44)));
    mean += g.world_from_voxel(glm::dvec3(ijk));
  }
  mean /= 50.0;
  EXPECT_NEAR(glm::length(film.centroid - mean), 0.0, 1e-9) << str(film.centroid) << " vs " << str(mean);
}

TEST(ContrastClusters, TheKeepLargeVariantKeepsThePoolToo) {
  const Planted p = planted();
  ContrastClusterParams params;
  params.keep_large = true;
  const ContrastClusters c = find_contrast_clusters(p.colon.volume, p.colon.masks, params);
  ASSERT_EQ(c.clusters.size(), 2u);
  EXPECT_EQ(c.removed_large, 0u);
  EXPECT_EQ(c.removed_small, 1u);
  std::vector<std::size_t> sizes{c.clusters[0].voxels.size(), c.clusters[1].voxels.size()};
  std::sort(sizes.begin(), sizes.end());
  EXPECT_EQ(sizes, (std::vector<std::size_t>{50u, 500u}));
  for (const ContrastCluster& cl : c.clusters) EXPECT_EQ(cl.large, cl.voxels.size() == 500u);
  // Ids follow the raster order of the first voxel: the pool (low z) comes first.
  EXPECT_EQ(c.clusters[0].voxels.size(), 500u);
  EXPECT_EQ(c.clusters[0].id, 1);
  EXPECT_EQ(c.clusters[1].id, 2);
}

TEST(ContrastClusters, OnlyHighValuesInsideTheSixLayerWallCount) {
  Planted p = planted();
  // Exactly 100 HU is not over the threshold; deep tissue beyond layer 6 is not wall.
  const std::size_t film0 = p.film[1];
  p.colon.volume.samples()[film0] = 100.0f;
  std::size_t deep = 0;
  for (std::size_t i = 0; i < p.colon.volume.size(); ++i) {
    if (!p.colon.masks.lumen[i] && p.colon.masks.layer[i] == 0 && deep < 30) {
      p.colon.volume.samples()[i] = 900.0f;
      ++deep;
    }
  }
  const ContrastClusters c = find_contrast_clusters(p.colon.volume, p.colon.masks);
  EXPECT_EQ(c.candidate_voxels, 554u);
  ASSERT_EQ(c.clusters.size(), 1u);
  EXPECT_EQ(c.clusters[0].voxels.size(), 49u);
  ContrastClusterParams fewer;
  fewer.wall_layers = 1;  // the film's layer-2 voxels drop out, and the pool shrinks
  const ContrastClusters c1 = find_contrast_clusters(p.colon.volume, p.colon.masks, fewer);
  for (const ContrastCluster& cl : c1.clusters)
    for (const std::size_t i : cl.voxels) EXPECT_EQ(p.colon.masks.layer[i], 1);
}

TEST(ContrastClusters, ConnectivityDecidesWhetherDiagonalVoxelsJoin) {
  Colon colon = tube();
  // A layer-1 staircase on the upper wall: consecutive voxels touch only at edges.
  std::vector<std::size_t> chain;
  for (int i = 10; i < 40; ++i) {
    for (int k = colon.volume.dims().z - 1; k >= 0; --k) {
      const std::size_t id = colon.volume.index(i, 21 + (i % 2), k);
      if (colon.masks.layer[id] == 1) {
        chain.push_back(id);
        break;
      }
    }
  }
  for (const std::size_t id : chain) colon.volume.samples()[id] = 400.0f;
  ContrastClusterParams p;
  p.min_voxels = 1;
  const ContrastClusters c26 = find_contrast_clusters(colon.volume, colon.masks, p);
  p.connectivity = Connectivity::k6;
  const ContrastClusters c6 = find_contrast_clusters(colon.volume, colon.masks, p);
  EXPECT_EQ(c26.components, 1u) << chain.size() << " voxels";
  EXPECT_GT(c6.components, 1u);
}

TEST(ContrastClusters, DilationRaisesOnlyAroundKeptClusters) {
  const Planted p = planted();
  const ContrastClusters c = find_contrast_clusters(p.colon.volume, p.colon.masks);
  DilationReport report;
  const Volume d = dilate_clusters(p.colon.volume, c, {}, &report);
  EXPECT_EQ(report.seed_voxels, 50u);
  EXPECT_GT(report.max_raise_hu, 450.0);
  auto coord = [&](std::size_t i) {
    return glm::ivec3(static_cast<int>(i % 64), static_cast<int>(i / 64 % 44),
                      static_cast<int>(i / (64 * 44)));
  };
  // The 7.03 mm box reaches 5 samples of 0.7 mm in-plane and 3 slices of 1 mm.
  const glm::ivec3 reach = splat_reach(GaussianSplatParams{}, p.colon.volume.geometry().spacing);
  ASSERT_EQ(reach, glm::ivec3(5, 5, 3));
  for (std::size_t i = 0; i < d.size(); ++i) {
    const glm::ivec3 v = coord(i);
    bool near = false;
    for (const std::size_t f : p.film) {
      const glm::ivec3 dv = glm::abs(coord(f) - v);
      if (dv.x <= reach.x && dv.y <= reach.y && dv.z <= reach.z) {
        near = true;
        break;
      }
    }
    if (!near) {
      ASSERT_EQ(d.samples()[i], p.colon.volume.samples()[i]) << "voxel " << i;
    }
  }
  for (const std::size_t f : p.film) EXPECT_GE(d.samples()[f] - p.colon.volume.samples()[f], 450.0f);
}

TEST(ContrastClusters, VerticesNearAClusterCarryItsIdAndPeak) {
  const Planted p = planted();
  ContrastClusterParams params;
  params.keep_large = true;
  const ContrastClusters c = find_contrast_clusters(p.colon.volume, p.colon.masks, params);
  const Volume d = dilate_clusters(p.colon.volume, c);
  SurfaceMesh mesh = to_surface_mesh(marching_cubes(d, MarchingCubesOptions{}));
  const double radius = 5.0;
  const std::size_t labelled = assign_contrast_properties(mesh, c, radius);
  const auto id = find_vertex_property<int>(mesh, vertex_property::kContrast);
  const auto peak = find_vertex_property<float>(mesh, vertex_property::kContrastPeak);
  ASSERT_TRUE(id && peak);
  std::size_t expected_labelled = 0;
  std::vector<std::size_t> per_cluster(c.clusters.size() + 1, 0);
  for (const auto vh : mesh.vertices()) {
    const auto& pt = mesh.point(vh);
    const glm::dvec3 q(pt[0], pt[1], pt[2]);
    int best = 0;
    float best_peak = 0.0f;
    double best_d = std::numeric_limits<double>::infinity();
    for (const ContrastCluster& cl : c.clusters)
      for (const std::size_t v : cl.voxels) {
        const glm::dvec3 w = c.geometry.world_from_voxel(glm::dvec3(
            static_cast<double>(v % 64), static_cast<double>(v / 64 % 44), static_cast<double>(v / (64 * 44))));
        const double dist = glm::length(w - q);
        if (dist <= radius && dist < best_d) {
          best_d = dist;
          best = cl.id;
          best_peak = cl.peak_hu;
        }
      }
    ASSERT_EQ(mesh.property(*id, vh), best) << "vertex " << str(q);
    ASSERT_EQ(mesh.property(*peak, vh), best_peak) << "vertex " << str(q);
    if (best) ++expected_labelled;
    ++per_cluster[static_cast<std::size_t>(best)];
  }
  EXPECT_EQ(labelled, expected_labelled);
  EXPECT_GT(per_cluster[1], 50u);
  EXPECT_GT(per_cluster[2], 20u);
  EXPECT_THROW(assign_contrast_properties(mesh, c, 0.0), InvalidInput);
  // The lookup the implicit path uses labels any point as the vertices were labelled.
  const ContrastLookup lookup(c, radius);
  for (const auto vh : mesh.vertices()) {
    const auto& pt = mesh.point(vh);
    const ContrastLookup::Label l = lookup.at(glm::dvec3(pt[0], pt[1], pt[2]));
    ASSERT_EQ(l.id, mesh.property(*id, vh));
    ASSERT_EQ(l.peak_hu, mesh.property(*peak, vh));
  }
  EXPECT_EQ(lookup.at(glm::dvec3(-500.0, 0.0, 0.0)).id, 0);
  EXPECT_THROW(ContrastLookup(c, -1.0), InvalidInput);
}

TEST(ContrastClusters, SameClustersOnOneThreadAndOnAll) {
  Planted p = planted();
  for (std::size_t i = 0; i < p.colon.volume.size(); ++i) {
    if (p.colon.masks.layer[i]) {
      p.colon.volume.samples()[i] += static_cast<float>(60.0 * Rng(3, 0, i).normal());
    }
  }
  ContrastClusters one;
  {
    const ThreadLimit limit(1);
    one = find_contrast_clusters(p.colon.volume, p.colon.masks);
  }
  const ContrastClusters all = find_contrast_clusters(p.colon.volume, p.colon.masks);
  ASSERT_EQ(one.clusters.size(), all.clusters.size());
  for (std::size_t n = 0; n < one.clusters.size(); ++n) EXPECT_EQ(one.clusters[n].voxels, all.clusters[n].voxels);
  EXPECT_EQ(one.components, all.components);
}

TEST(ContrastClusters, RejectsBadParameters) {
  const Planted p = planted();
  ContrastClusterParams params;
  params.min_voxels = 200;
  EXPECT_THROW(find_contrast_clusters(p.colon.volume, p.colon.masks, params), InvalidInput);
  params = {};
  params.wall_layers = 7;  // the masks have 6
  EXPECT_THROW(find_contrast_clusters(p.colon.volume, p.colon.masks, params), InvalidInput);
  params = {};
  params.threshold_hu = std::numeric_limits<float>::quiet_NaN();
  EXPECT_THROW(find_contrast_clusters(p.colon.volume, p.colon.masks, params), InvalidInput);
  VolumeGeometry g = p.colon.volume.geometry();
  g.dims.x = 10;
  EXPECT_THROW(find_contrast_clusters(Volume(g, 0.0f), p.colon.masks), InvalidInput);
  const ContrastClusters c = find_contrast_clusters(p.colon.volume, p.colon.masks);
  EXPECT_THROW(dilate_clusters(Volume(g, 0.0f), c), InvalidInput);
}

}  // namespace
}  // namespace colonray
