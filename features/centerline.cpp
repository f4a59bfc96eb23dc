#include "features/centerline.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <limits>
#include <string>
#include <utility>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_invoke.h>

#include "features/distance_transform.h"
#include "features/lumen_graph.h"
#include "src/core/atomic_file.h"
#include "src/core/check.h"
#include "src/core/errors.h"
#include "src/core/gaussian.h"
#include "src/core/geometry.h"

namespace colonray {

using centerline_detail::LumenGraph;
using centerline_detail::ShortestPaths;
using centerline_detail::dijkstra;

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr std::uint32_t kNone = kNoLumenNode;
// Spacing of the dense polyline that step 5 smooths, mm: fine against the voxel size
// (0.7-2 mm) so the Gaussian sees the staircase of the voxel path, not its samples.
constexpr double kFineStepMm = 0.25;
// Bisection steps of the clearance pull-back: 2^-12 of the smoothing displacement.
constexpr int kClearanceBisections = 12;

void validate(const CenterlineOptions& o) {
  auto bad = [](const char* name, double v, const char* expected) {
    throw InvalidInput(concat("centerline: ", name, " = ", v, "; expected ", expected));
  };
  if (!(o.wall_epsilon_mm > 0.0) || !std::isfinite(o.wall_epsilon_mm)) {
    bad("wall_epsilon_mm", o.wall_epsilon_mm, "a finite value > 0 mm");
  }
  if (!(o.wall_power >= 0.0) || !std::isfinite(o.wall_power)) {
    bad("wall_power", o.wall_power, "a finite value >= 0");
  }
  if (!(o.smoothing_sigma_mm >= 0.0) || !std::isfinite(o.smoothing_sigma_mm)) {
    bad("smoothing_sigma_mm", o.smoothing_sigma_mm, "a finite value >= 0 mm");
  }
  if (!(o.min_clearance_fraction >= 0.0 && o.min_clearance_fraction <= 1.0)) {
    bad("min_clearance_fraction", o.min_clearance_fraction, "a value in [0, 1]");
  }
  if (!(o.end_inset_mm >= 0.0) || !std::isfinite(o.end_inset_mm)) {
    bad("end_inset_mm", o.end_inset_mm, "a finite value >= 0 mm");
  }
  if (o.centering_iterations < 0 || o.centering_iterations > 16) {
    bad("centering_iterations", o.centering_iterations, "0 to 16");
  }
  if (o.centering_rays < 8 || o.centering_rays > 1024) bad("centering_rays", o.centering_rays, "8 to 1024");
  if (!(o.step_mm > 0.0) || !std::isfinite(o.step_mm)) {
    bad("step_mm", o.step_mm, "a finite value > 0 mm");
  }
}

// The distance map over the mask's box, held as a Volume on the box's voxel grid (unit
// spacing: indices are mask voxel indices) for its trilinear sampling. Outside the box
// that sampling repeats the border, which is the background margin (0).
class DistanceField {
 public:
  DistanceField(const LumenMask& mask, std::vector<float> d) : map_(box_geometry(mask), std::move(d)) {}
  float at(std::size_t i) const { return map_.samples()[i]; }
  // Trilinear at a continuous mask index, mm.
  double sample(const glm::dvec3& p) const { return map_.sample_trilinear(p); }

