#include "render/flattened_wall_camera.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

#include <tbb/parallel_for.h>

#include "src/core/errors.h"

namespace colonray {

namespace {

constexpr int kMaxSide = 16384;

}  // namespace

FlattenedWallCamera::FlattenedWallCamera(const CameraPath& path, const FlattenedWallCameraParams& params)
    : path_(path), params_(params) {
  const double length = path.length_mm();
  const double end = params.s_end_mm.value_or(length);
  if (!(params.row_step_mm > 0.0) || !std::isfinite(params.row_step_mm)) {
    throw InvalidInput(concat("flattened wall camera: row_step_mm = ", params.row_step_mm,
                              "; expected a finite step > 0 mm"));
  }
  if (!(params.s_begin_mm >= 0.0 && params.s_begin_mm <= end && end <= length)) {
    throw InvalidInput(concat("flattened wall camera: arc lengths [", params.s_begin_mm, ", ", end,
                              "] mm; expected 0 <= s_begin <= s_end <= the path length ", length,
                              " mm"));
  }
  if (params.columns < 1 || params.columns > kMaxSide) {
    throw InvalidInput(concat("flattened wall camera: columns = ", params.columns,
                              "; expected 1 to ", kMaxSide));
  }
  if (!std::isfinite(params.angle_offset_deg)) {
    throw InvalidInput("flattened wall camera: angle_offset_deg is not finite");
  }
  const double rows = std::floor((end - params.s_begin_mm) / params.row_step_mm + 1e-9) + 1.0;
  if (rows > kMaxSide) {
    throw InvalidInput(concat("flattened wall camera: ", rows, " rows of ", params.row_step_mm,
                              " mm over [", params.s_begin_mm, ", ", end, "] mm; expected at most ",
                              kMaxSide, " (use a larger row step or a shorter range)"));
  }
  rows_ = static_cast<int>(rows);
}

double FlattenedWallCamera::x_of_angle(double angle_deg) const {
  double x = (angle_deg - params_.angle_offset_deg) / 360.0 * params_.columns + 0.5;
  x = std::fmod(x, static_cast<double>(params_.columns));
  if (x < 0.0) x += params_.columns;
  return x;
}

FlattenedWallCamera::FlattenedWallCamera(const CameraPath& path, const FlattenedWallCameraParams& params,
                                         FlattenedWallVolume wall)
    : FlattenedWallCamera(path, params) {
  wall_ = std::move(wall);
  if ((params_.bent_rays || params_.area_scaling) && (!wall_.volume || wall_.volume->empty())) {
    throw InvalidInput("flattened wall camera: bent rays and area scaling need the volume");
  }
  if (!(std::isfinite(params_.pixel_mm) && params_.pixel_mm >= 0.0)) {
    throw InvalidInput(concat("flattened wall camera: pixel_mm = ", params_.pixel_mm,
                              "; expected 0 (the median node spacing) or a positive size in mm"));
  }
  if (!wall_.volume) return;
  march_step_mm_ = 0.5 * wall_.volume->geometry().min_spacing();
  if (params_.bent_rays) nearest_ = std::make_unique<PolylineNearest>(path_.vertices());
  if (params_.area_scaling) build_area_scaling();
}

bool FlattenedWallCamera::grid_ray(double u, double v, Ray& ray, glm::dvec3* wall) const {
  const double s = params_.s_begin_mm + v * params_.row_step_mm;
  const double theta = (params_.angle_offset_deg + 360.0 * u / params_.columns) * std::numbers::pi / 180.0;
  const glm::dvec3 t = path_.tangent_at(s);
  const glm::dvec3 frame_u = path_.frame_u_at(s);
  ray.origin = path_.position_at(s);
  ray.direction = glm::normalize(std::cos(theta) * frame_u + std::sin(theta) * glm::cross(t, frame_u));
  ray.tnear = 0.0;
  ray.tfar = std::numeric_limits<double>::infinity();
  if (!params_.bent_rays && !wall) return true;

  // March until the trilinear HU reaches the iso-value; bent rays turn along ∇D.
  const Volume& volume = *wall_.volume;
  const VolumeGeometry& g = volume.geometry();
  const double h = march_step_mm_;
  const glm::dvec3 dims = glm::dvec3(g.dims) - 1.0;
  auto inside = [&](const glm::dvec3& p) {
    const glm::dvec3 i = g.voxel_from_world(p);
    return i.x >= 0.0 && i.y >= 0.0 && i.z >= 0.0 && i.x <= dims.x && i.y <= dims.y && i.z <= dims.z;
  };
  auto hu = [&](const glm::dvec3& p) { return static_cast<double>(volume.sample_trilinear(g.voxel_from_world(p))); };
  // ∇D: the unit vector from the nearest path point; the ray's own direction on the path.
  auto grad = [&](const glm::dvec3& p, const glm::dvec3& fallback) {
    const PolylinePoint q = nearest_->nearest(p);
    return q.distance_mm > 1e-9 ? (p - q.position) / q.distance_mm : fallback;
  };
  const double iso = wall_.iso;
  if (!inside(ray.origin) || hu(ray.origin) >= iso) return false;  // the path is not in the lumen here
  const double max_length = 4.0 * glm::length(glm::dvec3(g.dims) * g.spacing);
  // One march from `start` along `dir0`; bent: ∇D every `turn_every` steps (about 1 mm),
  // a Heun step where it differs from the direction. Returns false on leaving the volume.
  const int turn_every = std::max(1, static_cast<int>(std::lround(1.0 / h)));
  auto march = [&](bool bend, glm::dvec3& p, glm::dvec3& dir, glm::dvec3& crossing) {
    int step = 0;
    for (double travelled = 0.0; travelled < max_length; travelled += h, ++step) {
      if (bend && step > 0 && step % turn_every == 0) {
        const glm::dvec3 g1 = grad(p, dir);
        if (glm::dot(g1, dir) < 1.0 - 1e-9) {
          const glm::dvec3 g2 = grad(p + (turn_every * h) * g1, g1);
          const glm::dvec3 sum = g1 + g2;
          if (glm::dot(sum, sum) > 1e-12) dir = glm::normalize(sum);
        }
      }
      const glm::dvec3 next = p + h * dir;
      if (!inside(next)) return false;
      if (hu(next) >= iso) {
        glm::dvec3 lo = p, hi = next;  // bisection of the crossing on the last step
        for (int it = 0; it < 20; ++it) {
          const glm::dvec3 mid = 0.5 * (lo + hi);
          (hu(mid) >= iso ? hi : lo) = mid;
        }
        crossing = 0.5 * (lo + hi);
        return true;
      }
      p = next;
    }
    return false;
  };
  glm::dvec3 p = ray.origin, dir = ray.direction, crossing(0.0);
  bool found = march(false, p, dir, crossing);
  // A straight ray is a gradient line of D as long as its end's nearest path point is
  // its origin: the balls touching the path at the origin, centred on the ray, are
  // nested, so no point of the segment is nearer to another part of the path. Only
  // other rays (inside sharp bends) need the bent march.
  if (params_.bent_rays && found) {
    const double reach = glm::length(crossing - ray.origin);
    if (nearest_->nearest(crossing).distance_mm < reach - 1e-6 * (1.0 + reach)) {
      p = ray.origin;
      dir = ray.direction;
      found = march(true, p, dir, crossing);
      if (found) {
        ray.origin = p;  // the last lumen-side point, along the last step
        ray.direction = dir;
      }
    }
  }
  if (found && wall) *wall = crossing;
  return found;
}

void FlattenedWallCamera::build_area_scaling() {
  // 1. The wall point of every grid node.
  const int cols = params_.columns, rows = rows_;
  const std::size_t n = static_cast<std::size_t>(cols) * static_cast<std::size_t>(rows);
  std::vector<glm::dvec3> wall(n);
  std::vector<std::uint8_t> ok(n, 0);
  tbb::parallel_for(0, rows, [&](int r) {
    for (int c = 0; c < cols; ++c) {
      Ray ray;
      const std::size_t i = static_cast<std::size_t>(r) * cols + c;
      ok[i] = grid_ray(c, r, ray, &wall[i]) ? 1 : 0;
    }
  });
  auto at = [&](int c, int r) { return static_cast<std::size_t>(r) * cols + c; };
  // 2. Node positions: x by 3D arc length along the row (the middle column at 0), y by
  // the median 3D distance between consecutive rows. A missing node adds no length; its
  // triangles are left out.
  std::vector<glm::dvec2> xy(n, glm::dvec2(0.0));
  std::vector<double> steps, row_steps;
  const int middle = cols / 2;
  for (int r = 0; r < rows; ++r) {
    double x = 0.0;
    for (int c = 1; c < cols; ++c) {
      if (ok[at(c, r)] && ok[at(c - 1, r)]) {
        const double d = glm::length(wall[at(c, r)] - wall[at(c - 1, r)]);
        x += d;
        steps.push_back(d);
      }
      xy[at(c, r)].x = x;
    }
    const double x0 = xy[at(middle, r)].x;
    for (int c = 0; c < cols; ++c) xy[at(c, r)].x -= x0;
  }
  // y: one value per row, so rows stay straight lines. Per column, folds seen edge-on
  // make the 3D distance between rows jump (the hidden wall behind them); column-wise
  // sums then shear the image apart. The median over the row's columns is the typical
  // wall distance between the two rows.
  std::vector<double> pair;
  double row_y = 0.0;
  for (int r = 0; r < rows; ++r) {
    if (r > 0) {
      pair.clear();
      for (int c = 0; c < cols; ++c) {
        if (ok[at(c, r)] && ok[at(c, r - 1)]) pair.push_back(glm::length(wall[at(c, r)] - wall[at(c, r - 1)]));
      }
      if (!pair.empty()) {
        std::nth_element(pair.begin(), pair.begin() + static_cast<std::ptrdiff_t>(pair.size() / 2), pair.end());
        row_y += pair[pair.size() / 2];
        row_steps.push_back(pair[pair.size() / 2]);
      }
    }
    for (int c = 0; c < cols; ++c) xy[at(c, r)].y = row_y;
  }
  if (steps.empty() || row_steps.empty()) {
    throw InvalidInput("flattened wall camera: area scaling found no wall along the path");
  }
  // Default pixel: the geometric mean of the median node spacings across and along, so
  // the image has about as many pixels as the grid has nodes.
  auto median = [](std::vector<double>& v) {
    std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2), v.end());
    return v[v.size() / 2];
  };
  pixel_mm_ = params_.pixel_mm > 0.0 ? params_.pixel_mm : std::max(std::sqrt(median(steps) * median(row_steps)), 1e-3);
  double min_x = 0.0, max_x = 0.0, max_y = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    if (!ok[i]) continue;
    min_x = std::min(min_x, xy[i].x);
    max_x = std::max(max_x, xy[i].x);
    max_y = std::max(max_y, xy[i].y);
  }
  const double w = std::ceil((max_x - min_x) / pixel_mm_) + 1.0, h = std::ceil(max_y / pixel_mm_) + 1.0;
  if (w > kMaxSide || h > kMaxSide) {
    throw InvalidInput(concat("flattened wall camera: the area-scaled image would be ", w, " x ", h, " pixels of ",
                              pixel_mm_, " mm; expected at most ", kMaxSide, " a side (set a larger pixel_mm)"));
  }
  scaled_width_ = static_cast<int>(w);
  scaled_height_ = static_cast<int>(h);
  // 3. Rasterise the node triangles: each pixel centre inside one gets the barycentric
  // blend of its corners' grid positions.
  grid_of_pixel_.assign(static_cast<std::size_t>(scaled_width_) * static_cast<std::size_t>(scaled_height_),
                        glm::vec2(std::numeric_limits<float>::quiet_NaN()));
  auto pixel_of = [&](std::size_t i) { return glm::dvec2((xy[i].x - min_x) / pixel_mm_, xy[i].y / pixel_mm_); };
  auto triangle = [&](std::size_t a, std::size_t b, std::size_t c, glm::dvec2 ga, glm::dvec2 gb, glm::dvec2 gc) {
    const glm::dvec2 pa = pixel_of(a), pb = pixel_of(b), pc = pixel_of(c);
    const double area = (pb.x - pa.x) * (pc.y - pa.y) - (pc.x - pa.x) * (pb.y - pa.y);
    if (std::abs(area) < 1e-12) return;
    const int x0 = std::max(0, static_cast<int>(std::floor(std::min({pa.x, pb.x, pc.x}))));
    const int x1 = std::min(scaled_width_ - 1, static_cast<int>(std::ceil(std::max({pa.x, pb.x, pc.x}))));
    const int y0 = std::max(0, static_cast<int>(std::floor(std::min({pa.y, pb.y, pc.y}))));
    const int y1 = std::min(scaled_height_ - 1, static_cast<int>(std::ceil(std::max({pa.y, pb.y, pc.y}))));
    for (int y = y0; y <= y1; ++y) {
      for (int x = x0; x <= x1; ++x) {
        const glm::dvec2 q(x + 0.5, y + 0.5);
        const double wa = ((pb.x - q.x) * (pc.y - q.y) - (pc.x - q.x) * (pb.y - q.y)) / area;
        const double wb = ((pc.x - q.x) * (pa.y - q.y) - (pa.x - q.x) * (pc.y - q.y)) / area;
        const double wc = 1.0 - wa - wb;
        if (wa < -1e-9 || wb < -1e-9 || wc < -1e-9) continue;
        grid_of_pixel_[static_cast<std::size_t>(y) * scaled_width_ + x] = glm::vec2(wa * ga + wb * gb + wc * gc);
      }
    }
  };
  for (int r = 0; r + 1 < rows; ++r) {
    for (int c = 0; c + 1 < cols; ++c) {
      const std::size_t a = at(c, r), b = at(c + 1, r), d = at(c, r + 1), e = at(c + 1, r + 1);
      if (!(ok[a] && ok[b] && ok[d] && ok[e])) continue;
      const glm::dvec2 ga(c, r), gb(c + 1, r), gd(c, r + 1), ge(c + 1, r + 1);
      triangle(a, b, e, ga, gb, ge);
      triangle(a, e, d, ga, ge, gd);
    }
  }
}

