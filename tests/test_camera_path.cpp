// Camera path: rotation-minimising frame (double reflection) and fly-through cameras.
#include "render/camera_path.h"

#include <cmath>
#include <numbers>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "render/camera.h"
#include "src/core/errors.h"

namespace colonray {
namespace {

constexpr double kPi = std::numbers::pi;

double angle_between(const glm::dvec3& a, const glm::dvec3& b) {
  return std::atan2(glm::length(glm::cross(a, b)), glm::dot(a, b));
}

// A helix of radius a and pitch 2πb about z, sampled every `step` of arc length.
std::vector<glm::dvec3> helix(double a, double b, double turns, double step) {
  const double c = std::sqrt(a * a + b * b);  // arc length per radian
  std::vector<glm::dvec3> p;
  for (double s = 0.0; s <= turns * 2.0 * kPi * c + 1e-9; s += step) {
    const double t = s / c;
    p.push_back({a * std::cos(t), a * std::sin(t), b * t});
  }
  return p;
}

// Two parallel 40 mm legs joined by a semicircle of radius `r` (a U-turn).
std::vector<glm::dvec3> u_turn(double r, double step) {
  std::vector<glm::dvec3> p;
  for (double x = -40.0; x < 0.0; x += step) p.push_back({x, 0.0, 0.0});
  const int n = static_cast<int>(std::ceil(kPi * r / step));
  for (int i = 0; i < n; ++i) {
    const double a = kPi * i / n;
    p.push_back({r * std::sin(a), r - r * std::cos(a), 0.0});
  }
  for (double x = 0.0; x >= -40.0; x -= step) p.push_back({x, 2.0 * r, 0.0});
  return p;
}

// A right-angle corner (along +x, then +z) with a fillet of radius r.
std::vector<glm::dvec3> corner(double r, double step) {
  std::vector<glm::dvec3> p;
  for (double x = -40.0; x < 0.0; x += step) p.push_back({x, 0.0, 0.0});
  const int n = std::max(2, static_cast<int>(std::ceil(0.5 * kPi * r / step)));
  for (int i = 0; i < n; ++i) {
    const double a = 0.5 * kPi * i / n;
    p.push_back({r * std::sin(a), 0.0, r - r * std::cos(a)});
  }
  for (double z = r; z <= 40.0 + r; z += step) p.push_back({r, 0.0, z});
  return p;
}

// A closed rounded rectangle in the plane through the origin with normal `normal`.
std::vector<glm::dvec3> rounded_rectangle(const glm::dvec3& normal, double step) {
  const glm::dvec3 n = glm::normalize(normal);
  const glm::dvec3 e1 = glm::normalize(glm::cross(n, glm::dvec3(0.3, 0.1, 1.0)));
  const glm::dvec3 e2 = glm::cross(n, e1);
  // Straight sides 30 and 20 mm, corner radius 5 mm, counter-clockwise in (e1, e2).
  const double w = 15.0, h = 10.0, r = 5.0;
  std::vector<glm::dvec2> q;
  auto side = [&](glm::dvec2 a, glm::dvec2 b) {
    const int k = static_cast<int>(std::ceil(glm::length(b - a) / step));
    for (int i = 0; i < k; ++i) q.push_back(a + (b - a) * (static_cast<double>(i) / k));
  };
  auto arc = [&](glm::dvec2 c, double a0) {
    const int k = static_cast<int>(std::ceil(0.5 * kPi * r / step));
    for (int i = 0; i < k; ++i) {
      const double a = a0 + 0.5 * kPi * i / k;
      q.push_back(c + r * glm::dvec2(std::cos(a), std::sin(a)));
    }
  };
  side({-w, -h - r}, {w, -h - r});
  arc({w, -h}, -0.5 * kPi);
  side({w + r, -h}, {w + r, h});
  arc({w, h}, 0.0);
  side({w, h + r}, {-w, h + r});
  arc({-w, h}, 0.5 * kPi);
  side({-w - r, h}, {-w - r, -h});
  arc({-w, -h}, kPi);
  q.push_back(q.front());  // closed
  std::vector<glm::dvec3> p;
  for (const glm::dvec2& v : q) p.push_back(v.x * e1 + v.y * e2 + glm::dvec3(3.0, -2.0, 7.0));
  return p;
}

struct FrameChecks {
  double max_ortho = 0.0;       // |up · forward|
  double max_unit = 0.0;        // ||up| − 1|
  double min_consecutive = 1.0; // smallest up_i · up_{i+1}
  double worst_ratio_excess = 0.0;  // max (Δup − 1.05 (Δt + Δf)) over consecutive frames, rad
};

FrameChecks check_frames(const CameraPath& path, double step) {
  FrameChecks c;
  CameraFrame prev = path.frame_at(0.0);
  for (double s = step; s <= path.length_mm() + 1e-9; s += step) {
    const CameraFrame f = path.frame_at(s);
    c.max_ortho = std::max(c.max_ortho, std::abs(glm::dot(f.up, f.forward)));
    c.max_unit = std::max(c.max_unit, std::abs(glm::length(f.up) - 1.0));
    c.min_consecutive = std::min(c.min_consecutive, glm::dot(f.up, prev.up));
    const double turn = angle_between(prev.tangent, f.tangent) + angle_between(prev.forward, f.forward);
    c.worst_ratio_excess = std::max(c.worst_ratio_excess, angle_between(prev.up, f.up) - 1.05 * turn - 1e-9);
    prev = f;
  }
  return c;
}

TEST(CameraPath, HelixFrameTurnsAgainstTheTorsion) {
  // For a rotation-minimising frame the reference vector makes the angle φ(s) = φ0 − τs
  // with the Frenet normal, τ = b / (a² + b²) (Bishop 1975).
  const double a = 10.0, b = 4.0, step = 0.5;
  const std::vector<glm::dvec3> p = helix(a, b, 3.0, step);
  const double c2 = a * a + b * b, c = std::sqrt(c2);
  const double tau = b / c2;
  auto frenet = [&](double s, glm::dvec3& n, glm::dvec3& bn) {
    const double t = s / c;
    const glm::dvec3 tangent(-a * std::sin(t) / c, a * std::cos(t) / c, b / c);
    n = glm::dvec3(-std::cos(t), -std::sin(t), 0.0);
    bn = glm::cross(tangent, n);
  };
  glm::dvec3 n0, b0;
  frenet(0.0, n0, b0);
  const CameraPath path(p, n0);
  double worst = 0.0;
  for (std::size_t i = 0; i < path.vertex_count(); i += 7) {
    const double s = path.vertex_arc_lengths()[i];
    glm::dvec3 n, bn;
    frenet(s, n, bn);
    const double phi = -tau * s;
    const glm::dvec3 expected = std::cos(phi) * n + std::sin(phi) * bn;
    // Compare in the plane normal to the exact tangent (the path's tangent is a central
    // difference of the samples).
    worst = std::max(worst, angle_between(path.vertex_frame_u(i), expected));
  }
  // Over 3 turns (about 200 mm, a total twist τ·s of 7 rad) the frame stays within 0.1
  // degrees of the analytic one (0.07 measured; second order in the step, from the
  // difference tangents).
  EXPECT_LT(worst * 180.0 / kPi, 0.1) << "helix a = " << a << ", b = " << b << ", step " << step;
  const FrameChecks f = check_frames(path, 0.25);
  EXPECT_LT(f.max_ortho, 1e-12);
  EXPECT_LT(f.max_unit, 1e-12);
  EXPECT_LE(f.worst_ratio_excess, 0.0);
}

TEST(CameraPath, SharpBendsNeitherFlipNorSpin) {
  struct Case {
    std::string name;
    std::vector<glm::dvec3> points;
    glm::dvec3 up;
  };
  const std::vector<Case> cases = {
      {"U-turn r = 3 mm, up in the bend plane", u_turn(3.0, 0.5), {0.0, 1.0, 0.0}},
      {"U-turn r = 3 mm, up across the bend plane", u_turn(3.0, 0.5), {0.0, 0.0, 1.0}},
      {"U-turn r = 3 mm, up oblique", u_turn(3.0, 0.5), {0.0, 1.0, 1.0}},
      {"corner, fillet 1 mm", corner(1.0, 0.5), {0.0, 0.3, 1.0}},
      {"corner, fillet 4 mm", corner(4.0, 0.5), {0.0, 1.0, 0.0}},
      {"helix r = 3 mm", helix(3.0, 0.5, 2.0, 0.5), {1.0, 0.0, 0.0}},
  };
  for (const Case& c : cases) {
    const CameraPath path(c.points, c.up);
    const FrameChecks f = check_frames(path, 0.1);
    EXPECT_LT(f.max_ortho, 1e-12) << c.name;
    EXPECT_LT(f.max_unit, 1e-12) << c.name;
    // No flip: consecutive frames 0.1 mm apart keep their up within 30 degrees even
    // through a 1 mm fillet.
    EXPECT_GT(f.min_consecutive, std::cos(30.0 * kPi / 180.0)) << c.name;
    // The up turns no more than the path and the view direction do.
    EXPECT_LE(f.worst_ratio_excess, 0.0) << c.name;
    // The view stays within the maximum look angle of the tangent.
    for (double s = 0.0; s <= path.length_mm(); s += 0.25) {
      const CameraFrame fr = path.frame_at(s);
      ASSERT_LE(angle_between(fr.forward, fr.tangent), 60.0 * kPi / 180.0 + 1e-9) << c.name << " at " << s;
    }
  }
}

TEST(CameraPath, StraightStretchesKeepTheUpFixed) {
  const std::vector<glm::dvec3> p = u_turn(3.0, 0.5);
  const CameraPath path(p, {0.0, 1.0, 1.0});
  // Up on the first leg (the look-ahead point still on it) is the initial up made
  // perpendicular to the leg; on the way back it is the same vector transported round
  // the bend: the component across the bend plane is kept, the in-plane part reversed.
  const glm::dvec3 expected = glm::normalize(glm::dvec3(0.0, 1.0, 1.0));
  for (double s = 0.0; s < 25.0; s += 0.5) {
    const CameraFrame f = path.frame_at(s);
    ASSERT_LT(glm::length(f.up - expected), 1e-12) << "s = " << s;
    ASSERT_LT(glm::length(f.forward - glm::dvec3(1.0, 0.0, 0.0)), 1e-12) << "s = " << s;
  }
  for (double s = 60.0; s < path.length_mm() - 1.0; s += 0.5) {
    const CameraFrame f = path.frame_at(s);
    EXPECT_NEAR(f.up.z, expected.z, 2e-3) << "s = " << s;
    EXPECT_NEAR(f.up.y, -expected.y, 2e-3) << "s = " << s;
    EXPECT_LT(glm::length(f.forward - glm::dvec3(-1.0, 0.0, 0.0)), 1e-9) << "s = " << s;
  }
}

TEST(CameraPath, ClosedPlanarPathHasNoTotalTwist) {
  for (const glm::dvec3 normal : {glm::dvec3(0, 0, 1), glm::dvec3(1, 2, 3)}) {
    for (const double tilt_deg : {0.0, 30.0, 90.0}) {
      const std::vector<glm::dvec3> p = rounded_rectangle(normal, 0.5);
      const glm::dvec3 n = glm::normalize(normal);
      const glm::dvec3 t0 = glm::normalize(p[1] - p[0]);
      const glm::dvec3 in_plane = glm::cross(n, t0);
      const double tilt = tilt_deg * kPi / 180.0;
      const glm::dvec3 up = std::cos(tilt) * in_plane + std::sin(tilt) * n;
      const CameraPath path(p, up);
      // Zero twist about the tangent: the component along the plane's normal is kept.
      for (std::size_t i = 0; i < path.vertex_count(); ++i) {
        ASSERT_NEAR(glm::dot(path.vertex_frame_u(i), n), std::sin(tilt), 1e-9)
            << "vertex " << i << ", tilt " << tilt_deg << ", normal " << normal.x << " " << normal.y << " " << normal.z;
      }
      // Back at the start: the frame, carried from the end tangent onto the start
      // tangent, is the frame it started with.
      const std::size_t last = path.vertex_count() - 1;
      const glm::dvec3 t_end = path.tangent_at(path.length_mm());
      const glm::dvec3 t_start = path.tangent_at(0.0);
      const glm::dvec3 axis = glm::cross(t_end, t_start);
      const double angle = angle_between(t_end, t_start);
      const glm::dvec3 k = glm::length(axis) > 0.0 ? glm::normalize(axis) : glm::dvec3(0.0);
      const glm::dvec3 u = path.vertex_frame_u(last);
      const glm::dvec3 back = u * std::cos(angle) + glm::cross(k, u) * std::sin(angle) +
                              k * glm::dot(k, u) * (1.0 - std::cos(angle));
      const double twist = std::atan2(glm::dot(glm::cross(path.vertex_frame_u(0), back), t_start),
                                      glm::dot(path.vertex_frame_u(0), back));
      EXPECT_LT(std::abs(twist) * 180.0 / kPi, 1e-6)
          << "tilt " << tilt_deg << ", normal " << normal.x << " " << normal.y << " " << normal.z;
    }
  }
}

TEST(CameraPath, CameraLooksAheadAlongThePath) {
  CameraPathOptions o;
  o.look_ahead_mm = 8.0;
  const std::vector<glm::dvec3> p = corner(4.0, 0.5);
  const CameraPath path(p, {0.0, 1.0, 0.0}, o);
  for (const double s : {0.0, 20.0, 38.0, 41.0, 45.0, 60.0}) {
    const CameraFrame f = path.frame_at(s);
    EXPECT_LT(glm::length(f.position - path.position_at(s)), 1e-12);
    const glm::dvec3 ahead = path.position_at(s + 8.0);
    EXPECT_LT(angle_between(f.forward, ahead - f.position), 1e-9) << "s = " << s;
    EXPECT_LT(glm::length(f.right - glm::cross(f.forward, f.up)), 1e-12);
    const PinholeCamera cam(path.camera_at(s, 70.0, 64, 48));
    EXPECT_LT(glm::length(cam.forward() - f.forward), 1e-12) << "s = " << s;
    EXPECT_LT(glm::length(cam.up() - f.up), 1e-9) << "s = " << s;
    EXPECT_LT(glm::length(cam.right() - f.right), 1e-9) << "s = " << s;
    EXPECT_EQ(cam.width(), 64);
    EXPECT_EQ(cam.params().fov_degrees, 70.0);
  }
  // Past the end the look-ahead point continues along the end tangent.
  const CameraFrame end = path.frame_at(path.length_mm());
  EXPECT_LT(glm::length(end.forward - glm::dvec3(0.0, 0.0, 1.0)), 1e-9);
  EXPECT_LT(glm::length(path.frame_at(path.length_mm() + 5.0).position - p.back()), 1e-12);
}

TEST(CameraPath, FlyThroughStations) {
  EXPECT_EQ(flythrough_stations_by_count(10.0, 1), std::vector<double>({0.0}));
  EXPECT_EQ(flythrough_stations_by_count(10.0, 5), std::vector<double>({0.0, 2.5, 5.0, 7.5, 10.0}));
  EXPECT_EQ(flythrough_stations_by_step(10.0, 2.5), std::vector<double>({0.0, 2.5, 5.0, 7.5, 10.0}));
  EXPECT_EQ(flythrough_stations_by_step(10.0, 3.0), std::vector<double>({0.0, 3.0, 6.0, 9.0}));
  EXPECT_EQ(flythrough_stations_by_step(0.0, 1.0), std::vector<double>({0.0}));
  EXPECT_THROW((void)flythrough_stations_by_count(10.0, 0), InvalidInput);
  EXPECT_THROW((void)flythrough_stations_by_step(10.0, 0.0), InvalidInput);
  EXPECT_THROW((void)flythrough_stations_by_step(10.0, -1.0), InvalidInput);
  EXPECT_THROW((void)flythrough_stations_by_step(1e9, 1e-3), InvalidInput);
  EXPECT_THROW((void)flythrough_stations_by_count(std::nan(""), 3), InvalidInput);
}

TEST(CameraPath, RejectsBadInput) {
  const std::vector<glm::dvec3> line = {{0, 0, 0}, {0, 0, 1}, {0, 0, 2}};
  auto expect_rejected = [](auto&& make, const std::string& word) {
    try {
      make();
      ADD_FAILURE() << "accepted; expected an error about " << word;
    } catch (const InvalidInput& e) {
      EXPECT_NE(std::string(e.what()).find(word), std::string::npos) << e.what();
    }
  };
  expect_rejected([&] { CameraPath(line, {0, 0, 1}); }, "parallel");
  expect_rejected([&] { CameraPath(std::vector<glm::dvec3>{{1, 1, 1}, {1, 1, 1}}, {0, 1, 0}); }, "distinct");
  expect_rejected([&] { CameraPath(std::vector<glm::dvec3>{{0, 0, 0}, {0, 0, std::nan("")}}, {0, 1, 0}); }, "finite");
  CameraPathOptions o;
  o.look_ahead_mm = 0.0;
  expect_rejected([&] { CameraPath(line, {0, 1, 0}, o); }, "look_ahead_mm");
  o = {};
  o.max_look_angle_deg = 120.0;
  expect_rejected([&] { CameraPath(line, {0, 1, 0}, o); }, "max_look_angle_deg");
  // Consecutive duplicates are dropped, not an error.
  const CameraPath dup(std::vector<glm::dvec3>{{0, 0, 0}, {0, 0, 0}, {0, 0, 1}}, {0, 1, 0});
  EXPECT_EQ(dup.vertex_count(), 2u);
  EXPECT_DOUBLE_EQ(dup.length_mm(), 1.0);
}

}  // namespace
}  // namespace colonray