 private:
  static VolumeGeometry box_geometry(const LumenMask& mask) {
    VolumeGeometry g;
    g.dims = mask.dims;
    return g;
  }
  Volume map_;
};

LumenGraph make_graph(const LumenMask& mask, const DistanceField& field) {
  LumenGraph g;
  g.node_of.assign(mask.voxels.size(), kNone);
  g.box.reserve(mask.lumen_voxels);
  for (std::size_t i = 0; i < mask.voxels.size(); ++i) {
    if (!mask.voxels[i]) continue;
    g.node_of[i] = static_cast<std::uint32_t>(g.box.size());
    g.box.push_back(static_cast<std::uint32_t>(i));
    g.depth.push_back(field.at(i));
  }
  const std::ptrdiff_t sy = mask.dims.x,
                       sz = static_cast<std::ptrdiff_t>(mask.dims.x) * static_cast<std::ptrdiff_t>(mask.dims.y);
  int n = 0;
  for (int dz = -1; dz <= 1; ++dz) {
    for (int dy = -1; dy <= 1; ++dy) {
      for (int dx = -1; dx <= 1; ++dx) {
        if (dx == 0 && dy == 0 && dz == 0) continue;
        g.offset[static_cast<std::size_t>(n)] = dx + dy * sy + dz * sz;
        g.length[static_cast<std::size_t>(n)] = glm::length(glm::dvec3(dx, dy, dz) * mask.source.spacing);
        ++n;
      }
    }
  }
  return g;
}

// The end of a sweep: of the reached nodes within `inset_mm` of the largest distance,
// the one deepest in the lumen (largest D; ties: smallest index). The farthest voxel
// itself lies on the wall of the blind end, and off its axis (the far corner is a little
// farther than the pole); the deepest voxel of the farthest few millimetres is on the
// axis, `inset_mm` inside the pole.
std::uint32_t far_end(const ShortestPaths& sp, const LumenGraph& g, double inset_mm) {
  double max_d = -1.0;
  for (double d : sp.dist) {
    if (d < kInf) max_d = std::max(max_d, d);
  }
  CHECK(max_d >= 0.0, "no voxel reached");
  std::uint32_t best = kNone;
  for (std::size_t i = 0; i < sp.dist.size(); ++i) {
    if (sp.dist[i] < kInf && sp.dist[i] >= max_d - inset_mm &&
        (best == kNone || g.depth[i] > g.depth[best])) {
      best = static_cast<std::uint32_t>(i);
    }
  }
  return best;
}

glm::ivec3 voxel_of(const LumenMask& mask, std::uint32_t i) {
  const int nx = mask.dims.x, ny = mask.dims.y;
  const int x = static_cast<int>(i % static_cast<std::uint32_t>(nx));
  const int y = static_cast<int>((i / static_cast<std::uint32_t>(nx)) % static_cast<std::uint32_t>(ny));
  const int z = static_cast<int>(i / (static_cast<std::uint32_t>(nx) * static_cast<std::uint32_t>(ny)));
  return {x, y, z};
}

std::vector<double> cumulative_length(const std::vector<glm::dvec3>& p) {
  std::vector<double> s(p.size(), 0.0);
  for (std::size_t i = 1; i < p.size(); ++i) s[i] = s[i - 1] + glm::length(p[i] - p[i - 1]);
  return s;
}

// Points every `step` of arc length from the start, and the last point (the last step
// is between 0 and 1 step long; a final step under 1e-9 mm is merged into it).
std::vector<glm::dvec3> resample(const std::vector<glm::dvec3>& p, double step) {
  if (p.size() < 2) return p;
  const std::vector<double> s = cumulative_length(p);
  const double total = s.back();
  std::vector<glm::dvec3> out;
  std::size_t seg = 0;
  for (std::size_t n = 0;; ++n) {
    const double target = static_cast<double>(n) * step;
    if (target >= total - 1e-9) break;
    while (seg + 2 < p.size() && s[seg + 1] < target) ++seg;
    const double len = s[seg + 1] - s[seg];
    const double t = len > 0.0 ? std::clamp((target - s[seg]) / len, 0.0, 1.0) : 0.0;
    out.push_back(p[seg] + t * (p[seg + 1] - p[seg]));
  }
  out.push_back(p.back());
  return out;
}

// A Gaussian of σ = sigma_samples along a uniformly sampled path. Beyond an end the
// path is continued by its point reflection through the end point (p(-k) = 2 p(0) -
// p(k)): the end point stays where it is, straight lines stay straight, and the end
// zones are smoothed with the full window.
std::vector<glm::dvec3> gaussian_along(const std::vector<glm::dvec3>& p, double sigma_samples) {
  const std::size_t n = p.size();
  const std::ptrdiff_t reach = static_cast<std::ptrdiff_t>(std::ceil(3.0 * sigma_samples));
  const std::ptrdiff_t last = static_cast<std::ptrdiff_t>(n) - 1;
  const std::vector<double> w = gaussian_weights(static_cast<int>(reach), sigma_samples);
  double wsum = 0.0;
  for (double v : w) wsum += v;
  auto at = [&](std::ptrdiff_t k) -> glm::dvec3 {
    if (k < 0) return 2.0 * p[0] - p[static_cast<std::size_t>(std::min(-k, last))];
    if (k > last) {
      return 2.0 * p[static_cast<std::size_t>(last)] -
             p[static_cast<std::size_t>(std::max(2 * last - k, std::ptrdiff_t{0}))];
    }
    return p[static_cast<std::size_t>(k)];
  };
  std::vector<glm::dvec3> out(n);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 256), [&](const auto& range) {
    for (std::size_t i = range.begin(); i != range.end(); ++i) {
      glm::dvec3 acc(0.0);
      const std::ptrdiff_t ii = static_cast<std::ptrdiff_t>(i);
      for (std::ptrdiff_t k = -reach; k <= reach; ++k) acc += w[static_cast<std::size_t>(k + reach)] * at(ii + k);
      out[i] = acc / wsum;
    }
  });
  return out;
}