bool FlattenedWallCamera::generate_ray(double x, double y, Ray& ray) const {
  if (!(x >= 0.0 && y >= 0.0 && x < width() && y < height())) return false;
  if (params_.area_scaling) {
    const glm::vec2 g = grid_of_pixel_[static_cast<std::size_t>(y) * static_cast<std::size_t>(scaled_width_) +
                                       static_cast<std::size_t>(x)];
    if (std::isnan(g.x)) return false;
    return grid_ray(g.x, g.y, ray, nullptr);
  }
  return grid_ray(x - 0.5, y - 0.5, ray, nullptr);
}

WallAreaStats wall_area_per_pixel(const Camera& camera, const SurfaceTracer& tracer) {
  const int w = camera.width(), h = camera.height();
  const std::size_t n = static_cast<std::size_t>(w) * static_cast<std::size_t>(h);
  std::vector<glm::dvec3> hit(n), normal(n);
  std::vector<std::uint8_t> ok(n, 0);
  tbb::parallel_for(0, h, [&](int y) {
    std::vector<Ray> rays;
    std::vector<int> xs;
    for (int x = 0; x < w; ++x) {
      Ray ray;
      if (!camera.generate_ray(x + 0.5, y + 0.5, ray)) continue;
      rays.push_back(ray);
      xs.push_back(x);
    }
    std::vector<SurfaceHit> hits(rays.size());
    tracer.intersect(rays, hits);
    for (std::size_t i = 0; i < rays.size(); ++i) {
      const std::size_t k = static_cast<std::size_t>(y) * w + xs[i];
      ok[k] = hits[i].hit ? 1 : 0;
      hit[k] = hits[i].position;
      normal[k] = hits[i].normal;
    }
  });
  std::vector<double> areas;
  std::size_t positive = 0, negative = 0;
  for (int y = 0; y + 1 < h; ++y) {
    for (int x = 0; x + 1 < w; ++x) {
      const std::size_t k = static_cast<std::size_t>(y) * w + x;
      if (!(ok[k] && ok[k + 1] && ok[k + w])) continue;
      const glm::dvec3 cross = glm::cross(hit[k + 1] - hit[k], hit[k + w] - hit[k]);
      const double a = glm::length(cross);
      if (!(a > 0.0)) continue;
      areas.push_back(a);
      (glm::dot(cross, normal[k]) >= 0.0 ? positive : negative) += 1;
    }
  }
  WallAreaStats s;
  s.pixels = areas.size();
  if (areas.empty()) return s;
  std::sort(areas.begin(), areas.end());
  auto pct = [&](double f) { return areas[static_cast<std::size_t>(f * static_cast<double>(areas.size() - 1))]; };
  s.p10_mm2 = pct(0.1);
  s.median_mm2 = pct(0.5);
  s.p90_mm2 = pct(0.9);
  s.spread = s.p90_mm2 / s.p10_mm2;
  double log_sum = 0.0;
  std::size_t within = 0;
  for (double a : areas) {
    const double l = std::log2(a / s.median_mm2);
    log_sum += std::abs(l);
    within += std::abs(l) <= std::log2(1.5);
  }
  s.mean_abs_log2 = log_sum / static_cast<double>(areas.size());
  s.within_factor_1_5 = static_cast<double>(within) / static_cast<double>(areas.size());
  s.folded = static_cast<double>(std::min(positive, negative)) / static_cast<double>(areas.size());
  return s;
}

}  // namespace colonray
