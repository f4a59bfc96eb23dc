// Pass 1 of the phantom: the anatomy laid out as analytic shapes (make_phantom_anatomy).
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

constexpr double kCenterlineStepMm = 0.5;
// Folds keep this far from the blind ends (their support and the caps).
constexpr double kFoldEndMarginMm = 10.0;
// Folds on either side of the hero lesion, in arc length.
constexpr double kHeroFoldOffsetMm = 11.0;
// Lesions and stool sit where the wall is squeezed (the inner side of a bend) or
// stretched (the outer side) by at most these factors, so footprints stay nearly round.
constexpr double kMinStretch = 0.65;
constexpr double kMaxStretch = 1.5;
// The blur and noise the film of a flat lesion is tuned for (the defaults), and the
// voxel volume of the default spacing, mm³.
constexpr double kTuneBlurMm = 0.6;
constexpr double kTuneNoiseHu = 20.0;
constexpr double kTuneVoxelMm3 = 0.7 * 0.7 * 1.0;
constexpr double kClusterThresholdHu = 100.0;

// Independent random streams: Rng(seed, stream, index).
enum Stream : std::uint64_t {
  kStreamKnots = 0x1001,
  kStreamFolds = 0x1002,
  kStreamPools = 0x1003,
  kStreamItemShape = 0x1004,
  kStreamPlacement = 0x1005,
  kStreamFamily = 0x1006,  // the family's scan-level draws
};

// Ranges of the phantom family (docs/volume-input.md lists them).
namespace family {
constexpr double kRadiusOffsetMm = 3.0;                  // knot radii ± this
constexpr double kFoldSpacingLo = 0.7, kFoldSpacingHi = 1.4;  // times 15-25 mm
constexpr double kFoldHeightLo = 0.6, kFoldHeightHi = 1.3;    // times 3-8 mm
constexpr double kFilmThicknessLo = 0.4, kFilmThicknessHi = 1.6;  // mm
constexpr double kFilmVolumeLo = 15.0, kFilmVolumeHi = 250.0;     // mm³
constexpr double kFilmPeakLo = 150.0, kFilmPeakHi = 500.0;        // apparent HU
constexpr double kFlatHeightLo = 1.0, kFlatHeightHi = 4.0;        // mm
constexpr double kFlatDiameterLo = 6.0, kFlatDiameterHi = 30.0;   // mm
constexpr double kHeroDiameterHi = 10.0;  // the hero sits between folds 22 mm apart
constexpr double kStoolDiameterLo = 3.0, kStoolDiameterHi = 10.0;  // tagged, mm
constexpr double kStoolHuLo = 150.0, kStoolHuHi = 800.0;
constexpr double kPoolHuLo = 150.0, kPoolHuHi = 550.0;
constexpr double kPoolDepthLo = 1.5, kPoolDepthHi = 6.0;  // mm
}  // namespace family

// ---------------------------------------------------------------------------------
// Per-size anatomy.

struct SizeSpec {
  std::vector<CenterlineKnot> knots;
  // Knots [0, fixed) are never perturbed (the hero's limb), nor is the last one (the
  // blind end keeps its distance to the volume border).
  std::size_t fixed_knots = 0;
  double knot_jitter_mm = 0.0;
  double radius_jitter_mm = 0.0;
  double radius_lo = 0.0, radius_hi = 0.0;
  double fat_mm = 0.0;
  glm::dvec2 body{0.0};
  double hero_s = 0.0;
  glm::dvec3 hero_facing{0.0};  // world direction from the centerline to the hero's wall
  bool hero_gap_exclusive = false;
  int sessile = 0, pedunculated = 0, flat_film = 0, flat_plain = 0;
  int pools = 0, stool_tagged = 0, stool_untagged = 0, blood = 0;
  double pool_depth_mm = 0.0;
  double polyp_diameter_lo = 0.0, polyp_diameter_hi = 0.0;
};

SizeSpec size_spec(PhantomSize size) {
  SizeSpec s;
  auto knot = [](double x, double y, double z, double r) { return CenterlineKnot{{x, y, z}, r}; };
  switch (size) {
    case PhantomSize::kSmall:
      // One gently curving S segment along z (field of view 89.6 x 89.6 x 110 mm).
      s.knots = {knot(0, 0, -34, 15.5), knot(-2.6, 0.7, -23, 17.5), knot(-3.2, 1.3, -11, 20.0),
                 knot(0, 1.5, 0, 21.5), knot(3.2, 1.3, 11, 21.0),   knot(2.6, 0.7, 23, 18.5),
                 knot(0, 0, 34, 15.5)};
      s.fixed_knots = 5;
      s.knot_jitter_mm = 1.0;
      s.radius_jitter_mm = 1.0;
      s.radius_lo = 15.0;
      s.radius_hi = 22.0;
      s.fat_mm = 5.0;
      s.body = {42.0, 38.0};
      s.hero_s = 27.0;
      s.hero_facing = {-1.0, 0.0, 0.0};
      s.hero_gap_exclusive = false;
      s.sessile = 1, s.pedunculated = 1, s.flat_film = 0, s.flat_plain = 1;
      s.pools = 1, s.stool_tagged = 1, s.stool_untagged = 1, s.blood = 1;
      s.pool_depth_mm = 3.5;
      s.polyp_diameter_lo = 6.0, s.polyp_diameter_hi = 8.0;
      break;
    case PhantomSize::kDefault:
      // An inverted U: ascending limb on the patient's right (-x) from a blind end,
      // transverse bowing anteriorly (-y), descending on the left (+x).
      s.knots = {knot(-42, 8, -66, 21.0), knot(-43, 8, -45, 23.0), knot(-44, 6, -15, 24.5),
                 knot(-43, 2, 12, 23.0),  knot(-36, -6, 40, 21.0), knot(-18, -14, 58, 20.0),
                 knot(6, -18, 62, 19.0),  knot(28, -12, 52, 18.0), knot(42, -2, 30, 17.5),
                 knot(44, 4, 0, 16.5),    knot(43, 6, -30, 16.0),  knot(42, 6, -62, 15.5)};
      s.fixed_knots = 5;
      s.knot_jitter_mm = 3.0;
      s.radius_jitter_mm = 1.5;
      s.radius_lo = 15.0;
      s.radius_hi = 25.0;
      s.fat_mm = 7.0;
      s.body = {82.0, 72.0};
      s.hero_s = 40.0;
      s.hero_facing = {-1.0, 0.0, 0.0};
      s.hero_gap_exclusive = true;
      s.sessile = 3, s.pedunculated = 3, s.flat_film = 2, s.flat_plain = 2;
      s.pools = 1, s.stool_tagged = 3, s.stool_untagged = 2, s.blood = 4;
      s.pool_depth_mm = 5.0;
      s.polyp_diameter_lo = 4.0, s.polyp_diameter_hi = 10.0;
      break;
    case PhantomSize::kFull:
      // A colon frame: cecum (blind end) low on the right, ascending (-x), hepatic
      // flexure, transverse sagging anteriorly, splenic flexure (higher), descending
      // (+x), sigmoid loop anteriorly, rectum posterior in the midline (blind end).
      s.knots = {knot(-105, 14, -100, 28.0), knot(-108, 14, -78, 30.0), knot(-112, 12, -45, 28.0),
                 knot(-112, 9, -5, 27.0),    knot(-110, 5, 40, 25.0),   knot(-104, -4, 82, 24.0),
                 knot(-80, -20, 108, 23.0),  knot(-42, -42, 110, 22.0), knot(0, -55, 92, 21.0),
                 knot(40, -45, 112, 21.0),   knot(78, -28, 132, 21.0),  knot(106, -10, 118, 20.0),
                 knot(116, 6, 88, 19.0),     knot(116, 14, 40, 18.0),   knot(113, 15, -20, 17.0),
                 knot(104, 8, -72, 16.0),    knot(78, -16, -106, 15.0), knot(40, -36, -112, 15.5),
                 knot(4, -30, -104, 16.5),   knot(-14, 0, -116, 20.0),  knot(-8, 30, -142, 23.0),
                 knot(0, 42, -172, 22.0)};
      s.fixed_knots = 5;
      s.knot_jitter_mm = 3.0;
      s.radius_jitter_mm = 1.5;
      s.radius_lo = 15.0;
      s.radius_hi = 30.0;
      s.fat_mm = 10.0;
      s.body = {165.0, 143.0};
      s.hero_s = 70.0;
      s.hero_facing = {-1.0, 0.0, 0.0};
      s.hero_gap_exclusive = true;
      // About 2.8 times the default's arc length, so about 2.8 times its contents.
      s.sessile = 10, s.pedunculated = 7, s.flat_film = 8, s.flat_plain = 5;
      s.pools = 3, s.stool_tagged = 9, s.stool_untagged = 6, s.blood = 11;
      s.pool_depth_mm = 5.5;
      s.polyp_diameter_lo = 4.0, s.polyp_diameter_hi = 10.0;
      break;
  }
  return s;
}