// Step 5 on a uniformly resampled path (spacing h): Gaussian smoothing with twicing
// (Tukey), q = 2 G(p) − G(G(p)), whose response 1 − (1 − Ĝ)² passes the path's bends
// with a shrinkage of O(σ⁴κ³) instead of the plain Gaussian's σ²κ/2 (1.1 mm on a bend
// of 28 mm radius at σ = 8 mm) and never amplifies (0 ≤ Ĝ ≤ 1); then the clearance
// pull-back.
std::vector<glm::dvec3> smooth_inside(const std::vector<glm::dvec3>& raw, double h,
                                      const CenterlineOptions& o, const LumenMask& mask,
                                      const DistanceField& field, std::size_t& clamped) {
  const std::size_t n = raw.size();
  if (o.smoothing_sigma_mm <= 0.0 || n < 3) return raw;
  const double sigma_samples = o.smoothing_sigma_mm / h;
  const std::vector<glm::dvec3> g1 = gaussian_along(raw, sigma_samples);
  const std::vector<glm::dvec3> g2 = gaussian_along(g1, sigma_samples);
  std::vector<glm::dvec3> out(n);
  std::vector<std::uint8_t> pulled(n, 0);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 256), [&](const auto& range) {
    for (std::size_t i = range.begin(); i != range.end(); ++i) {
      const glm::dvec3 q = 2.0 * g1[i] - g2[i];
      const glm::dvec3 p = raw[i];
      const double need = o.min_clearance_fraction * field.sample(mask.mask_voxel_from_world(p));
      auto ok = [&](const glm::dvec3& x) {
        return field.sample(mask.mask_voxel_from_world(x)) >= need;
      };
      if (ok(q)) {
        out[i] = q;
        continue;
      }
      // The largest fraction of the displacement that keeps the clearance (bisection;
      // t = 0 is the raw point, which always keeps it).
      double lo = 0.0, hi = 1.0;
      for (int it = 0; it < kClearanceBisections; ++it) {
        const double mid = 0.5 * (lo + hi);
        (ok(p + mid * (q - p)) ? lo : hi) = mid;
      }
      out[i] = p + lo * (q - p);
      pulled[i] = 1;
    }
  });
  for (std::uint8_t c : pulled) clamped += c;
  return out;
}

