// The phantom's anatomy as analytic shapes, and the HU model evaluated at a point.
//
// Internal to colonray_phantom (phantom.h is the public face): make_phantom lays out an
// anatomy from the parameters, then evaluates colon_hu at every voxel near the tube and
// body_hu elsewhere. Everything here is in world LPS millimetres and HU.
//
// Tube coordinates of a point p: s, the arc length of its closest centerline point c;
// d = |p - c|; θ, the angle of p - c in the centerline's rotation-minimising frame. The
// lumen is d < r_eff(s, θ): the smooth radius r(s) minus the haustral folds and the
// flat-lesion plateaus, so folds and lesions are wall tissue. Boundaries are blurred
// analytically: a boundary at signed distance x contributes through Φ(x/σ), the exact
// Gaussian blur of a planar edge, with the signed distance of an implicit surface
// f = r_eff - d taken to first order, f / |∇f|. Materials are composited in order,
// v = v + α (material - v): outside air and the body, fat, blood in the fat, the wall
// disc (its HU raised under flat lesions), polyps, and last the lumen (less the polyps)
// with its content: air, contrast film, pool below its level, stool.
#pragma once

#include <array>
#include <cstdint>
#include <map>
#include <span>
#include <string>
#include <vector>

#include <glm/glm.hpp>

#include "src/phantom/centerline_curve.h"
#include "src/phantom/phantom_params.h"
#include "src/phantom/phantom_truth.h"