// ---------------------------------------------------------------------------------
// Film tuning.

// Nominal HU at height x above the plateau of a film-covered flat lesion (x < 0 lies in
// the lesion), composited exactly as colon_hu does on a flat wall.
double film_profile_hu(double x, double film_hu, double thickness, double sigma) {
  const double tissue = kWallHu + kFlatLesionRaiseHu;
  const double lumen = blurred_step(x, sigma);
  const double content = mix(kAirHu, film_hu, blurred_step(thickness - x, sigma));
  return mix(tissue, content, lumen);
}

double film_peak_hu(double film_hu, double thickness, double blur_mm) {
  double peak = -std::numeric_limits<double>::infinity();
  for (double x = -1.0; x <= thickness + 1.0; x += 0.005) {
    peak = std::max(peak, film_profile_hu(x, film_hu, thickness, blur_mm));
  }
  return peak;
}

// The film HU that gives a nominal (noise-free) peak of `peak_hu` after a blur of
// `blur_mm`, searched in [lo, hi]. A thin film under a wide blur needs a high nominal
// value for the same apparent peak: the family searches up to 20 000 HU.
double film_hu_for_peak(double peak_hu, double thickness, double blur_mm = kTuneBlurMm,
                        double lo = 200.0, double hi = 900.0) {
  for (int it = 0; it < 60; ++it) {
    const double m = 0.5 * (lo + hi);
    (film_peak_hu(m, thickness, blur_mm) < peak_hu ? lo : hi) = m;
  }
  return 0.5 * (lo + hi);
}

// Expected thickness (mm) of the layer of voxels above the cluster threshold across a
// film, with the default blur and noise: ∫ P(value + noise > 100 HU) dx.
double film_cluster_thickness_mm(double film_hu, double thickness) {
  double sum = 0.0;
  const double dx = 0.005;
  for (double x = -1.5; x <= thickness + 1.5; x += dx) {
    const double v = film_profile_hu(x, film_hu, thickness, kTuneBlurMm);
    sum += blurred_step(v - kClusterThresholdHu, kTuneNoiseHu) * dx;
  }
  return sum;
}

// Wall distance per unit arc length on the wall at (s, θ): 1 - ρ·κ, ρ = r e(θ).
double wall_stretch(const CenterlineCurve& curve, double s, double theta) {
  const CenterlineSample c = curve.at(s);
  const glm::dvec3 e = std::cos(theta) * c.frame_u + std::sin(theta) * c.frame_v;
  return std::max(1.0 - c.radius_mm * glm::dot(e, c.curvature), 0.1);
}


// ---------------------------------------------------------------------------------
// Layout.

class LayoutBuilder {
 public:
  LayoutBuilder(PhantomSize size, std::uint64_t seed, PatientPosition position, bool family,
                double blur_sigma_mm)
      : spec_(size_spec(size)), seed_(seed), blur_mm_(blur_sigma_mm) {
    a_.size = size;
    a_.seed = seed;
    a_.position = position;
    a_.family = family;
    a_.gravity = gravity_direction(position);
    a_.radius_lo_mm = spec_.radius_lo;
    a_.radius_hi_mm = spec_.radius_hi;
    a_.fat_mm = spec_.fat_mm;
    a_.body_semi_axes_mm = spec_.body;
    if (family) draw_family();
  }

