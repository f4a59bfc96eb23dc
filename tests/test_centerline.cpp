// Centerline extraction against analytic tubes and the phantom's truth centerline.
//
// How the deviation from a reference is measured: centerline_deviation (centerline.h),
// both directions, leaving out `margin` mm of arc length at each reference end (the
// extracted path runs on into the blind ends' caps, beyond the reference).
#include "features/centerline.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <numbers>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "meshing/marching_cubes.h"
#include "src/core/errors.h"
#include "src/core/parallel.h"
#include "src/phantom/phantom.h"
#include "tests/temp_dir.h"
#include "src/io/centerline_json.h"

namespace colonray {
namespace {

constexpr float kIso = -650.0f;
constexpr double kPi = std::numbers::pi;

// Phantom truth: the truth ends at the centre of each blind end's hemispherical cap; the
// extracted path runs on to the cap's tip, one end radius (15.5 mm) further.
constexpr double kPhantomEndMarginMm = 20.0;

std::string describe(const PhantomParams& p) {
  return concat("phantom ", phantom_size_name(p.size), " seed ", p.seed, " spacing ", p.spacing.x,
                " x ", p.spacing.y, " x ", p.spacing.z, " mm");
}

std::vector<glm::dvec3> truth_positions(const PhantomTruth& t) {
  std::vector<glm::dvec3> out;
  for (const CenterlinePoint& c : t.centerline) out.push_back(c.position);
  return out;
}

// Radius against the wall it claims to measure: the distance from each point to the
// nearest vertex of the marching-cubes surface at −650 HU, over the points at least
// `margin_mm` of the centerline's own arc length from its ends.
struct RadiusError {
  double mean = 0.0, rms = 0.0, max_abs = 0.0;
  std::size_t counted = 0;
};

RadiusError radius_against_surface(const Centerline& c, const Volume& v, double margin_mm) {
  const IsoSurface iso = marching_cubes(v, {});
  RadiusError e;
  double sum = 0.0, sq = 0.0;
  for (const CenterlineNode& n : c.points) {
    if (n.arc_length_mm < margin_mm || n.arc_length_mm > c.length_mm() - margin_mm) continue;
    double best = 1e300;
    for (const glm::dvec3& p : iso.positions) best = std::min(best, glm::length(p - n.position));
    const double dr = n.radius_mm - best;
    sum += dr;
    sq += dr * dr;
    e.max_abs = std::max(e.max_abs, std::abs(dr));
    ++e.counted;
  }
  if (e.counted) {
    e.mean = sum / static_cast<double>(e.counted);
    e.rms = std::sqrt(sq / static_cast<double>(e.counted));
  }
  return e;
}

// Every point, and every 0.1 mm along every segment, lies in the lumen: trilinear HU
// below the iso-value and the nearest voxel in the lumen mask.
void expect_inside_lumen(const Centerline& c, const Volume& v, const std::string& what) {
  const LumenMask mask = extract_lumen_mask(v);
  std::size_t checked = 0;
  for (std::size_t i = 0; i + 1 < c.points.size(); ++i) {
    const glm::dvec3 a = c.points[i].position, b = c.points[i + 1].position;
    const int steps = std::max(1, static_cast<int>(std::ceil(glm::length(b - a) / 0.1)));
    for (int k = 0; k <= steps; ++k) {
      const glm::dvec3 p = a + (b - a) * (static_cast<double>(k) / steps);
      const glm::dvec3 idx = v.geometry().voxel_from_world(p);
      ASSERT_LT(v.sample_trilinear(idx), kIso) << what << ": point " << i << " + " << k << "/" << steps
                                               << " at (" << p.x << ", " << p.y << ", " << p.z << ")";
      ASSERT_TRUE(mask.contains_source_voxel(glm::ivec3(glm::round(idx))))
          << what << ": point " << i << " at (" << p.x << ", " << p.y << ", " << p.z << ")";
      ++checked;
    }
  }
  EXPECT_GT(checked, c.points.size()) << what;
}

void expect_regular_arc_length(const Centerline& c, double step, const std::string& what) {
  ASSERT_GE(c.points.size(), 2u) << what;
  EXPECT_EQ(c.points.front().arc_length_mm, 0.0) << what;
  for (std::size_t i = 1; i < c.points.size(); ++i) {
    const double ds = c.points[i].arc_length_mm - c.points[i - 1].arc_length_mm;
    EXPECT_NEAR(ds, glm::length(c.points[i].position - c.points[i - 1].position), 1e-9) << what;
    // Chords of a polyline resampled every `step` of its own arc length: at most one
    // step, and close to it where the path is smooth; the last one may be shorter.
    if (i + 1 < c.points.size()) {
      EXPECT_LE(ds, step + 1e-9) << what << ", segment " << i;
      EXPECT_GT(ds, 0.95 * step) << what << ", segment " << i;
    }
  }
}

// ---------------------------------------------------------------------------------
// Analytic tubes: air inside, 40 HU tissue outside with the blurred edge of the phantom
// (−1000 + 1040 Φ(signed distance / 0.6 mm)), a frame of outside air at the border.

double phi(double x) { return 0.5 * std::erfc(-x / std::sqrt(2.0)); }

template <typename SignedDistance>
Volume tube_volume(glm::ivec3 dims, glm::dvec3 spacing, SignedDistance outside_distance) {
  VolumeGeometry g;
  g.dims = dims;
  g.spacing = spacing;
  g.origin = -0.5 * glm::dvec3(dims - 1) * spacing;
  Volume v(g, 40.0f);
  for (int k = 0; k < dims.z; ++k)
    for (int j = 0; j < dims.y; ++j)
      for (int i = 0; i < dims.x; ++i) {
        const bool frame = i < 2 || j < 2 || k < 2 || i >= dims.x - 2 || j >= dims.y - 2 || k >= dims.z - 2;
        const double d = outside_distance(g.world_from_voxel(glm::dvec3(i, j, k)));
        v.at(i, j, k) = frame ? -1000.0f : static_cast<float>(-1000.0 + 1040.0 * phi(d / 0.6));
      }
  return v;
}

// A straight tube of radius r along z from z0 to z1 with hemispherical caps.
struct StraightTube {
  double r = 9.0, z0 = -30.0, z1 = 30.0;
  double operator()(const glm::dvec3& p) const {
    const double z = std::clamp(p.z, z0, z1);
    return glm::length(p - glm::dvec3(0.0, 0.0, z)) - r;
  }
  std::vector<glm::dvec3> axis() const {
    std::vector<glm::dvec3> a;
    for (double z = z0; z <= z1 + 1e-9; z += 0.5) a.push_back({0.0, 0.0, z});
    return a;
  }
};

// Half a torus in the xy plane: core circle of radius R about `centre`, angles 0 to π,
// tube radius r, hemispherical caps.
struct BentTube {
  double R = 28.0, r = 8.0;
  glm::dvec3 centre{0.0, -14.0, 0.0};  // puts the shape (y from -8 to 36 about it) mid-volume
  double operator()(const glm::dvec3& world) const {
    const glm::dvec3 p = world - centre;
    double a = std::atan2(p.y, p.x);
    a = std::clamp(a, 0.0, kPi);
    return glm::length(p - glm::dvec3(R * std::cos(a), R * std::sin(a), 0.0)) - r;
  }
  std::vector<glm::dvec3> core() const {
    std::vector<glm::dvec3> c;
    for (int n = 0; n <= 360; ++n) {
      const double a = kPi * n / 360.0;
      c.push_back(centre + glm::dvec3(R * std::cos(a), R * std::sin(a), 0.0));
    }
    return c;
  }
};

Volume bent_tube_volume() { return tube_volume({100, 66, 26}, {0.8, 0.8, 1.0}, BentTube{}); }

// Radius of the −650 HU surface of a blurred tube of nominal radius r: the iso-value is
// reached where −1000 + 1040 Φ(x / 0.6) = −650, x = 0.6 Φ⁻¹(350 / 1040) ≈ −0.25 mm.
double iso_radius(double r) {
  double lo = -3.0, hi = 3.0;
  for (int i = 0; i < 80; ++i) {
    const double mid = 0.5 * (lo + hi);
    (-1000.0 + 1040.0 * phi(mid / 0.6) < kIso ? lo : hi) = mid;
  }
  return r + 0.5 * (lo + hi);
}

TEST(CenterlineTube, StraightTubeFollowsTheAxisWithTheTubeRadius) {
  const StraightTube tube;
  const double wall = iso_radius(tube.r);
  const Volume v = tube_volume({32, 32, 96}, {0.7, 0.7, 1.0}, tube);
  CenterlineStats stats;
  const Centerline c = extract_centerline(v, {}, nullptr, &stats);
  const PolylineDeviation d = centerline_deviation(c.positions(), tube.axis(), tube.r);
  EXPECT_LT(d.rms_to_reference, 0.15);
  EXPECT_LT(d.max_to_reference, 0.3);
  EXPECT_LT(d.rms_to_centerline, 0.15);
  // The path runs from end_inset_mm (5 mm) inside one cap's pole to as far inside the
  // other: the axis plus (wall radius − 5 mm) at each end.
  EXPECT_NEAR(c.length_mm(), (tube.z1 - tube.z0) + 2.0 * (wall - 5.0), 1.5);
  for (const CenterlineNode& n : c.points) {
    if (std::abs(n.position.z) > tube.z1 - 5.0) continue;  // away from the caps
    // The distance map interpolated between voxel centres: within a voxel of the wall.
    EXPECT_NEAR(n.radius_mm, wall, 0.7) << "at z = " << n.position.z;
  }
  EXPECT_EQ(stats.air_components, 1u);
  EXPECT_NEAR(stats.max_distance_mm, wall, 0.5);
  expect_inside_lumen(c, v, "straight tube");
  expect_regular_arc_length(c, 1.0, "straight tube");
}

TEST(CenterlineTube, BentTubeFollowsTheCoreCircle) {
  const BentTube tube;
  const Volume v = bent_tube_volume();
  const Centerline c = extract_centerline(v);
  // Two tube radii from each end of the core: beyond the blind ends' zone, where the
  // path turns from its end point onto the axis.
  const PolylineDeviation d = centerline_deviation(c.positions(), tube.core(), 2.0 * tube.r);
  std::cout << "bent tube: deviation RMS " << d.rms_to_reference << " / " << d.rms_to_centerline
            << " mm, max " << d.max_to_reference << " / " << d.max_to_centerline << " mm\n";
  EXPECT_LT(d.rms_to_reference, 0.4);
  EXPECT_LT(d.max_to_reference, 0.8);
  EXPECT_LT(d.rms_to_centerline, 0.4);
  const RadiusError r = radius_against_surface(c, v, tube.r);
  EXPECT_LT(std::abs(r.mean), 0.3) << "radius minus the distance to the surface";
  EXPECT_LT(r.max_abs, 0.8);
  expect_inside_lumen(c, v, "bent tube");
}

TEST(CenterlineTube, ResultDoesNotDependOnTheThreadCount) {
  const Volume v = bent_tube_volume();
  const Centerline many = extract_centerline(v);
  Centerline one;
  {
    const ThreadLimit limit(1);
    one = extract_centerline(v);
  }
  ASSERT_EQ(one.points.size(), many.points.size());
  for (std::size_t i = 0; i < one.points.size(); ++i) {
    ASSERT_EQ(one.points[i].position, many.points[i].position) << "point " << i;
    ASSERT_EQ(one.points[i].radius_mm, many.points[i].radius_mm) << "point " << i;
  }
}

TEST(CenterlineTube, SeedChoosesBetweenTwoTubes) {
  // Two parallel straight tubes; the one at +x is longer, so it is the default choice.
  auto two = [](const glm::dvec3& p) {
    const StraightTube a{6.0, -20.0, 10.0}, b{6.0, -25.0, 25.0};
    return std::min(a(p + glm::dvec3(12.0, 0.0, 0.0)), b(p - glm::dvec3(12.0, 0.0, 0.0)));
  };
  const Volume v = tube_volume({56, 26, 90}, {0.8, 0.8, 0.8}, two);
  // Away from the blind ends, where the end points may sit a little off the axis.
  auto middle = [](const Centerline& c, const CenterlineNode& n) {
    return n.arc_length_mm > 8.0 && n.arc_length_mm < c.length_mm() - 8.0;
  };
  const Centerline longer = extract_centerline(v);
  for (const CenterlineNode& n : longer.points) {
    if (middle(longer, n)) {
      ASSERT_NEAR(n.position.x, 12.0, 0.5) << "at arc length " << n.arc_length_mm;
    }
  }
  CenterlineOptions o;
  o.lumen.seed_world = glm::dvec3(-12.0, 0.0, 0.0);
  CenterlineStats stats;
  const Centerline shorter = extract_centerline(v, o, nullptr, &stats);
  for (const CenterlineNode& n : shorter.points) {
    if (middle(shorter, n)) {
      ASSERT_NEAR(n.position.x, -12.0, 0.5) << "at arc length " << n.arc_length_mm;
    }
  }
  EXPECT_EQ(stats.air_components, 2u);
  EXPECT_NEAR(shorter.length_mm(), 30.0 + 2.0 * (iso_radius(6.0) - 5.0), 1.5);
  o.lumen.seed_world = glm::dvec3(0.0, 0.0, 0.0);  // tissue between the tubes
  EXPECT_THROW((void)extract_centerline(v, o), InvalidInput);
}

TEST(CenterlineTube, RejectsInvalidOptionsNamingThem) {
  const Volume v = tube_volume({20, 20, 30}, glm::dvec3(1.0), StraightTube{5.0, -8.0, 8.0});
  auto expect_rejected = [&](CenterlineOptions o, const std::string& name) {
    try {
      (void)extract_centerline(v, o);
      ADD_FAILURE() << name << " accepted";
    } catch (const InvalidInput& e) {
      EXPECT_NE(std::string(e.what()).find(name), std::string::npos) << e.what();
    }
  };
  CenterlineOptions o;
  o.step_mm = 0.0;
  expect_rejected(o, "step_mm");
  o = {};
  o.wall_epsilon_mm = -1.0;
  expect_rejected(o, "wall_epsilon_mm");
  o = {};
  o.wall_power = std::nan("");
  expect_rejected(o, "wall_power");
  o = {};
  o.smoothing_sigma_mm = -2.0;
  expect_rejected(o, "smoothing_sigma_mm");
  o = {};
  o.min_clearance_fraction = 1.5;
  expect_rejected(o, "min_clearance_fraction");
  o = {};
  o.centering_rays = 2;
  expect_rejected(o, "centering_rays");
}

// ---------------------------------------------------------------------------------
// Phantom

struct PhantomCase {
  PhantomParams params;
  std::unique_ptr<Phantom> phantom;
  Centerline centerline;
  CenterlineStats stats;
  double seconds = 0.0;
};

PhantomCase run_phantom(PhantomSize size, glm::dvec3 spacing) {
  PhantomCase c;
  c.params.size = size;
  c.params.seed = 1;
  c.params.spacing = spacing;
  c.phantom = std::make_unique<Phantom>(make_phantom(c.params));
  Stopwatch watch;
  c.centerline = extract_centerline(c.phantom->volume, {}, nullptr, &c.stats);
  c.seconds = watch.seconds();
  return c;
}

void check_against_truth(const PhantomCase& c, double max_deviation_mm) {
  const std::string what = describe(c.params);
  const PhantomTruth& t = c.phantom->truth;
  const PolylineDeviation dev =
      centerline_deviation(c.centerline.positions(), truth_positions(t), kPhantomEndMarginMm);
  const RadiusError r = radius_against_surface(c.centerline, c.phantom->volume, kPhantomEndMarginMm);
  std::cout << what << ": " << c.centerline.points.size() << " points, " << c.centerline.length_mm()
            << " mm (truth " << t.centerline.back().arc_length_mm << " mm); deviation RMS "
            << dev.rms_to_reference << " / " << dev.rms_to_centerline << " mm, max "
            << dev.max_to_reference << " / " << dev.max_to_centerline
            << " mm; radius - wall distance mean " << r.mean << " RMS " << r.rms << " max " << r.max_abs
            << " mm; " << c.stats.lumen_voxels << " lumen voxels, " << c.seconds << " s\n";
  EXPECT_GT(dev.counted_points, 20u) << what;
  EXPECT_GT(dev.counted_reference_points, 20u) << what;
  EXPECT_LT(dev.rms_to_reference, 1.5) << what;
  EXPECT_LT(dev.rms_to_centerline, 1.5) << what;
  EXPECT_LT(dev.max_to_reference, max_deviation_mm) << what;
  EXPECT_LT(dev.max_to_centerline, max_deviation_mm) << what;
  // The path covers the whole truth and runs on into both caps.
  EXPECT_GT(c.centerline.length_mm(), t.centerline.back().arc_length_mm + 10.0) << what;
  // The radius is the distance to the wall (within the voxel's quantisation) ...
  ASSERT_GT(r.counted, 20u) << what;
  EXPECT_LT(std::abs(r.mean), 0.3) << what;
  EXPECT_LT(r.rms, 0.4) << what;
  EXPECT_LT(r.max_abs, 1.0) << what;
  // ... so it never exceeds the truth radius of the tube without folds and lesions.
  for (const CenterlineNode& n : c.centerline.points) {
    const auto nearest = std::min_element(t.centerline.begin(), t.centerline.end(),
        [&](const CenterlinePoint& a, const CenterlinePoint& b) {
          return glm::length(a.position - n.position) < glm::length(b.position - n.position);
        });
    EXPECT_LT(n.radius_mm, nearest->radius_mm + 0.5) << what << " at arc length " << n.arc_length_mm;
  }
  expect_inside_lumen(c.centerline, c.phantom->volume, what);
  expect_regular_arc_length(c.centerline, 1.0, what);
}

TEST(CenterlinePhantom, LumenMaskIsTheColonAndNotTheAirAroundTheBody) {
  PhantomParams params;
  params.size = PhantomSize::kSmall;
  const Phantom ph = make_phantom(params);
  const LumenMask mask = extract_lumen_mask(ph.volume);
  // The colon is the one air component inside the body.
  ASSERT_EQ(mask.components.size(), 1u) << describe(params);
  // Every truth centerline point is in it ...
  for (const CenterlinePoint& c : ph.truth.centerline) {
    const glm::ivec3 v(glm::round(ph.volume.geometry().voxel_from_world(c.position)));
    EXPECT_TRUE(mask.contains_source_voxel(v)) << "truth point at arc length " << c.arc_length_mm;
  }
  // ... and so is no voxel at or above the threshold, nor the corner of the volume
  // (outside air).
  std::size_t counted = 0;
  for (int k = 0; k < ph.volume.dims().z; ++k)
    for (int j = 0; j < ph.volume.dims().y; ++j)
      for (int i = 0; i < ph.volume.dims().x; ++i)
        if (mask.contains_source_voxel({i, j, k})) {
          ASSERT_LT(ph.volume.at(i, j, k), kIso) << "voxel " << i << " " << j << " " << k;
          ++counted;
        }
  EXPECT_EQ(counted, mask.lumen_voxels);
  EXPECT_LT(ph.volume.at(0, 0, 0), kIso) << "the corner is outside air";
  EXPECT_FALSE(mask.contains_source_voxel({0, 0, 0}));
  // A tube of the truth radii, less folds, lesions and fluid: the mask is a little
  // smaller than the truth's plain tube (π r² per mm of arc length).
  double tube_mm3 = 0.0;
  for (std::size_t n = 1; n < ph.truth.centerline.size(); ++n) {
    const CenterlinePoint &a = ph.truth.centerline[n - 1], &b = ph.truth.centerline[n];
    const double r = 0.5 * (a.radius_mm + b.radius_mm);
    tube_mm3 += kPi * r * r * (b.arc_length_mm - a.arc_length_mm);
  }
  const glm::dvec3 h = ph.volume.geometry().spacing;
  const double mask_mm3 = static_cast<double>(mask.lumen_voxels) * h.x * h.y * h.z;
  // The caps add two half balls of the end radii to the tube.
  const double caps_mm3 = 2.0 / 3.0 * kPi *
                          (std::pow(ph.truth.centerline.front().radius_mm, 3) +
                           std::pow(ph.truth.centerline.back().radius_mm, 3));
  EXPECT_GT(mask_mm3, 0.7 * (tube_mm3 + caps_mm3)) << describe(params);
  EXPECT_LT(mask_mm3, 1.0 * (tube_mm3 + caps_mm3)) << describe(params);
}

TEST(CenterlinePhantom, SmallPhantomFollowsTheTruthCenterline) {
  check_against_truth(run_phantom(PhantomSize::kSmall, kPhantomDefaultSpacing), 2.0);
}

TEST(CenterlinePhantom, SmallPhantomWithAnisotropicSpacing) {
  check_against_truth(run_phantom(PhantomSize::kSmall, {0.7, 0.7, 2.0}), 2.0);
}

TEST(CenterlinePhantom, DefaultPhantomFollowsTheTruthCenterline) {
  // Crescent folds and 10 mm polyps move the lumen's centroid by up to about 2 mm.
  check_against_truth(run_phantom(PhantomSize::kDefault, kPhantomDefaultSpacing), 3.0);
}

// ---------------------------------------------------------------------------------
// JSON

TEST(CenterlineJson, RoundTripsExactly) {
  Centerline c;
  c.points.push_back({{-12.345678901234567, 0.1, 1e-7}, 15.25, 0.0});
  c.points.push_back({{-11.0, 1.0 / 3.0, 2.0}, 14.125, std::sqrt(2.0)});
  c.points.push_back({{-10.0, 2.0 / 3.0, 3.0}, 0.0, 3.0});
  TempDir dir;
  const auto path = dir.path() / "sub" / "centerline.json";
  write_centerline_json(c, path);
  const Centerline back = read_centerline_json(path);
  ASSERT_EQ(back.points.size(), c.points.size());
  for (std::size_t i = 0; i < c.points.size(); ++i) {
    EXPECT_EQ(back.points[i].position, c.points[i].position) << "point " << i;
    EXPECT_EQ(back.points[i].radius_mm, c.points[i].radius_mm) << "point " << i;
    EXPECT_EQ(back.points[i].arc_length_mm, c.points[i].arc_length_mm) << "point " << i;
  }
  std::ifstream in(path);
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_NE(text.find("\"space\": \"LPS\""), std::string::npos) << text;
  EXPECT_NE(text.find("\"units\": \"mm\""), std::string::npos) << text;
  // Only the target is left in the folder (the temporary was renamed).
  std::size_t files = 0;
  for (const auto& e : std::filesystem::directory_iterator(path.parent_path())) files += e.is_regular_file();
  EXPECT_EQ(files, 1u);
}

TEST(CenterlineJson, RejectsMalformedFilesNamingTheKey) {
  TempDir dir;
  auto write = [&](const std::string& name, const std::string& text) {
    const auto p = dir.path() / name;
    std::ofstream(p) << text;
    return p;
  };
  auto expect_invalid = [&](const std::string& text, const std::string& key) {
    const auto p = write("bad.json", text);
    try {
      (void)read_centerline_json(p);
      ADD_FAILURE() << "accepted: " << text;
    } catch (const InvalidInput& e) {
      EXPECT_NE(std::string(e.what()).find(key), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("bad.json"), std::string::npos) << e.what();
    }
  };
  const std::string head = R"({"space": "LPS", "units": "mm", "points": )";
  expect_invalid(R"({"space": "RAS", "units": "mm", "points": []})", "space");
  expect_invalid(R"({"space": "LPS", "units": "cm", "points": []})", "units");
  expect_invalid(R"({"space": "LPS", "units": "mm"})", "points");
  expect_invalid(head + R"([{"position": [1, 2], "radius": 1, "arc_length": 0}]})", "points[0].position");
  expect_invalid(head + R"([{"position": [1, 2, 3], "arc_length": 0}]})", "points[0].radius");
  expect_invalid(head + R"([{"position": [1, 2, 3], "radius": "x", "arc_length": 0}]})", "points[0].radius");
  expect_invalid(head + R"([{"position": [1, 2, 3], "radius": 1, "arc_length": 2},
                            {"position": [1, 2, 4], "radius": 1, "arc_length": 1}]})",
                 "points[1].arc_length");
  EXPECT_THROW((void)read_centerline_json(write("broken.json", "{\"space\": ")), InvalidInput);  // malformed data: exit 2
  EXPECT_THROW((void)read_centerline_json(dir.path() / "missing.json"), IoError);
}

}  // namespace
}  // namespace colonray
