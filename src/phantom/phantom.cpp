#include "src/phantom/phantom.h"

#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "src/core/errors.h"
#include "src/core/random.h"
#include "src/phantom/phantom_anatomy.h"
#include "src/phantom/tube_index.h"

namespace colonray {

namespace {

// Random stream of the per-voxel noise: Rng(seed, kNoiseStream, linear voxel index).
constexpr std::uint64_t kNoiseStream = 0x6e6f697365ULL;  // "noise"

// Pass 3 of make_phantom: every voxel, slice by slice in parallel. A voxel's value
// depends only on its position, so slices may run in any order on any thread.
void rasterise(const PhantomAnatomy& anatomy, const TubeIndex& index, const VolumeGeometry& g,
               const PhantomParams& params, std::vector<float>& samples, Progress* progress) {
  const double sigma = params.blur_sigma_mm;
  const double reach = anatomy_reach_mm(anatomy, sigma);
  const std::size_t nx = static_cast<std::size_t>(g.dims.x);
  const std::size_t ny = static_cast<std::size_t>(g.dims.y);
  // The body depends on x and y only: one slice of it, rows in parallel.
  std::vector<double> body(nx * ny);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, ny), [&](const tbb::blocked_range<std::size_t>& rows) {
    for (std::size_t j = rows.begin(); j != rows.end(); ++j) {
      for (std::size_t i = 0; i < nx; ++i) {
        const glm::dvec3 p =
            g.origin + g.spacing * glm::dvec3(static_cast<double>(i), static_cast<double>(j), 0.0);
        body[i + nx * j] = body_hu(anatomy, p, sigma);
      }
    }
  });
  tbb::parallel_for(
      tbb::blocked_range<int>(0, g.dims.z, 1), [&](const tbb::blocked_range<int>& range) {
        for (int k = range.begin(); k != range.end(); ++k) {
          for (int j = 0; j < g.dims.y; ++j) {
            // The previous voxel's closest segment seeds the search of the next one; rows
            // are never split between threads.
            std::size_t hint = TubeIndex::kNoHint;
            for (int i = 0; i < g.dims.x; ++i) {
              const std::size_t xy = static_cast<std::size_t>(i) + nx * static_cast<std::size_t>(j);
              const std::size_t linear = xy + nx * ny * static_cast<std::size_t>(k);
              double v = body[xy];
              const std::size_t cell = index.cell_of(i, j, k);
              if (index.near(cell)) {
                const glm::dvec3 p = g.origin + g.spacing * glm::dvec3(i, j, k);
                const CenterlineProjection proj = index.closest(p, cell, hint);
                hint = proj.segment;
                const TubePoint tp = tube_point(anatomy.curve, p, proj);
                if (tp.d <= reach) v = colon_hu(anatomy, p, tp, index.items(cell), sigma, v);
              }
              if (params.noise_sigma_hu > 0.0) {
                Rng rng(params.seed, kNoiseStream, linear);
                v += params.noise_sigma_hu * rng.normal();
              }
              samples[linear] = static_cast<float>(v);
            }
          }
          if (progress) progress->advance(1);
        }
      });
}

}  // namespace

Phantom make_phantom(const PhantomParams& requested, Progress* progress, Timings* timings) {
  const VolumeGeometry geometry = phantom_geometry(requested);  // validates params
  const PhantomParams params = effective_phantom_params(requested);
  Stopwatch watch;
  // Pass 1: the anatomy as analytic shapes.
  const PhantomAnatomy anatomy = make_phantom_anatomy(params.size, params.seed, params.position,
                                                      params.family, params.blur_sigma_mm);
  if (timings) timings->add("phantom layout", watch.seconds());
  // Pass 2: per-cell candidates for the closest centerline point and local items.
  watch.restart();
  const std::vector<ItemBounds> bounds = anatomy_item_bounds(anatomy, params.blur_sigma_mm);
  const TubeIndex index(anatomy.curve, geometry, anatomy_reach_mm(anatomy, params.blur_sigma_mm),
                        bounds);
  if (timings) {
    const std::size_t cells = static_cast<std::size_t>(index.cell_dims().x) *
                              static_cast<std::size_t>(index.cell_dims().y) *
                              static_cast<std::size_t>(index.cell_dims().z);
    timings->add("phantom tube index", watch.seconds(),
                 concat(index.near_cell_count(), " of ", cells, " cells near the tube, ",
                        index.mean_candidates(), " candidate chunks each"));
  }
  // Pass 3: the voxels.
  watch.restart();
  std::vector<float> samples(geometry.voxel_count());
  rasterise(anatomy, index, geometry, params, samples, progress);
  if (timings)
    timings->add("phantom voxels", watch.seconds(), concat(geometry.voxel_count(), " voxels"));
  return Phantom{Volume(geometry, std::move(samples)), anatomy_truth(anatomy, params, geometry)};
}

PhantomTruth make_phantom_truth(const PhantomParams& requested) {
  const VolumeGeometry geometry = phantom_geometry(requested);
  const PhantomParams params = effective_phantom_params(requested);
  const PhantomAnatomy anatomy = make_phantom_anatomy(params.size, params.seed, params.position,
                                                      params.family, params.blur_sigma_mm);
  return anatomy_truth(anatomy, params, geometry);
}

PhantomField::PhantomField(const PhantomParams& params) : sigma_mm_(params.blur_sigma_mm) {
  validate_phantom_params(params);
  anatomy_ = std::make_unique<const PhantomAnatomy>(make_phantom_anatomy(params.size, params.seed, params.position));
  reach_mm_ = anatomy_reach_mm(*anatomy_, sigma_mm_);
  for (const ItemBounds& b : anatomy_item_bounds(*anatomy_, sigma_mm_)) item_bounds_.emplace_back(b.center, b.radius_mm);
}

PhantomField::~PhantomField() = default;

double PhantomField::hu(const glm::dvec3& p) const {
  // anatomy_hu with the item bounds computed once.
  const double body = body_hu(*anatomy_, p, sigma_mm_);
  const TubePoint tp = tube_point(anatomy_->curve, p, anatomy_->curve.project(p));
  if (tp.d > reach_mm_) return body;
  std::vector<std::uint32_t> items;
  for (std::size_t i = 0; i < item_bounds_.size(); ++i) {
    if (glm::length(p - item_bounds_[i].first) <= item_bounds_[i].second) items.push_back(static_cast<std::uint32_t>(i));
  }
  return colon_hu(*anatomy_, p, tp, items, sigma_mm_, body);
}

glm::dvec3 PhantomField::gradient(const glm::dvec3& p, double h) const {
  glm::dvec3 g(0.0);
  for (int a = 0; a < 3; ++a) {
    glm::dvec3 d(0.0);
    d[a] = h;
    g[a] = (hu(p + d) - hu(p - d)) / (2.0 * h);
  }
  return g;
}

double PhantomField::iso_distance_mm(const glm::dvec3& p, double iso_hu) const {
  const double length = glm::length(gradient(p));
  if (!(length > 1e-9)) return std::numeric_limits<double>::quiet_NaN();
  return (hu(p) - iso_hu) / length;
}

}  // namespace colonray