  // The family's scan-level draws and its item counts: more films and distractors in the
  // size window than the built-in phantom, and plain lesions beside the pools.
  void draw_family() {
    Rng rng(seed_, kStreamFamily, 0);
    radius_offset_mm_ = rng.uniform(-family::kRadiusOffsetMm, family::kRadiusOffsetMm);
    fold_spacing_scale_ = rng.uniform(family::kFoldSpacingLo, family::kFoldSpacingHi);
    fold_height_scale_ = rng.uniform(family::kFoldHeightLo, family::kFoldHeightHi);
    a_.family_draws = {{"radius_offset_mm", radius_offset_mm_},
                       {"fold_spacing_scale", fold_spacing_scale_},
                       {"fold_height_scale", fold_height_scale_},
                       {"film_blur_sigma_mm", blur_mm_}};
    switch (a_.size) {
      case PhantomSize::kSmall:
        spec_.flat_film = 1, spec_.flat_plain = 1, spec_.stool_tagged = 2;
        spec_.stool_untagged = 0, spec_.pools = 1;
        break;
      case PhantomSize::kDefault:
        spec_.flat_film = 4, spec_.flat_plain = 3, spec_.stool_tagged = 4;
        spec_.stool_untagged = 2, spec_.pools = 2;
        break;
      case PhantomSize::kFull:
        spec_.flat_film = 10, spec_.flat_plain = 6, spec_.stool_tagged = 10;
        spec_.stool_untagged = 6, spec_.pools = 3;
        break;
    }
  }

  PhantomAnatomy build() {
    make_centerline();
    make_folds();
    make_pools();
    place_items();
    finish();
    return std::move(a_);
  }

 private:
  double length() const { return a_.curve.length_mm(); }
  double radius_at(double s) const { return a_.curve.at(s).radius_mm; }

  // The seed perturbs the knots; should a perturbation break a layout invariant (a bend
  // too sharp, say), it is halved until it does not (the tables themselves satisfy every
  // invariant), so every seed gives a valid anatomy.
  void make_centerline() {
    for (double scale : {1.0, 0.5, 0.25, 0.0}) {
      std::vector<CenterlineKnot> knots = spec_.knots;
      for (std::size_t n = spec_.fixed_knots; n + 1 < knots.size(); ++n) {
        Rng rng(seed_, kStreamKnots, n);
        for (int c = 0; c < 3; ++c) {
          knots[n].position[c] += scale * spec_.knot_jitter_mm * rng.uniform(-1.0, 1.0);
        }
        knots[n].radius_mm =
            std::clamp(knots[n].radius_mm + scale * spec_.radius_jitter_mm * rng.uniform(-1.0, 1.0) +
                           scale * radius_offset_mm_,
                       spec_.radius_lo + 0.25, spec_.radius_hi - 0.25);
      }
      // Angle 0 of the frame starts out posterior (+y).
      a_.curve = CenterlineCurve(knots, kCenterlineStepMm, glm::dvec3(0.0, 1.0, 0.0));
      const std::string problem = centerline_problem();
      if (problem.empty()) return;
      CHECK(scale > 0.0, "the unperturbed centerline of size ", phantom_size_name(a_.size),
            " is invalid: ", problem);
    }
  }

  // Layout invariants of the centerline; empty when all hold.
  std::string centerline_problem() const {
    const std::vector<CenterlineSample>& cs = a_.curve.samples();
    const glm::dvec3 half_fov = 0.5 * phantom_field_of_view_mm(a_.size);
    for (const CenterlineSample& c : cs) {
      if (c.radius_mm < spec_.radius_lo - 1e-9 || c.radius_mm > spec_.radius_hi + 1e-9) {
        return concat("radius ", c.radius_mm, " at s = ", c.arc_length_mm);
      }
      // The tube with wall and fat, plus 2 mm, inside the body ellipse.
      const double outer = c.radius_mm + kWallThicknessMm + a_.fat_mm + 2.0;
      const double ax = a_.body_semi_axes_mm.x - outer, ay = a_.body_semi_axes_mm.y - outer;
      if (ax <= 0.0 || ay <= 0.0 || std::hypot(c.position.x / ax, c.position.y / ay) > 1.0) {
        return concat("the tube leaves the body at s = ", c.arc_length_mm);
      }
      // The lumen (and its blurred edge) stays clear of the volume's z faces.
      if (std::abs(c.position.z) + c.radius_mm + 4.0 > half_fov.z) {
        return concat("the lumen reaches the volume border at s = ", c.arc_length_mm);
      }
      // Bends gentler than the wall: the lumen and wall surfaces have no crease.
      if (glm::length(c.curvature) * (c.radius_mm + kWallThicknessMm) >= 0.95) {
        return concat("bend too sharp at s = ", c.arc_length_mm, ": radius of curvature ",
                      1.0 / glm::length(c.curvature));
      }
    }
    // Distinct parts of the tube keep their walls apart.
    for (std::size_t i = 0; i < cs.size(); i += 2) {
      for (std::size_t j = i + 1; j < cs.size(); j += 2) {
        const double gap = cs[i].radius_mm + cs[j].radius_mm + 2.0 * kWallThicknessMm;
        if (cs[j].arc_length_mm - cs[i].arc_length_mm < 1.6 * gap + 10.0) continue;
        const double dist = glm::length(cs[i].position - cs[j].position);
        if (dist < gap + 2.0) {
          return concat("parts of the tube touch: s = ", cs[i].arc_length_mm, " and ",
                        cs[j].arc_length_mm, " are ", dist, " mm apart");
        }
      }
    }
    return {};
  }

  FoldSpec random_fold(double s, Rng& rng) const {
    FoldSpec f;
    f.s = s;
    f.height_mm = rng.uniform(3.0, std::min(8.0, 0.35 * radius_at(s)));
    if (a_.family) f.height_mm = std::min(f.height_mm * fold_height_scale_, 0.4 * radius_at(s));
    f.thickness_mm = rng.uniform(3.0, 5.0);
    if (rng.uniform() < 0.35) {
      f.extent = kTwoPi;
      f.angle = 0.0;
    } else {
      f.extent = rng.uniform(120.0, 240.0) * kDeg;
      f.angle = rng.uniform(-std::numbers::pi, std::numbers::pi);
    }
    return f;
  }

  void make_folds() {
    const double hs = spec_.hero_s;
    FoldSpec hero_fold;
    hero_fold.height_mm = 6.0;
    hero_fold.thickness_mm = 4.0;
    hero_fold.extent = kTwoPi;
    hero_fold.s = hs - kHeroFoldOffsetMm;
    a_.folds.push_back(hero_fold);
    hero_fold.s = hs + kHeroFoldOffsetMm;
    a_.folds.push_back(hero_fold);
    hero_folds_ = {hs - kHeroFoldOffsetMm, hs + kHeroFoldOffsetMm};
    // Outwards from the hero, every 15-25 mm of arc length.
    double s = hs - kHeroFoldOffsetMm;
    for (std::uint64_t k = 0;; ++k) {
      Rng rng(seed_, kStreamFolds, 1000 + k);
      s -= fold_spacing_scale_ * rng.uniform(15.0, 25.0);
      if (s < kFoldEndMarginMm) break;
      a_.folds.push_back(random_fold(s, rng));
    }
    s = hs + kHeroFoldOffsetMm;
    for (std::uint64_t k = 0;; ++k) {
      Rng rng(seed_, kStreamFolds, 2000 + k);
      const double room = length() - kFoldEndMarginMm - s;
      if (room < 15.0) break;
      s += a_.family ? std::min(fold_spacing_scale_ * rng.uniform(15.0, 25.0), room)
                     : rng.uniform(15.0, std::min(25.0, room));
      a_.folds.push_back(random_fold(s, rng));
    }
    std::sort(a_.folds.begin(), a_.folds.end(),
              [](const FoldSpec& x, const FoldSpec& y) { return x.s < y.s; });
    for (const FoldSpec& f : a_.folds)
      a_.max_fold_support_mm = std::max(a_.max_fold_support_mm, f.support_mm());
  }