// Step 5a: moves each point of a uniformly resampled path (spacing h) to the centroid
// of the lumen's cross-section in the plane orthogonal to the path there. The
// cross-section is the star-shaped polygon of `rays` wall points found by marching from
// the point along directions of that plane until the nearest voxel leaves the mask
// (sphere-traced with the distance map, then bisected to 1/64 voxel). A polyp, stool or
// fluid shifts the centroid by its share of the cross-section's area, far less than it
// shifts the medial axis (a 6 mm polyp in a 20 mm lumen moves the centroid by about
// 0.4 mm, the medial axis by several mm). Points whose own voxel is not lumen, or whose
// cross-section is degenerate, are kept.
std::vector<glm::dvec3> center_cross_sections(const std::vector<glm::dvec3>& pts, double h, int rays,
                                              const LumenMask& mask, const DistanceField& field,
                                              double max_distance_mm) {
  const std::size_t n = pts.size();
  if (n < 3 || rays < 3) return pts;
  const glm::dvec3 spacing = mask.source.spacing;
  const double h_min = std::min({spacing.x, spacing.y, spacing.z});
  const double h_max = std::max({spacing.x, spacing.y, spacing.z});
  const double max_ray = 4.0 * max_distance_mm + 2.0 * h_max;
  const std::size_t half = std::max<std::size_t>(1, static_cast<std::size_t>(std::lround(2.0 / h)));
  auto inside = [&](const glm::dvec3& world) {
    const glm::dvec3 idx = mask.source.voxel_from_world(world);
    return mask.contains_source_voxel(glm::ivec3(glm::round(idx)));
  };
  std::vector<glm::dvec3> out(pts);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(1, n - 1, 16), [&](const auto& range) {
    std::vector<double> radius(static_cast<std::size_t>(rays));
    for (std::size_t i = range.begin(); i != range.end(); ++i) {
      const glm::dvec3 p = pts[i];
      if (!inside(p)) continue;
      const glm::dvec3 chord = pts[std::min(n - 1, i + half)] - pts[i >= half ? i - half : 0];
      if (!(glm::length(chord) > 0.0)) continue;
      const glm::dvec3 t = glm::normalize(chord);
      const glm::dvec3 seed = std::abs(t.x) < 0.9 ? glm::dvec3(1, 0, 0) : glm::dvec3(0, 1, 0);
      const glm::dvec3 e1 = glm::normalize(seed - glm::dot(seed, t) * t);
      const glm::dvec3 e2 = glm::cross(t, e1);
      bool ok = true;
      for (int k = 0; k < rays && ok; ++k) {
        const double a = 6.283185307179586 * k / rays;
        const glm::dvec3 dir = std::cos(a) * e1 + std::sin(a) * e2;
        double lo = 0.0, hi = -1.0;
        // Sphere tracing. The interpolated map overestimates the distance to the nearest
        // background voxel centre by at most half a voxel diagonal, and the mask's
        // boundary (nearest-voxel) lies within half a diagonal of those centres, so the
        // boundary is at least D − √3·h_max away: a step never jumps a wall into lumen
        // beyond it.
        while (lo < max_ray) {
          const glm::dvec3 q = p + lo * dir;
          const double d = field.sample(mask.mask_voxel_from_world(q));
          const double step = std::max(d - 1.7320508075688772 * h_max, 0.25 * h_min);
          if (!inside(q + step * dir)) {
            hi = lo + step;
            break;
          }
          lo += step;
        }
        if (hi < 0.0) {
          ok = false;
          break;
        }
        while (hi - lo > h_min / 64.0) {
          const double mid = 0.5 * (lo + hi);
          (inside(p + mid * dir) ? lo : hi) = mid;
        }
        radius[static_cast<std::size_t>(k)] = 0.5 * (lo + hi);
      }
      if (!ok) continue;
      // Centroid of the polygon (shoelace formula) in the (e1, e2) plane.
      double area2 = 0.0, cx = 0.0, cy = 0.0;
      for (int k = 0; k < rays; ++k) {
        const double a0 = 6.283185307179586 * k / rays, a1 = 6.283185307179586 * (k + 1) / rays;
        const double r0 = radius[static_cast<std::size_t>(k)];
        const double r1 = radius[static_cast<std::size_t>((k + 1) % rays)];
        const double x0 = r0 * std::cos(a0), y0 = r0 * std::sin(a0);
        const double x1 = r1 * std::cos(a1), y1 = r1 * std::sin(a1);
        const double cross = x0 * y1 - x1 * y0;
        area2 += cross;
        cx += (x0 + x1) * cross;
        cy += (y0 + y1) * cross;
      }
      if (!(area2 > 1e-9)) continue;
      const glm::dvec3 moved = p + (cx / (3.0 * area2)) * e1 + (cy / (3.0 * area2)) * e2;
      if (inside(moved)) out[i] = moved;
    }
  });
  return out;
}

}  // namespace