namespace colonray {

// Nominal HU of the materials (before blur and noise) and fixed dimensions.
namespace phantom_material {
inline constexpr double kAirHu = -1000.0;
inline constexpr double kSoftTissueHu = 40.0;
inline constexpr double kFatHu = -100.0;
inline constexpr double kWallHu = 40.0;
inline constexpr double kPolypHu = 40.0;
inline constexpr double kFlatLesionRaiseHu = 20.0;  // a flat lesion's tissue over the wall's
inline constexpr double kWallThicknessMm = 3.0;
}  // namespace phantom_material

struct FoldSpec {
  double s = 0.0;             // crest arc length, mm
  double height_mm = 0.0;     // radius reduction at the crest
  double thickness_mm = 0.0;  // full width at half height along s
  double angle = 0.0;         // crescent centre, radians
  double extent = 0.0;        // angular extent at half height, radians; >= 2π: full ring
  bool full_ring() const;
  double support_mm() const { return 0.75 * thickness_mm; }  // zero beyond ±this from the crest
};

// A flat lesion: a plateau of radius reduction on the wall, raised tissue HU, and
// optionally a contrast film on its lumen side.
struct FlatLesionSpec {
  std::string id;
  double s = 0.0, theta = 0.0;
  double radius_mm = 0.0;       // plateau radius at half height (half the diameter)
  double edge_mm = 0.0;         // half width of the smooth rim
  double height_mm = 0.0;       // radius reduction on the plateau
  double wall_radius_mm = 0.0;  // r(s) at the centre: converts angle to wall distance
  double stretch = 1.0;         // 1 - ρ·κ at the centre: converts arc length to wall distance
  bool contrast = false;
  double film_hu = 0.0, film_thickness_mm = 0.0, film_radius_mm = 0.0, film_edge_mm = 0.0;
  std::map<std::string, double> drawn;  // family: every drawn parameter (truth "family")
  double support_mm() const { return radius_mm + edge_mm; }         // on the wall, mm
  double support_arc_mm() const { return support_mm() / stretch; }  // in arc length
};

// A polyp: an ellipsoidal head along the wall normal, on a stalk when pedunculated.
struct PolypSpec {
  std::string id;
  LesionKind kind = LesionKind::kPolypSessile;
  double s = 0.0, theta = 0.0;
  glm::dvec3 wall_point{0.0}, normal{0.0}, head_center{0.0};
  double lateral_semi_axis_mm = 0.0, normal_semi_axis_mm = 0.0;
  double stalk_length_mm = 0.0, stalk_radius_mm = 0.0;  // 0 for sessile
  double height_mm() const;                             // wall point to the top of the head
};

// A lumpy blob: stool (in the lumen) or blood (in the fat behind the wall).
struct BlobSpec {
  std::string id;
  DistractorKind kind = DistractorKind::kBlood;
  double s = 0.0, theta = 0.0;
  glm::dvec3 center{0.0};
  double radius_mm = 0.0;
  double hu = 0.0;
  std::array<glm::dvec3, 3> lump_direction{};
  std::array<double, 3> lump_amplitude{}, lump_frequency{}, lump_phase{};
  std::map<std::string, double> drawn;  // family: every drawn parameter
  double max_radius_mm() const;
};

// A contrast pool: lumen below a horizontal fluid level between two full-ring folds.
struct PoolSpec {
  std::string id;
  double s_begin = 0.0, s_end = 0.0;  // the crests of the folds that hold it
  double level = 0.0;                 // fluid where dot(gravity, p) > level
  double depth_mm = 0.0;              // deepest fluid, folds included
  double nominal_depth_mm = 0.0;  // the depth asked for (>= depth_mm), the same in either position
  double hu = 0.0;
  glm::dvec3 center{0.0};
  double s_center = 0.0;
  std::map<std::string, double> drawn;  // family: every drawn parameter
};

struct PhantomAnatomy {
  PhantomSize size = PhantomSize::kDefault;
  std::uint64_t seed = 1;
  PatientPosition position = PatientPosition::kSupine;
  bool family = false;
  std::map<std::string, double> family_draws;  // scan-level draws of the family
  glm::dvec3 gravity{0.0, 1.0, 0.0};
  CenterlineCurve curve;
  double radius_lo_mm = 0.0, radius_hi_mm = 0.0;  // the size's radius range
  double fat_mm = 0.0;                            // fat layer outside the wall
  glm::dvec2 body_semi_axes_mm{0.0};              // elliptical body cylinder along z
  std::vector<FoldSpec> folds;                    // by s
  std::vector<FlatLesionSpec> flats;              // by s
  std::vector<PolypSpec> polyps;
  std::vector<BlobSpec> blobs;
  std::vector<PoolSpec> pools;
  std::vector<std::string> lesion_order;  // lesion ids in truth order (hero first)
  double max_fold_support_mm = 0.0, max_flat_support_mm = 0.0;  // in arc length
};

// Lays out the anatomy of a size for a seed; the position moves only the pool and the
// stool. Deterministic. Throws InternalError if a layout invariant fails (lumen inside
// the body and the field of view, parts of the tube apart, counts met).
// With `family` the seed also draws the family's ranges (phantom_params.h); the films
// are sized for `blur_sigma_mm` (the family's blur) so their apparent peak is the drawn one.
PhantomAnatomy make_phantom_anatomy(PhantomSize size, std::uint64_t seed, PatientPosition position,
                                    bool family = false, double blur_sigma_mm = 0.6);

// Tube coordinates of p from its closest centerline point.
struct TubePoint {
  double s = 0.0, d = 0.0, theta = 0.0;
  double metric = 1.0;        // |∇s| = 1 / (1 - (p - c)·κ)
  double radius_mm = 0.0;     // r(s)
  double radius_slope = 0.0;  // dr/ds
};
TubePoint tube_point(const CenterlineCurve& curve, const glm::dvec3& p,
                     const CenterlineProjection& proj);

// r_eff(s, θ) with its partial derivatives (folds and flat lesions included).
struct LumenRadius {
  double radius_mm = 0.0, d_ds = 0.0, d_dtheta = 0.0;
};
LumenRadius lumen_radius(const PhantomAnatomy& anatomy, double s, double theta);
// The same from the centerline's r(s) and dr/ds at s (as in a TubePoint).
LumenRadius lumen_radius(const PhantomAnatomy& anatomy, double s, double theta, double radius_mm,
                         double radius_slope);

// Beyond this distance from the centerline every point is plain body tissue (all
// colon boundaries contribute less than Φ(-6)), for blur sigma `sigma_mm`.
double anatomy_reach_mm(const PhantomAnatomy& anatomy, double sigma_mm);

// Bounding spheres of the local items (polyps first, then blobs), enlarged by 6σ.
struct ItemBounds {
  glm::dvec3 center{0.0};
  double radius_mm = 0.0;
};
std::vector<ItemBounds> anatomy_item_bounds(const PhantomAnatomy& anatomy, double sigma_mm);

// The body alone: outside air, blurred elliptical cylinder of soft tissue.
double body_hu(const PhantomAnatomy& anatomy, const glm::dvec3& p, double sigma_mm);
// Everything at p, given its tube coordinates, the local items (indices into
// anatomy_item_bounds) whose bounds may contain p and body_hu at p; nominal HU,
// blurred, without noise.
double colon_hu(const PhantomAnatomy& anatomy, const glm::dvec3& p, const TubePoint& tube,
                std::span<const std::uint32_t> items, double sigma_mm, double body);
// colon_hu by brute force (closest point over the whole centerline, all items); for
// truth and checks, not for volumes.
double anatomy_hu(const PhantomAnatomy& anatomy, const glm::dvec3& p, double sigma_mm);

// The truth of an anatomy for the params and geometry it is rendered with.
PhantomTruth anatomy_truth(const PhantomAnatomy& anatomy, const PhantomParams& params,
                           const VolumeGeometry& geometry);

// Φ(x / σ), the standard normal CDF; a step (0.5 at 0) when σ = 0.
double blurred_step(double x, double sigma_mm);

}  // namespace colonray