  bool is_hero_fold(std::size_t f) const {
    return a_.folds[f].s == hero_folds_[0] || a_.folds[f].s == hero_folds_[1];
  }

  // The bottom of the lumen at a centerline sample (the wall point of `radius` farthest
  // along gravity), as a coordinate along gravity.
  double lowest_wall(const CenterlineSample& c, double radius) const {
    const glm::dvec3 g_perp = a_.gravity - glm::dot(a_.gravity, c.tangent) * c.tangent;
    return glm::dot(a_.gravity, c.position) + radius * glm::length(g_perp);
  }

  void make_pools() {
    const double depth_base = spec_.pool_depth_mm;
    // Candidate gaps between consecutive folds: not the hero's; a gap next to a hero
    // fold only if that fold is high enough to hold the fluid.
    std::vector<std::size_t> gaps;
    for (std::size_t f = 0; f + 1 < a_.folds.size(); ++f) {
      const bool hero_gap = is_hero_fold(f) && is_hero_fold(f + 1);
      if (hero_gap) continue;
      const bool touches_hero = is_hero_fold(f) || is_hero_fold(f + 1);
      if (touches_hero && 6.0 < depth_base + 0.5 + 1.5) continue;
      gaps.push_back(f);
    }
    CHECK(static_cast<int>(gaps.size()) >= spec_.pools, "room for ", spec_.pools, " pools in ",
          gaps.size(), " gaps");
    // How far a gap's centerline tilts towards gravity (|T·y|, 0 when level).
    auto tilt = [&](std::size_t f) {
      double t = 0.0;
      for (const CenterlineSample& c : a_.curve.samples()) {
        if (c.arc_length_mm >= a_.folds[f].s && c.arc_length_mm <= a_.folds[f + 1].s) {
          t = std::max(t, std::abs(c.tangent.y));
        }
      }
      return t;
    };
    std::vector<std::size_t> chosen;
    for (int p = 0; p < spec_.pools; ++p) {
      // One pool in each of `pools` equal stretches of the candidates, in a gap that is
      // nearly level if there is one.
      const std::size_t lo =
          gaps.size() * static_cast<std::size_t>(p) / static_cast<std::size_t>(spec_.pools);
      const std::size_t hi =
          gaps.size() * static_cast<std::size_t>(p + 1) / static_cast<std::size_t>(spec_.pools);
      std::vector<std::size_t> options, level_options;
      for (std::size_t g = lo; g < hi; ++g) {
        bool adjacent = false;
        for (std::size_t c : chosen)
          adjacent |= gaps[g] + 1 == c || c + 1 == gaps[g] || c == gaps[g];
        if (adjacent) continue;
        options.push_back(gaps[g]);
        if (tilt(gaps[g]) < 0.35) level_options.push_back(gaps[g]);
      }
      if (!level_options.empty()) options = level_options;
      CHECK(!options.empty(), "no gap for pool ", p);
      Rng rng(seed_, kStreamPools, static_cast<std::uint64_t>(p));
      const std::size_t pick = options[std::min(
          options.size() - 1,
          static_cast<std::size_t>(rng.uniform() * static_cast<double>(options.size())))];
      chosen.push_back(pick);

      PoolSpec pool;
      pool.id = concat("pool-", p + 1);
      double depth = depth_base + rng.uniform(-0.5, 0.5);
      pool.hu = rng.uniform(470.0, 530.0);
      if (a_.family) {
        // A hero fold (6 mm) holds at most 4 mm of fluid with the 2 mm margin above.
        const bool hero_side = is_hero_fold(pick) || is_hero_fold(pick + 1);
        depth = rng.uniform(family::kPoolDepthLo, hero_side ? 4.0 : family::kPoolDepthHi);
        pool.hu = rng.uniform(family::kPoolHuLo, family::kPoolHuHi);
        pool.drawn = {{"depth_mm", depth}, {"hu", pool.hu}};
      }
      pool.nominal_depth_mm = depth;
      // The folds that hold it become full rings, high enough along gravity in either
      // position (a fold on a tilted stretch drops less than its height along gravity).
      for (std::size_t f : {pick, pick + 1}) {
        FoldSpec& fold = a_.folds[f];
        if (is_hero_fold(f)) continue;
        const CenterlineSample c = a_.curve.at(fold.s);
        const double along_gravity = std::sqrt(std::max(1.0 - c.tangent.y * c.tangent.y, 0.05));
        fold.extent = kTwoPi;
        fold.angle = 0.0;
        fold.height_mm = std::min(
            {std::max(fold.height_mm, (depth + 1.5) / along_gravity), 8.0, 0.45 * c.radius_mm});
      }
      pool.s_begin = a_.folds[pick].s;
      pool.s_end = a_.folds[pick + 1].s;
      // Fluid level: `depth` above the lowest wall point of the stretch, and at least
      // 1 mm below the crests of both folds, so it never spills.
      double lowest = -std::numeric_limits<double>::infinity();
      for (const CenterlineSample& c : a_.curve.samples()) {
        if (c.arc_length_mm < pool.s_begin || c.arc_length_mm > pool.s_end) continue;
        lowest = std::max(lowest, lowest_wall(c, c.radius_mm));
      }
      pool.level = lowest - depth;
      for (std::size_t f : {pick, pick + 1}) {
        const CenterlineSample c = a_.curve.at(a_.folds[f].s);
        pool.level =
            std::max(pool.level, lowest_wall(c, c.radius_mm - a_.folds[f].height_mm) + 1.0);
      }
      // The centre: half way down the deepest fluid, folds included.
      pool.depth_mm = 0.0;
      for (const CenterlineSample& c : a_.curve.samples()) {
        if (c.arc_length_mm < pool.s_begin || c.arc_length_mm > pool.s_end) continue;
        const glm::dvec3 g_perp = a_.gravity - glm::dot(a_.gravity, c.tangent) * c.tangent;
        const double g_len = glm::length(g_perp);
        const double theta = std::atan2(glm::dot(g_perp, c.frame_v), glm::dot(g_perp, c.frame_u));
        const double r_eff = lumen_radius(a_, c.arc_length_mm, theta).radius_mm;
        const double local = glm::dot(a_.gravity, c.position) + r_eff * g_len - pool.level;
        if (local <= pool.depth_mm) continue;
        pool.depth_mm = local;
        pool.s_center = c.arc_length_mm;
        const double up = (pool.level + 0.5 * local - glm::dot(a_.gravity, c.position)) / g_len;
        pool.center = c.position + up * (g_perp / g_len);
      }
      // The family may draw a pool its folds cannot hold at that depth: it stays shallower
      // (the truth records the depth built).
      CHECK(pool.depth_mm >= (a_.family ? 0.1 : 0.5 * depth), "pool ", pool.id, " is only ", pool.depth_mm,
            " mm deep");
      a_.pools.push_back(pool);
    }
    std::sort(a_.pools.begin(), a_.pools.end(),
              [](const PoolSpec& x, const PoolSpec& y) { return x.s_begin < y.s_begin; });
  }