std::vector<glm::dvec3> Centerline::positions() const {
  std::vector<glm::dvec3> out;
  out.reserve(points.size());
  for (const CenterlineNode& p : points) out.push_back(p.position);
  return out;
}

Centerline extract_centerline(const Volume& volume, const CenterlineOptions& options,
                              Timings* timings, CenterlineStats* stats) {
  validate(options);
  Stopwatch watch;
  const LumenMask mask = extract_lumen_mask(volume, options.lumen);
  if (timings) {
    timings->add("lumen mask", watch.seconds(),
                 concat(mask.lumen_voxels, " lumen voxels, ", mask.components.size(),
                        " inside-air components"));
  }
  return extract_centerline(mask, options, timings, stats);
}

Centerline extract_centerline(const LumenMask& mask, const CenterlineOptions& options,
                              Timings* timings, CenterlineStats* stats) {
  validate(options);
  if (mask.lumen_voxels == 0 || mask.voxels.empty()) {
    throw InvalidInput("centerline: the lumen mask is empty; expected at least one lumen voxel");
  }
  CHECK(mask.voxels.size() < static_cast<std::size_t>(kNone), "mask box too large: ", mask.voxels.size());
  CenterlineStats st;
  st.lumen_voxels = mask.lumen_voxels;
  st.air_components = mask.components.size();
  st.mask_dims = mask.dims;
  const glm::dvec3 spacing = mask.source.spacing;

  // Step 2: distance to the wall.
  Stopwatch watch;
  const DistanceField field(mask, distance_to_background_mm(mask.voxels, mask.dims, spacing));
  const LumenGraph graph = make_graph(mask, field);
  std::uint32_t deepest = kNone;  // node
  for (std::size_t i = 0; i < graph.depth.size(); ++i) {
    if (deepest == kNone || graph.depth[i] > graph.depth[deepest]) deepest = static_cast<std::uint32_t>(i);
  }
  CHECK(deepest != kNone, "no lumen voxel in a non-empty mask");
  st.max_distance_mm = graph.depth[deepest];
  if (timings) timings->add("distance transform", watch.seconds());

  // Step 3, first sweep: end A.
  watch.restart();
  const std::uint32_t a = far_end(dijkstra(graph, nullptr, deepest, kNone), graph, options.end_inset_mm);
  if (timings) timings->add("centerline end points", watch.seconds());

  // Step 3, second sweep (end B), and step 4, the wall-penalised tree from A, side by
  // side on two threads: B is the farthest node, so the tree would reach nearly every
  // node before it anyway.
  watch.restart();
  const double dmax = st.max_distance_mm;
  std::vector<double> weight(graph.depth.size());
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, weight.size(), 1 << 14), [&](const auto& r) {
    for (std::size_t i = r.begin(); i != r.end(); ++i) {
      weight[i] = std::pow((options.wall_epsilon_mm + dmax) / (options.wall_epsilon_mm + graph.depth[i]),
                           options.wall_power);
    }
  });
  ShortestPaths from_a, tree;
  tbb::parallel_invoke([&] { from_a = dijkstra(graph, nullptr, a, kNone); },
                       [&] { tree = dijkstra(graph, &weight, a, kNone); });
  const std::uint32_t b = far_end(from_a, graph, options.end_inset_mm);
  st.geodesic_length_mm = from_a.dist[b];
  st.end_a = mask.world_from_mask_voxel(glm::dvec3(voxel_of(mask, graph.box[a])));
  st.end_b = mask.world_from_mask_voxel(glm::dvec3(voxel_of(mask, graph.box[b])));
  std::vector<glm::dvec3> raw;
  CHECK(b == a || tree.previous[b] != kNone, "end point B not reached from A inside one component");
  for (std::uint32_t v = b; v != kNone; v = tree.previous[v]) {
    raw.push_back(mask.world_from_mask_voxel(glm::dvec3(voxel_of(mask, graph.box[v]))));
  }
  std::reverse(raw.begin(), raw.end());
  st.path_voxels = raw.size();
  if (timings) {
    timings->add("centerline path", watch.seconds(),
                 concat(raw.size(), " voxels, geodesic length ", st.geodesic_length_mm, " mm"));
  }

  // Steps 5 and 6.
  watch.restart();
  Centerline out;
  if (raw.size() == 1) {
    out.points.push_back({raw[0], graph.depth[a], 0.0});
  } else {
    std::vector<glm::dvec3> path = resample(raw, kFineStepMm);
    path = smooth_inside(path, kFineStepMm, options, mask, field, st.clamped_points);
    for (int it = 0; it < options.centering_iterations; ++it) {
      path = resample(path, kFineStepMm);
      path = center_cross_sections(path, kFineStepMm, options.centering_rays, mask, field, dmax);
      st.clamped_points = 0;
      path = smooth_inside(path, kFineStepMm, options, mask, field, st.clamped_points);
    }
    const std::vector<glm::dvec3> pts = resample(path, options.step_mm);
    const std::vector<double> s = cumulative_length(pts);
    out.points.resize(pts.size());
    for (std::size_t i = 0; i < pts.size(); ++i) {
      out.points[i].position = pts[i];
      out.points[i].arc_length_mm = s[i];
      out.points[i].radius_mm = field.sample(mask.mask_voxel_from_world(pts[i]));
    }
  }
  if (timings) {
    timings->add("centerline smoothing", watch.seconds(),
                 concat(out.points.size(), " points, ", out.length_mm(), " mm"));
  }
  if (stats) *stats = st;
  return out;
}

