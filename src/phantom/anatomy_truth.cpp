// The truth of a laid-out anatomy (anatomy_truth in phantom_anatomy.h): centerline, folds,
// lesions with their measured tops, and the distractors.
#include "src/phantom/phantom_anatomy.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <optional>

#include "src/core/check.h"
#include "src/core/errors.h"
#include "src/core/random.h"
#include "src/phantom/phantom_shapes.h"

namespace colonray {

using namespace phantom_material;
using namespace phantom_shapes;

namespace {

// Signed distance-like value along the lumen boundary: > 0 in tissue, < 0 in the lumen.
double lumen_excess(const PhantomAnatomy& a, const glm::dvec3& p) {
  const CenterlineProjection proj = a.curve.project(p);
  const TubePoint tp = tube_point(a.curve, p, proj);
  return tp.d - lumen_radius(a, tp.s, tp.theta).radius_mm;
}

}  // namespace

PhantomTruth anatomy_truth(const PhantomAnatomy& a, const PhantomParams& params,
                           const VolumeGeometry& geometry) {
  PhantomTruth t;
  t.params = params;
  t.family = a.family_draws;
  if (a.family) {
    t.family["noise_sigma_hu"] = params.noise_sigma_hu;
    t.family["blur_sigma_mm"] = params.blur_sigma_mm;
  }
  t.geometry = geometry;
  const std::vector<CenterlineSample>& cs = a.curve.samples();
  for (std::size_t n = 0; n < cs.size(); n += 2) {
    t.centerline.push_back(
        {cs[n].position, cs[n].radius_mm, cs[n].arc_length_mm, cs[n].tangent, cs[n].frame_u});
  }
  if ((cs.size() - 1) % 2 != 0) {
    const CenterlineSample& c = cs.back();
    t.centerline.push_back({c.position, c.radius_mm, c.arc_length_mm, c.tangent, c.frame_u});
  }
  for (const FoldSpec& f : a.folds) {
    t.folds.push_back({f.s, f.height_mm, f.thickness_mm, f.full_ring() ? 360.0 : f.extent / kDeg,
                       f.full_ring() ? 0.0 : f.angle / kDeg});
  }
  for (const std::string& id : a.lesion_order) {
    LesionTruth l;
    l.id = id;
    const auto flat = std::find_if(a.flats.begin(), a.flats.end(),
                                   [&](const FlatLesionSpec& f) { return f.id == id; });
    if (flat != a.flats.end()) {
      l.kind = LesionKind::kFlat;
      wall_frame(a.curve, flat->s, flat->theta, l.wall_point, l.normal);
      // The top: where the normal from the wall point leaves the lesion (bisection on
      // the exact lumen boundary).
      double lo = 0.0, hi = flat->height_mm + 3.0;
      CHECK(lumen_excess(a, l.wall_point) > 0.0 &&
                lumen_excess(a, l.wall_point + hi * l.normal) < 0.0,
            "flat lesion ", id, " has no top along its normal");
      for (int it = 0; it < 60; ++it) {
        const double m = 0.5 * (lo + hi);
        (lumen_excess(a, l.wall_point + m * l.normal) > 0.0 ? lo : hi) = m;
      }
      l.height_mm = 0.5 * (lo + hi);
      l.center = l.wall_point + l.height_mm * l.normal;
      l.diameter_mm = 2.0 * flat->radius_mm;
      l.arc_length_mm = flat->s;
      l.angle_deg = flat->theta / kDeg;
      l.contrast = flat->contrast;
      l.contrast_hu = flat->contrast ? flat->film_hu : 0.0;
      l.contrast_thickness_mm = flat->contrast ? flat->film_thickness_mm : 0.0;
      l.family = flat->drawn;
    } else {
      const auto polyp = std::find_if(a.polyps.begin(), a.polyps.end(),
                                      [&](const PolypSpec& p) { return p.id == id; });
      CHECK(polyp != a.polyps.end(), "lesion ", id, " is in no list");
      l.kind = polyp->kind;
      l.center = polyp->head_center;
      l.wall_point = polyp->wall_point;
      l.normal = polyp->normal;
      l.diameter_mm = 2.0 * polyp->lateral_semi_axis_mm;
      l.height_mm = polyp->height_mm();
      l.arc_length_mm = polyp->s;
      l.angle_deg = polyp->theta / kDeg;
    }
    t.lesions.push_back(std::move(l));
  }
  for (const PoolSpec& p : a.pools) {
    DistractorTruth d;
    d.id = p.id;
    d.kind = DistractorKind::kContrastPool;
    d.center = p.center;
    d.size_mm = p.s_end - p.s_begin;
    d.hu = p.hu;
    d.arc_length_mm = p.s_center;
    // dot(gravity, p) = level with gravity = ±y: the plane y = ±level.
    d.fluid_level_y = p.level * a.gravity.y;
    d.depth_mm = p.depth_mm;
    d.family = p.drawn;
    t.distractors.push_back(std::move(d));
  }
  for (const BlobSpec& b : a.blobs) {
    DistractorTruth d;
    d.id = b.id;
    d.kind = b.kind;
    d.center = b.center;
    d.size_mm = 2.0 * b.radius_mm;
    d.hu = b.hu;
    d.arc_length_mm = b.s;
    d.family = b.drawn;
    t.distractors.push_back(std::move(d));
  }
  return t;
}

}  // namespace colonray