  // -- placement of lesions and blobs on the wall ------------------------------------

  struct Footprint {
    double s, theta, radius;
  };

  // Wall distance per unit of arc length at (s, θ): 1 - ρ·κ with ρ = r e(θ), smaller on
  // the inner side of a bend (see wall_stretch).
  double stretch(double s, double theta) const { return wall_stretch(a_.curve, s, theta); }
  // Distance of two points on the wall, mm (locally flat approximation).
  double wall_distance(double s1, double t1, double s2, double t2) const {
    const double r = 0.5 * (radius_at(s1) + radius_at(s2));
    const double m = 0.5 * (stretch(s1, t1) + stretch(s2, t2));
    return std::hypot(m * (s1 - s2), r * wrap_angle(t1 - t2));
  }
  bool clear_of(const std::vector<Footprint>& list, double s, double theta, double radius,
                double margin) const {
    for (const Footprint& f : list) {
      if (std::abs(f.s - s) > (f.radius + radius + margin) / kMinStretch) continue;
      if (wall_distance(f.s, f.theta, s, theta) < f.radius + radius + margin) return false;
    }
    return true;
  }
  // Folds are rings in arc length: a footprint of `radius` mm on the wall spans
  // radius / stretch of arc length.
  bool clear_of_folds(double s, double theta, double radius) const {
    const double m = stretch(s, theta);
    for (const FoldSpec& f : a_.folds)
      if (std::abs(s - f.s) < f.support_mm() + (radius + 0.5) / m) return false;
    return true;
  }
  bool clear_of_pools(double s, double radius) const {
    for (const PoolSpec& p : a_.pools)
      if (s > p.s_begin - radius - 1.0 && s < p.s_end + radius + 1.0) return false;
    return true;
  }
  // A lesion may share a pool's stretch if it stays clear of the fluid in both
  // positions: away from both dependent sides by more than the wetted angle (of the
  // nominal depth, which does not depend on the position).
  bool clear_of_fluid(double s, double theta, double radius) const {
    for (const PoolSpec& p : a_.pools) {
      if (s <= p.s_begin - radius - 1.0 || s >= p.s_end + radius + 1.0) continue;
      const double r = radius_at(s);
      const double wet = std::acos(std::clamp(1.0 - (p.nominal_depth_mm + 1.5) / r, -1.0, 1.0));
      for (const glm::dvec3 g : {glm::dvec3(0, 1, 0), glm::dvec3(0, -1, 0)}) {
        if (std::abs(wrap_angle(theta - dependent_angle(s, g))) * r < wet * r + radius + 1.0)
          return false;
      }
    }
    return true;
  }
  bool in_hero_gap(double s) const { return s > hero_folds_[0] && s < hero_folds_[1]; }

  // Angle of the dependent wall at s for a gravity direction.
  double dependent_angle(double s, const glm::dvec3& g) const {
    const CenterlineSample c = a_.curve.at(s);
    const glm::dvec3 gp = g - glm::dot(g, c.tangent) * c.tangent;
    return std::atan2(glm::dot(gp, c.frame_v), glm::dot(gp, c.frame_u));
  }

  enum class Slot { kLesion, kStool, kBlood };

  bool fits(Slot slot, double s, double theta, double radius) const {
    if (s < radius + 4.0 || s > length() - radius - 4.0) return false;
    if (slot == Slot::kBlood) {
      return clear_of(lesion_fp_, s, theta, radius, 1.5) &&
             clear_of(blood_fp_, s, theta, radius, 1.5);
    }
    if (spec_.hero_gap_exclusive && in_hero_gap(s)) return false;
    if (slot == Slot::kLesion) {
      // Lesions keep off the inner side of sharp bends, where the wall is squeezed.
      const double m = stretch(s, theta);
      return m >= kMinStretch && m <= kMaxStretch && clear_of_folds(s, theta, radius) &&
             clear_of_fluid(s, theta, radius) && clear_of(lumen_fp_, s, theta, radius, 1.5);
    }
    if (!clear_of_pools(s, radius)) return false;
    // Stool: free where it rests in either position; it may lean on a fold's flank.
    for (const glm::dvec3 g : {glm::dvec3(0, 1, 0), glm::dvec3(0, -1, 0)}) {
      const double theta_g = dependent_angle(s, g);
      const double m = stretch(s, theta_g);
      if (m < kMinStretch || m > kMaxStretch || !clear_of_folds(s, theta_g, 0.5 * radius) ||
          !clear_of(lumen_fp_, s, theta_g, radius, 1.5)) {
        return false;
      }
    }
    return true;
  }