// ---------------------------------------------------------------------------------
// Deviation

namespace {

struct Projection {
  double distance = kInf;
  double arc_length = 0.0;
};

Projection project_polyline(std::span<const glm::dvec3> line, const std::vector<double>& arc,
                            const glm::dvec3& p) {
  Projection best;
  for (std::size_t i = 0; i + 1 < line.size(); ++i) {
    const glm::dvec3 ab = line[i + 1] - line[i];
    const double t = closest_segment_parameter(p, line[i], ab);
    const double d = glm::length(p - (line[i] + t * ab));
    if (d < best.distance) best = {d, arc[i] + t * (arc[i + 1] - arc[i])};
  }
  return best;
}

}  // namespace

PolylineDeviation centerline_deviation(std::span<const glm::dvec3> centerline,
                                       std::span<const glm::dvec3> reference, double end_margin_mm) {
  if (centerline.size() < 2 || reference.size() < 2) {
    throw InvalidInput(concat("centerline deviation: ", centerline.size(), " and ", reference.size(),
                              " points; expected at least 2 in each polyline"));
  }
  if (!(end_margin_mm >= 0.0)) {
    throw InvalidInput(concat("centerline deviation: end margin ", end_margin_mm, " mm; expected >= 0"));
  }
  const std::vector<glm::dvec3> c(centerline.begin(), centerline.end());
  const std::vector<glm::dvec3> r(reference.begin(), reference.end());
  const std::vector<double> cs = cumulative_length(c), rs = cumulative_length(r);
  const double length = rs.back();
  PolylineDeviation d;
  double sum = 0.0;
  for (const glm::dvec3& p : c) {
    const Projection q = project_polyline(r, rs, p);
    if (q.arc_length < end_margin_mm || q.arc_length > length - end_margin_mm) continue;
    ++d.counted_points;
    sum += q.distance * q.distance;
    d.max_to_reference = std::max(d.max_to_reference, q.distance);
  }
  d.rms_to_reference = d.counted_points ? std::sqrt(sum / static_cast<double>(d.counted_points)) : 0.0;
  sum = 0.0;
  for (std::size_t i = 0; i < r.size(); ++i) {
    if (rs[i] < end_margin_mm || rs[i] > length - end_margin_mm) continue;
    const Projection q = project_polyline(c, cs, r[i]);
    ++d.counted_reference_points;
    sum += q.distance * q.distance;
    d.max_to_centerline = std::max(d.max_to_centerline, q.distance);
  }
  d.rms_to_centerline = d.counted_reference_points
                            ? std::sqrt(sum / static_cast<double>(d.counted_reference_points))
                            : 0.0;
  return d;
}

// ---------------------------------------------------------------------------------
// JSON

}  // namespace colonray