  // A free (s, θ) for an item of footprint radius `radius`: seeded random tries, then an
  // exhaustive scan from a seeded start, so a layout with room always succeeds.
  std::pair<double, double> place(Slot slot, double radius, std::uint64_t index) {
    const std::optional<std::pair<double, double>> at = find_place(slot, radius, index);
    CHECK(at.has_value(), "no room on the wall for item ", index, " of radius ", radius,
          " mm (size ", phantom_size_name(a_.size), ", seed ", seed_, ")");
    return *at;
  }
  std::optional<std::pair<double, double>> find_place(Slot slot, double radius,
                                                      std::uint64_t index) const {
    Rng rng(seed_, kStreamPlacement, index);
    const double lo = radius + 4.0, hi = length() - radius - 4.0;
    CHECK(hi > lo, "centerline too short for an item of radius ", radius);
    for (int attempt = 0; attempt < 3000; ++attempt) {
      const double s = rng.uniform(lo, hi);
      const double theta = rng.uniform(-std::numbers::pi, std::numbers::pi);
      if (fits(slot, s, theta, radius)) return std::pair{s, theta};
    }
    const int s_steps = static_cast<int>((hi - lo) / 0.5) + 1;
    const int t_steps = 72;
    const int s0 = static_cast<int>(rng.uniform() * s_steps),
              t0 = static_cast<int>(rng.uniform() * t_steps);
    for (int i = 0; i < s_steps; ++i) {
      const double s = lo + 0.5 * ((i + s0) % s_steps);
      for (int j = 0; j < t_steps; ++j) {
        const double theta = wrap_angle(kTwoPi * ((j + t0) % t_steps) / t_steps);
        if (fits(slot, s, theta, radius)) return std::pair{s, theta};
      }
    }
    return std::nullopt;
  }

  void add_flat(const std::string& id, double s, double theta, double diameter, double height,
                bool contrast, double film_thickness, double peak_hu, double cluster_voxels) {
    FlatLesionSpec f;
    f.id = id;
    f.s = s;
    f.theta = theta;
    f.radius_mm = 0.5 * diameter;
    f.edge_mm = std::min(1.5, 0.35 * f.radius_mm);
    f.height_mm = height;
    f.wall_radius_mm = radius_at(s);
    f.stretch = stretch(s, theta);
    f.contrast = contrast;
    if (contrast && a_.family) {
      // The family: thickness, film volume (mm³, of the film itself) and apparent peak
      // (after the family's blur, before noise) as drawn; the film shrinks to fit on the
      // lesion, and the truth records what was drawn and what was built.
      f.film_thickness_mm = film_thickness;
      f.film_hu = film_hu_for_peak(peak_hu, film_thickness, blur_mm_, 0.0, 20000.0);
      f.film_edge_mm = 0.5;
      const double concave = (f.wall_radius_mm - height - 0.5 * film_thickness) / f.wall_radius_mm;
      f.film_radius_mm = std::min(std::sqrt(cluster_voxels / (std::numbers::pi * film_thickness * concave)),
                                  f.radius_mm - 0.2);
      f.drawn["film_thickness_mm"] = film_thickness;
      f.drawn["film_volume_drawn_mm3"] = cluster_voxels;
      f.drawn["film_volume_mm3"] = std::numbers::pi * f.film_radius_mm * f.film_radius_mm * film_thickness * concave;
      f.drawn["film_radius_mm"] = f.film_radius_mm;
      f.drawn["film_peak_hu"] = peak_hu;
      f.drawn["film_hu"] = f.film_hu;
    } else if (contrast) {
      // Tuned so that after the default blur and noise the peak is `peak_hu` and about
      // `cluster_voxels` voxels of the default spacing exceed 100 HU (thesis §6.5:
      // maxima of 100-400 HU, clusters of 20-100 voxels).
      f.film_thickness_mm = film_thickness;
      f.film_hu = film_hu_for_peak(peak_hu, film_thickness);
      f.film_edge_mm = 0.5;
      // The film lies on the concave wall, on a circle smaller than the wall's by the
      // lesion height and half the film: its area shrinks by that ratio.
      const double layer = film_cluster_thickness_mm(f.film_hu, film_thickness);
      const double concave = (f.wall_radius_mm - height - 0.5 * film_thickness) / f.wall_radius_mm;
      f.film_radius_mm = std::min(
          std::sqrt(cluster_voxels * kTuneVoxelMm3 / (std::numbers::pi * layer * concave)), f.radius_mm - 0.2);
      CHECK(f.film_hu >= 300.0 && f.film_hu <= 600.0, "film HU ", f.film_hu, " for ", id);
    }
    if (a_.family) {
      f.drawn["diameter_mm"] = diameter;
      f.drawn["height_mm"] = height;
    }
    a_.flats.push_back(f);
    a_.lesion_order.push_back(id);
  }

  void add_polyp(const std::string& id, LesionKind kind, double s, double theta, double diameter,
                 Rng& rng) {
    PolypSpec p;
    p.id = id;
    p.kind = kind;
    p.s = s;
    p.theta = theta;
    wall_frame(a_.curve, s, theta, p.wall_point, p.normal);
    p.lateral_semi_axis_mm = 0.5 * diameter;
    if (kind == LesionKind::kPolypSessile) {
      p.normal_semi_axis_mm = p.lateral_semi_axis_mm * rng.uniform(0.7, 1.0);
      p.head_center = p.wall_point + 0.5 * p.normal_semi_axis_mm * p.normal;
    } else {
      p.normal_semi_axis_mm = p.lateral_semi_axis_mm;
      p.stalk_length_mm = rng.uniform(2.5, 5.0);
      p.stalk_radius_mm = rng.uniform(1.0, 1.5);
      p.head_center = p.wall_point + (p.stalk_length_mm + p.lateral_semi_axis_mm) * p.normal;
    }
    a_.polyps.push_back(p);
    a_.lesion_order.push_back(id);
  }

  BlobSpec make_blob(const std::string& id, DistractorKind kind, double s, double theta,
                     double diameter, double hu, double lumpiness, Rng& rng) const {
    BlobSpec b;
    b.id = id;
    b.kind = kind;
    b.s = s;
    b.theta = theta;
    b.radius_mm = 0.5 * diameter;
    b.hu = hu;
    for (int k = 0; k < 3; ++k) {
      const double z = rng.uniform(-1.0, 1.0), phi = rng.uniform(0.0, kTwoPi);
      const double rr = std::sqrt(std::max(0.0, 1.0 - z * z));
      b.lump_direction[k] = {rr * std::cos(phi), rr * std::sin(phi), z};
      b.lump_amplitude[k] = lumpiness * rng.uniform(0.5, 1.0);
      b.lump_frequency[k] = rng.uniform(1.0, 2.0);
      b.lump_phase[k] = rng.uniform(0.0, kTwoPi);
    }
    const CenterlineSample c = a_.curve.at(s);
    const glm::dvec3 e = std::cos(theta) * c.frame_u + std::sin(theta) * c.frame_v;
    if (kind == DistractorKind::kBlood) {
      // In the fat, just behind the wall.
      b.center = c.position + (c.radius_mm + kWallThicknessMm + 0.85 * b.radius_mm) * e;
    } else {
      // Resting on the dependent wall, slightly sunk into it.
      b.center = c.position + (c.radius_mm - 0.65 * b.radius_mm) * e;
    }
    return b;
  }

  struct FamilyFlat {
    double diameter, drawn_diameter, height, thickness, volume, peak;
  };
  FamilyFlat draw_family_flat(Rng& rng, double diameter_hi) const {
    FamilyFlat f;
    f.diameter = f.drawn_diameter = rng.uniform(family::kFlatDiameterLo, diameter_hi);
    f.height = rng.uniform(family::kFlatHeightLo, family::kFlatHeightHi);
    f.thickness = rng.uniform(family::kFilmThicknessLo, family::kFilmThicknessHi);
    f.volume = rng.uniform(family::kFilmVolumeLo, family::kFilmVolumeHi);
    f.peak = rng.uniform(family::kFilmPeakLo, family::kFilmPeakHi);
    return f;
  }

  // A place for a family flat lesion, shrinking it (by 15 % a step, to 6 mm) until one is
  // free; with a pool, first beside its fluid (0.5-3.5 mm clear of the wetted wall).
  std::pair<double, double> place_family_flat(FamilyFlat& f, std::uint64_t index,
                                              const PoolSpec* pool, bool* beside_fluid = nullptr) {
    auto footprint = [&] { return 0.5 * f.diameter + std::min(1.5, 0.175 * f.diameter) + 0.5; };
    std::optional<std::pair<double, double>> at;
    if (pool) {
      Rng rng(seed_, kStreamPlacement, 100000 + index);
      for (int attempt = 0; attempt < 4000 && !at; ++attempt) {
        if (attempt > 0 && attempt % 500 == 0) f.diameter = std::max(6.0, 0.85 * f.diameter);
        const double fp = footprint();
        const double s = rng.uniform(pool->s_begin, pool->s_end);
        const double r = radius_at(s);
        const double wet =
            std::acos(std::clamp(1.0 - (pool->nominal_depth_mm + 1.5) / r, -1.0, 1.0));
        const double side = rng.uniform() < 0.5 ? -1.0 : 1.0;
        const double theta = wrap_angle(dependent_angle(s, a_.gravity) +
                                        side * (wet + (fp + rng.uniform(1.5, 4.5)) / r));
        if (fits(Slot::kLesion, s, theta, fp)) at = {{s, theta}};
      }
      if (beside_fluid) *beside_fluid = at.has_value();
    }
    while (!at) {
      at = find_place(Slot::kLesion, footprint(), index);
      if (at) break;
      CHECK(f.diameter > 6.0, "no room on the wall for family flat lesion ", index);
      f.diameter = std::max(6.0, 0.85 * f.diameter);
    }
    lumen_fp_.push_back({at->first, at->second, footprint()});
    lesion_fp_.push_back(lumen_fp_.back());
    return *at;
  }

  void place_items() {
    std::uint64_t index = 0;
    // The hero: on the side wall of the first limb, between its two folds.
    {
      const double s = spec_.hero_s;
      const double theta = a_.curve.angle_of(s, spec_.hero_facing);
      if (a_.family) {
        Rng rng(seed_, kStreamFamily, 1);
        const FamilyFlat f = draw_family_flat(rng, family::kHeroDiameterHi);
        add_flat("hero", s, theta, f.diameter, f.height, true, f.thickness, f.peak, f.volume);
      } else {
        const double diameter = 8.0;
        add_flat("hero", s, theta, diameter, 2.5, true, 1.2, 240.0, 55.0);
      }
      CHECK(clear_of_folds(s, theta, a_.flats.back().support_mm()), "hero overlaps its folds");
      lumen_fp_.push_back({s, theta, a_.flats.back().support_mm() + 0.5});
      lesion_fp_.push_back(lumen_fp_.back());
    }
    // Stool rests on the dependent wall of the actual position; its arc length (and so
    // the stool itself) is the same in both positions.
    for (int k = 0; k < spec_.stool_tagged + spec_.stool_untagged; ++k, ++index) {
      Rng rng(seed_, kStreamItemShape, index);
      const bool tagged = k < spec_.stool_tagged;
      double diameter, hu;
      if (tagged) {
        // The first tagged blob is small: a cluster in the thesis's 20-100 voxel range,
        // the realistic false positive of contrast-cluster detection.
        diameter = k == 0 ? rng.uniform(3.6, 4.4) : rng.uniform(4.0, 9.0);
        hu = rng.uniform(450.0, 800.0);
        if (a_.family) {
          diameter = rng.uniform(family::kStoolDiameterLo, family::kStoolDiameterHi);
          hu = rng.uniform(family::kStoolHuLo, family::kStoolHuHi);
        }
      } else {
        diameter = a_.size == PhantomSize::kSmall ? rng.uniform(4.0, 7.0) : rng.uniform(5.0, 10.0);
        hu = rng.uniform(-50.0, 50.0);
      }
      const double fp = 0.5 * diameter + 0.5;
      const double s = place(Slot::kStool, fp, index).first;
      const double theta = dependent_angle(s, a_.gravity);
      const std::string id = tagged ? concat("stool-tagged-", k + 1)
                                    : concat("stool-untagged-", k - spec_.stool_tagged + 1);
      a_.blobs.push_back(
          make_blob(id, tagged ? DistractorKind::kStoolTagged : DistractorKind::kStoolUntagged, s,
                    theta, diameter, hu, tagged ? 0.08 : 0.14, rng));
      if (a_.family) a_.blobs.back().drawn = {{"diameter_mm", diameter}, {"hu", hu}};
      lumen_fp_.push_back({s, dependent_angle(s, {0, 1, 0}), fp});
      lumen_fp_.push_back({s, dependent_angle(s, {0, -1, 0}), fp});
    }
    int flat_n = 0, polyp_n = 0;
    for (int k = 0; a_.family && k < spec_.flat_film; ++k, ++index) {
      Rng rng(seed_, kStreamItemShape, index);
      FamilyFlat f = draw_family_flat(rng, a_.size == PhantomSize::kSmall ? 16.0
                                                                          : family::kFlatDiameterHi);
      const auto [s, theta] = place_family_flat(f, index, nullptr);
      add_flat(concat("flat-", ++flat_n), s, theta, f.diameter, f.height, true, f.thickness, f.peak,
               f.volume);
      a_.flats.back().drawn["diameter_drawn_mm"] = f.drawn_diameter;
    }
    for (int k = 0; !a_.family && k < spec_.flat_film; ++k, ++index) {
      Rng rng(seed_, kStreamItemShape, index);
      const double diameter = rng.uniform(6.5, 9.5);
      const double height = rng.uniform(1.5, 3.5);
      const double thickness = rng.uniform(1.0, 1.3);
      const double peak = rng.uniform(215.0, 285.0);
      const double cluster = rng.uniform(48.0, 62.0);
      const double fp = 0.5 * diameter + std::min(1.5, 0.175 * diameter) + 0.5;
      const auto [s, theta] = place(Slot::kLesion, fp, index);
      add_flat(concat("flat-", ++flat_n), s, theta, diameter, height, true, thickness, peak,
               cluster);
      lumen_fp_.push_back({s, theta, fp});
      lesion_fp_.push_back(lumen_fp_.back());
    }
    std::vector<LesionKind> polyp_kinds(static_cast<std::size_t>(spec_.pedunculated),
                                        LesionKind::kPolypPedunculated);
    polyp_kinds.insert(polyp_kinds.end(), static_cast<std::size_t>(spec_.sessile),
                       LesionKind::kPolypSessile);
    for (const LesionKind kind : polyp_kinds) {
      Rng rng(seed_, kStreamItemShape, index);
      // A pedunculated head of 5-9 mm (its stalk adds height), sessile polyps over the
      // size's whole range.
      const bool stalked = kind == LesionKind::kPolypPedunculated;
      const double hi = stalked ? std::min(9.0, spec_.polyp_diameter_hi) : spec_.polyp_diameter_hi;
      const double lo = stalked ? std::max(5.0, spec_.polyp_diameter_lo) : spec_.polyp_diameter_lo;
      const double diameter = rng.uniform(lo, hi);
      const double fp = 0.5 * diameter + 1.0;
      // The family's wide flat lesions may leave no room for every polyp: it is left out.
      const std::optional<std::pair<double, double>> at =
          a_.family ? find_place(Slot::kLesion, fp, index) : std::optional(place(Slot::kLesion, fp, index));
      if (!at) {
        ++index;
        continue;
      }
      const auto [s, theta] = *at;
      add_polyp(concat("polyp-", ++polyp_n), kind, s, theta, diameter, rng);
      lumen_fp_.push_back({s, theta, fp});
      lesion_fp_.push_back(lumen_fp_.back());
      ++index;
    }
    for (int k = 0; a_.family && k < spec_.flat_plain; ++k, ++index) {
      // Uncoated lesions, the first ones beside the fluid of a pool.
      Rng rng(seed_, kStreamItemShape, index);
      FamilyFlat f = draw_family_flat(rng, a_.size == PhantomSize::kSmall ? 12.0 : 20.0);
      const PoolSpec* pool =
          k < static_cast<int>(a_.pools.size()) ? &a_.pools[static_cast<std::size_t>(k)] : nullptr;
      bool beside_fluid = false;
      const auto [s, theta] = place_family_flat(f, index, pool, &beside_fluid);
      add_flat(concat("flat-", ++flat_n), s, theta, f.diameter, f.height, false, 0.0, 0.0, 0.0);
      a_.flats.back().drawn["diameter_drawn_mm"] = f.drawn_diameter;
      a_.flats.back().drawn["beside_fluid"] = beside_fluid ? 1.0 : 0.0;
    }
    for (int k = 0; !a_.family && k < spec_.flat_plain; ++k, ++index) {
      Rng rng(seed_, kStreamItemShape, index);
      const double diameter = rng.uniform(6.0, a_.size == PhantomSize::kSmall ? 8.0 : 10.0);
      const double height = rng.uniform(1.0, 4.0);
      const double fp = 0.5 * diameter + std::min(1.5, 0.175 * diameter) + 0.5;
      const auto [s, theta] = place(Slot::kLesion, fp, index);
      add_flat(concat("flat-", ++flat_n), s, theta, diameter, height, false, 0.0, 0.0, 0.0);
      lumen_fp_.push_back({s, theta, fp});
      lesion_fp_.push_back(lumen_fp_.back());
    }
    for (int k = 0; k < spec_.blood; ++k, ++index) {
      Rng rng(seed_, kStreamItemShape, index);
      // Up to 8 mm, and small enough to stay in the fat layer.
      const double diameter = rng.uniform(3.0, std::min(8.0, 0.95 * a_.fat_mm));
      const double hu = rng.uniform(45.0, 58.0);
      const double fp = 0.5 * diameter + 0.5;
      const auto [s, theta] = place(Slot::kBlood, fp, index);
      a_.blobs.push_back(make_blob(concat("blood-", k + 1), DistractorKind::kBlood, s, theta,
                                   diameter, hu, 0.06, rng));
      blood_fp_.push_back({s, theta, fp});
    }
  }

  void finish() {
    std::sort(a_.flats.begin(), a_.flats.end(),
              [](const FlatLesionSpec& x, const FlatLesionSpec& y) { return x.s < y.s; });
    for (const FlatLesionSpec& f : a_.flats)
      a_.max_flat_support_mm = std::max(a_.max_flat_support_mm, f.support_arc_mm());
    // Blood stays inside the fat layer.
    for (const BlobSpec& b : a_.blobs) {
      if (b.kind != DistractorKind::kBlood) continue;
      CHECK(kWallThicknessMm + 0.85 * b.radius_mm + b.max_radius_mm() <=
                kWallThicknessMm + a_.fat_mm + 1e-9,
            "blood ", b.id, " leaves the fat");
    }
  }

  SizeSpec spec_;
  std::uint64_t seed_;
  double blur_mm_ = kTuneBlurMm;
  double radius_offset_mm_ = 0.0, fold_spacing_scale_ = 1.0, fold_height_scale_ = 1.0;
  PhantomAnatomy a_;
  std::array<double, 2> hero_folds_{};
  std::vector<Footprint> lumen_fp_, lesion_fp_, blood_fp_;
};

}  // namespace

PhantomAnatomy make_phantom_anatomy(PhantomSize size, std::uint64_t seed, PatientPosition position,
                                    bool family, double blur_sigma_mm) {
  phantom_size_name(size);  // throws InvalidInput on an invalid enum value
  patient_position_name(position);
  return LayoutBuilder(size, seed, position, family, family ? blur_sigma_mm : kTuneBlurMm).build();
}

}  // namespace colonray
