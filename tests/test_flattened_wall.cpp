// Flattened wall camera: ray geometry, depth of an analytic tube, and the phantom's
// polyps at the row of their arc length and the column of their angle.
#include "render/flattened_wall_camera.h"

#include <algorithm>
#include <cmath>
#include <iostream>
#include <limits>
#include <memory>
#include <numbers>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "features/centerline.h"
#include "meshing/marching_cubes.h"
#include "meshing/surface_mesh.h"
#include "render/film.h"
#include "render/integrator.h"
#include "render/mesh_tracer.h"
#include "render/polyline_nearest.h"
#include "render/shading.h"
#include "src/core/errors.h"
#include "src/phantom/phantom.h"

namespace colonray {
namespace {

constexpr double kPi = std::numbers::pi;

double angle_between(const glm::dvec3& a, const glm::dvec3& b) {
  return std::atan2(glm::length(glm::cross(a, b)), glm::dot(a, b));
}

// Depth is all these tests read; the colour is a constant.
class ConstantShader final : public Shader {
 public:
  glm::vec3 shade(const ShadingPoint&, const ShadingServices&) const override { return glm::vec3(1.0f); }
};

// The depth AOV of `camera` rendered on the mesh path over the −650 HU surface of `volume`.
std::vector<float> render_depth(const Camera& camera, const Volume& volume) {
  const IsoSurface iso = marching_cubes(volume, {});
  MeshBuildReport report;
  const SurfaceMesh mesh = to_surface_mesh(iso, &report);
  EXPECT_EQ(report.rejected_faces, 0u);
  const MeshTracer tracer(mesh);
  ConstantShader shader;
  ShadingServices services;
  services.tracer = &tracer;
  Film film(camera.width(), camera.height());
  film.add_aov("depth");
  render_frame(camera, tracer, shader, services, film, RenderSettings{});
  return film.channel(film.find_channel("depth")).data;
}

std::vector<glm::dvec3> straight_line(double z0, double z1, double step, glm::dvec2 xy = {0.0, 0.0}) {
  std::vector<glm::dvec3> p;
  for (double z = z0; z <= z1 + 1e-9; z += step) p.push_back({xy.x, xy.y, z});
  return p;
}

TEST(FlattenedWall, RaysLeaveThePathOrthogonallyAtConstantAngleSteps) {
  // A curved path (a quarter circle of radius 50 mm in the xz plane).
  std::vector<glm::dvec3> arc;
  for (int i = 0; i <= 200; ++i) {
    const double a = 0.5 * kPi * i / 200.0;
    arc.push_back({50.0 - 50.0 * std::cos(a), 3.0, 50.0 * std::sin(a)});
  }
  const CameraPath path(arc, {0.0, 1.0, 0.0});
  FlattenedWallCameraParams p;
  p.row_step_mm = 0.5;
  p.columns = 72;
  p.angle_offset_deg = 10.0;
  const FlattenedWallCamera cam(path, p);
  EXPECT_EQ(cam.width(), 72);
  EXPECT_EQ(cam.height(), static_cast<int>(std::floor(path.length_mm() / 0.5 + 1e-9)) + 1);
  Ray ray;
  for (int r = 0; r < cam.height(); r += 7) {
    const double s = r * 0.5;
    for (int c = 0; c < cam.width(); ++c) {
      ASSERT_TRUE(cam.generate_ray(c + 0.5, r + 0.5, ray));
      EXPECT_LT(glm::length(ray.origin - path.position_at(s)), 1e-9) << "row " << r;
      EXPECT_NEAR(glm::length(ray.direction), 1.0, 1e-12);
      EXPECT_NEAR(glm::dot(ray.direction, path.tangent_at(s)), 0.0, 1e-12) << "row " << r;
      // The angle from frame_u, measured about the tangent, is the column's.
      const glm::dvec3 u = path.frame_u_at(s), v = glm::cross(path.tangent_at(s), u);
      const double angle = std::atan2(glm::dot(ray.direction, v), glm::dot(ray.direction, u)) * 180.0 / kPi;
      EXPECT_NEAR(std::remainder(angle - (10.0 + 5.0 * c), 360.0), 0.0, 1e-9) << "row " << r << " column " << c;
      EXPECT_EQ(cam.view_plane_normal(ray), ray.direction);
    }
  }
  EXPECT_NEAR(cam.x_of_angle(10.0 + 5.0 * 3), 3.5, 1e-12);
  EXPECT_NEAR(cam.x_of_angle(10.0 - 5.0), 71.5, 1e-12);  // wraps
  EXPECT_NEAR(cam.y_of_arc_length(12.0), 24.5, 1e-12);
  EXPECT_NEAR(cam.arc_length_at(24.5), 12.0, 1e-12);
  EXPECT_FALSE(cam.generate_ray(-0.1, 3.0, ray));
  EXPECT_FALSE(cam.generate_ray(72.0, 3.0, ray));
  EXPECT_FALSE(cam.generate_ray(3.0, cam.height() + 0.1, ray));
}

TEST(FlattenedWall, RejectsBadParameters) {
  const CameraPath path(straight_line(0.0, 10.0, 1.0), {0.0, 1.0, 0.0});
  auto expect_rejected = [&](FlattenedWallCameraParams p, const std::string& word) {
    try {
      FlattenedWallCamera cam(path, p);
      ADD_FAILURE() << "accepted; expected an error about " << word;
    } catch (const InvalidInput& e) {
      EXPECT_NE(std::string(e.what()).find(word), std::string::npos) << e.what();
    }
  };
  FlattenedWallCameraParams p;
  p.row_step_mm = 0.0;
  expect_rejected(p, "row_step_mm");
  p = {};
  p.columns = 0;
  expect_rejected(p, "columns");
  p = {};
  p.s_end_mm = 11.0;
  expect_rejected(p, "arc lengths");
  p = {};
  p.s_begin_mm = 5.0;
  p.s_end_mm = 4.0;
  expect_rejected(p, "arc lengths");
  p = {};
  p.row_step_mm = 1e-4;
  expect_rejected(p, "rows");
}

// An air cylinder of nominal radius R along z (blurred edge, as the phantom), closed by
// tissue beyond |z| = 30 mm.
Volume cylinder_volume(double radius) {
  VolumeGeometry g;
  g.dims = {72, 72, 90};
  g.spacing = {0.7, 0.7, 0.8};
  g.origin = -0.5 * glm::dvec3(g.dims - 1) * g.spacing;
  Volume v(g, 40.0f);
  for (int k = 0; k < g.dims.z; ++k)
    for (int j = 0; j < g.dims.y; ++j)
      for (int i = 0; i < g.dims.x; ++i) {
        const glm::dvec3 p = g.world_from_voxel(glm::dvec3(i, j, k));
        const double d = std::max(std::hypot(p.x, p.y) - radius, std::abs(p.z) - 30.0);
        v.at(i, j, k) = static_cast<float>(-1000.0 + 1040.0 * 0.5 * std::erfc(-d / (0.6 * std::sqrt(2.0))));
      }
  return v;
}

TEST(FlattenedWall, DepthOfACylinderSeenFromAnOffAxisPath) {
  // The −650 HU surface of the blurred cylinder lies 0.25 mm inside the nominal radius.
  const double radius = 18.0, wall = radius - 0.2527;
  const Volume v = cylinder_volume(radius);
  const double dx = 4.0;  // path offset from the axis along x
  const CameraPath path(straight_line(-20.0, 20.0, 1.0, {dx, 0.0}), {1.0, 0.0, 0.0});
  FlattenedWallCameraParams p;
  p.columns = 90;
  const FlattenedWallCamera cam(path, p);
  const std::vector<float> depth = render_depth(cam, v);
  double worst = 0.0;
  for (int r = 0; r < cam.height(); ++r) {
    for (int c = 0; c < cam.width(); ++c) {
      Ray ray;
      ASSERT_TRUE(cam.generate_ray(c + 0.5, r + 0.5, ray));
      // Ray from (dx, 0) in direction (cos a, sin a) meets the circle of radius `wall`.
      const double a = std::atan2(ray.direction.y, ray.direction.x);
      const double t = -dx * std::cos(a) + std::sqrt(wall * wall - dx * dx * std::sin(a) * std::sin(a));
      const double got = depth[static_cast<std::size_t>(r) * static_cast<std::size_t>(cam.width()) + static_cast<std::size_t>(c)];
      worst = std::max(worst, std::abs(got - t));
      ASSERT_NEAR(got, t, 0.1) << "row " << r << " column " << c << " (angle " << cam.angle_deg_at(c + 0.5) << ")";
    }
  }
  std::cout << "cylinder depth: worst error " << worst << " mm\n";
  // Column 0 looks along frame_u = +x: the wall at wall − dx.
  EXPECT_NEAR(depth[0], wall - dx, 0.1);
}

// ---------------------------------------------------------------------------------
// Bent rays and area scaling (thesis §3.3.2)

// Air where sdf(p) < 0 (tissue beyond), the phantom's blurred edge; spacing h, box lo..hi.
template <typename Sdf>
std::shared_ptr<const Volume> field_volume(const glm::dvec3& lo, const glm::dvec3& hi, double h, Sdf sdf) {
  VolumeGeometry g;
  g.dims = glm::ivec3(glm::ceil((hi - lo) / h)) + 1;
  g.spacing = glm::dvec3(h);
  g.origin = lo;
  auto v = std::make_shared<Volume>(g, 40.0f);
  for (int k = 0; k < g.dims.z; ++k)
    for (int j = 0; j < g.dims.y; ++j)
      for (int i = 0; i < g.dims.x; ++i) {
        const double d = sdf(g.world_from_voxel(glm::dvec3(i, j, k)));
        v->at(i, j, k) = static_cast<float>(-1000.0 + 1040.0 * 0.5 * std::erfc(-d / (0.6 * std::sqrt(2.0))));
      }
  return v;
}

TEST(FlattenedWall, BentRaysAreTheStraightRaysWithinThePathsReach) {
  // An off-axis straight path in a cylinder: D's gradient is every ray's own direction,
  // so the bent ray is the straight one.
  auto v = std::make_shared<const Volume>(cylinder_volume(18.0));
  const CameraPath path(straight_line(-20.0, 20.0, 1.0, {4.0, 0.0}), {1.0, 0.0, 0.0});
  FlattenedWallCameraParams p;
  p.columns = 36;
  p.row_step_mm = 4.0;
  const FlattenedWallCamera straight(path, p);
  p.bent_rays = true;
  const FlattenedWallCamera bent(path, p, {v, -650.0f});
  ASSERT_EQ(bent.width(), straight.width());
  ASSERT_EQ(bent.height(), straight.height());
  for (int r = 0; r < bent.height(); ++r) {
    for (int c = 0; c < bent.width(); ++c) {
      Ray a, b;
      ASSERT_TRUE(straight.generate_ray(c + 0.5, r + 0.5, a));
      ASSERT_TRUE(bent.generate_ray(c + 0.5, r + 0.5, b)) << r << "," << c;
      EXPECT_NEAR(glm::length(b.origin - a.origin), 0.0, 1e-12) << r << "," << c;
      EXPECT_NEAR(glm::dot(a.direction, b.direction), 1.0, 1e-12) << r << "," << c;
    }
  }
}

TEST(FlattenedWall, BentRaysFollowTheRidgeOfTheDistanceWhereStraightRaysCross) {
  // A 330° arc of radius 5 mm in z = 0 inside an air ball of radius 20 mm. A ray leaving
  // the middle of the arc inwards, tilted 30° up, crosses the arc's axis (the ridge of D,
  // equidistant to the whole arc) and then nears the far side of the arc: straight, it
  // meets the ball there; bent, it turns up the axis and meets the ball near its pole.
  auto v = field_volume(glm::dvec3(-23.0), glm::dvec3(23.0), 0.8, [](const glm::dvec3& q) { return glm::length(q) - 20.0; });
  std::vector<glm::dvec3> arc;
  for (double a = -165.0; a <= 165.0 + 1e-9; a += 2.0) {
    arc.emplace_back(5.0 * std::cos(a * kPi / 180.0), 5.0 * std::sin(a * kPi / 180.0), 0.0);
  }
  const CameraPath path(arc, {0.0, 0.0, 1.0});
  FlattenedWallCameraParams p;
  p.columns = 72;
  p.s_begin_mm = 0.5 * path.length_mm();
  p.s_end_mm = p.s_begin_mm;
  const FlattenedWallCamera straight(path, p);
  p.bent_rays = true;
  const FlattenedWallCamera bent(path, p, {v, -650.0f});
  const glm::dvec3 want = glm::normalize(glm::dvec3(-std::cos(kPi / 6.0), 0.0, std::sin(kPi / 6.0)));
  int column = 0;
  double best = -2.0;
  for (int c = 0; c < straight.width(); ++c) {
    Ray ray;
    ASSERT_TRUE(straight.generate_ray(c + 0.5, 0.5, ray));
    if (glm::dot(ray.direction, want) > best) best = glm::dot(ray.direction, want), column = c;
  }
  ASSERT_GT(best, 0.99);
  const IsoSurface iso = marching_cubes(*v, {});
  const MeshTracer tracer(to_surface_mesh(iso));
  const PolylineNearest nearest(path.vertices());
  Ray a, b;
  ASSERT_TRUE(straight.generate_ray(column + 0.5, 0.5, a));
  ASSERT_TRUE(bent.generate_ray(column + 0.5, 0.5, b));
  SurfaceHit ha, hb;
  tracer.intersect(std::span<const Ray>(&a, 1), std::span<SurfaceHit>(&ha, 1));
  tracer.intersect(std::span<const Ray>(&b, 1), std::span<SurfaceHit>(&hb, 1));
  ASSERT_TRUE(ha.hit && hb.hit);
  std::cout << "straight hit " << ha.position.x << " " << ha.position.y << " " << ha.position.z << ", bent hit "
            << hb.position.x << " " << hb.position.y << " " << hb.position.z << "\n";
  EXPECT_LT(std::hypot(hb.position.x, hb.position.y), 3.0) << "the bent ray climbed the axis";
  EXPECT_GT(hb.position.z, 15.0);
  EXPECT_GT(nearest.nearest(hb.position).distance_mm, nearest.nearest(ha.position).distance_mm + 3.0)
      << "the bent ray ends farther from the path";
}

TEST(FlattenedWall, AreaScalingKeepsAreasComparableOnACone) {
  // A cone whose radius doubles (6 to 12 mm) along a straight path: without scaling a
  // pixel covers wall in proportion to the radius; with it every pixel covers about
  // pixel_mm² of wall.
  auto v = field_volume(glm::dvec3(-16.0, -16.0, -30.0), glm::dvec3(16.0, 16.0, 30.0), 0.6, [](const glm::dvec3& q) {
    return std::max(std::hypot(q.x, q.y) - (9.0 + 0.15 * q.z), std::abs(q.z) - 26.0);
  });
  const CameraPath path(straight_line(-20.0, 20.0, 1.0), {1.0, 0.0, 0.0});
  FlattenedWallCameraParams p;
  p.columns = 120;
  p.row_step_mm = 0.5;
  const FlattenedWallCamera plain(path, p);
  p.area_scaling = true;
  const FlattenedWallCamera scaled(path, p, {v, -650.0f});
  const IsoSurface iso = marching_cubes(*v, {});
  const MeshTracer tracer(to_surface_mesh(iso));
  const WallAreaStats a = wall_area_per_pixel(plain, tracer);
  const WallAreaStats b = wall_area_per_pixel(scaled, tracer);
  std::cout << "cone: unscaled p10/p50/p90 " << a.p10_mm2 << " " << a.median_mm2 << " " << a.p90_mm2 << " spread "
            << a.spread << "; scaled " << b.p10_mm2 << " " << b.median_mm2 << " " << b.p90_mm2 << " spread " << b.spread
            << " (pixel " << scaled.pixel_mm() << " mm, " << scaled.width() << " x " << scaled.height() << ")\n";
  EXPECT_GT(a.spread, 1.6);
  EXPECT_LT(b.spread, 1.25);
  EXPECT_NEAR(b.median_mm2, scaled.pixel_mm() * scaled.pixel_mm(), 0.1 * scaled.pixel_mm() * scaled.pixel_mm());
  // The widest row spans the wide end's circumference.
  const double wall_radius = 12.0 - 0.25;
  EXPECT_NEAR(scaled.width() * scaled.pixel_mm(), 2.0 * kPi * wall_radius, 0.1 * 2.0 * kPi * wall_radius);
}

// ---------------------------------------------------------------------------------
// Phantom polyps

struct PolypFinding {
  double row = 0.0, column = 0.0;  // where the relative depth is smallest
  double relative_depth = 0.0;     // mm, negative: nearer than its row's surroundings
};

// Relative depth: depth minus the median depth of the same row within ±40 columns (a
// full-ring fold lowers whole rows and cancels; a polyp, a few tens of degrees wide,
// stands out). Searched within ±search_rows and ±search_cols of (row, col).
PolypFinding find_bump(const std::vector<float>& depth, int width, int height, double row, double col,
                       int search_rows, int search_cols) {
  PolypFinding best;
  best.relative_depth = std::numeric_limits<double>::infinity();
  auto at = [&](int r, int c) {
    c = ((c % width) + width) % width;
    return static_cast<double>(depth[static_cast<std::size_t>(r) * static_cast<std::size_t>(width) + static_cast<std::size_t>(c)]);
  };
  const int r0 = static_cast<int>(std::floor(row)), c0 = static_cast<int>(std::floor(col));
  std::vector<double> ring;
  for (int r = std::max(0, r0 - search_rows); r <= std::min(height - 1, r0 + search_rows); ++r) {
    for (int c = c0 - search_cols; c <= c0 + search_cols; ++c) {
      ring.clear();
      for (int k = -40; k <= 40; ++k) ring.push_back(at(r, c + k));
      std::nth_element(ring.begin(), ring.begin() + 40, ring.end());
      const double rel = at(r, c) - ring[40];
      if (rel < best.relative_depth) best = {r + 0.5, c + 0.5, rel};
    }
  }
  return best;
}

class FlattenedWallPhantom : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    PhantomParams params;
    params.size = PhantomSize::kSmall;
    params.seed = 1;
    phantom_ = std::make_unique<Phantom>(make_phantom(params));
  }
  static void TearDownTestSuite() { phantom_.reset(); }
  static std::unique_ptr<Phantom> phantom_;
};
std::unique_ptr<Phantom> FlattenedWallPhantom::phantom_;

void expect_polyps_found(const FlattenedWallCamera& cam, const std::vector<float>& depth,
                         const std::vector<std::pair<const LesionTruth*, glm::dvec2>>& expected,
                         const std::string& what) {
  ASSERT_GE(expected.size(), 2u) << what;
  for (const auto& [lesion, rc] : expected) {
    const double row = rc.y, col = rc.x;
    const PolypFinding f = find_bump(depth, cam.width(), cam.height(), row, col, 8, 25);
    const double dcol = std::remainder(f.column - col, static_cast<double>(cam.width()));
    std::cout << what << ": " << lesion->id << " (" << lesion_kind_name(lesion->kind) << ", height "
              << lesion->height_mm << " mm) expected at row " << row << " column " << col << ", found at row "
              << f.row << " column " << f.column << ", relative depth " << f.relative_depth << " mm\n";
    // Within 2 mm of arc length and 5 degrees: a fraction of the polyp (6-7 mm wide).
    EXPECT_NEAR(f.row, row, 2.0 / cam.params().row_step_mm) << what << ": " << lesion->id;
    EXPECT_NEAR(dcol, 0.0, 5.0 * cam.width() / 360.0) << what << ": " << lesion->id;
    EXPECT_LT(f.relative_depth, -0.4 * lesion->height_mm) << what << ": " << lesion->id;
  }
}

TEST_F(FlattenedWallPhantom, PolypsAppearAtTheirArcLengthAndAngleOnTheTruthCenterline) {
  const PhantomTruth& t = phantom_->truth;
  std::vector<glm::dvec3> line;
  for (const CenterlinePoint& c : t.centerline) line.push_back(c.position);
  // The truth's angles are measured in its rotation-minimising frame from frame_u at the
  // start; the camera's frame starts from the same vector.
  const CameraPath path(line, t.centerline.front().frame_u);
  // The camera's frame agrees with the truth's along the whole centerline.
  for (const CenterlinePoint& c : t.centerline) {
    ASSERT_LT(angle_between(path.frame_u_at(c.arc_length_mm), c.frame_u) * 180.0 / kPi, 0.2)
        << "arc length " << c.arc_length_mm;
  }
  FlattenedWallCameraParams p;
  p.row_step_mm = 0.5;
  p.columns = 360;
  const FlattenedWallCamera cam(path, p);
  const std::vector<float> depth = render_depth(cam, phantom_->volume);
  std::size_t misses = 0;
  for (float d : depth) misses += std::isinf(d);
  EXPECT_EQ(misses, 0u) << "every ray from inside the closed lumen hits the wall";
  std::vector<std::pair<const LesionTruth*, glm::dvec2>> expected;
  for (const LesionTruth& l : t.lesions) {
    if (l.kind == LesionKind::kFlat) continue;
    expected.push_back({&l, {cam.x_of_angle(l.angle_deg), cam.y_of_arc_length(l.arc_length_mm)}});
  }
  expect_polyps_found(cam, depth, expected, "truth centerline");
}

TEST_F(FlattenedWallPhantom, PolypsAppearWhereTheExtractedCenterlineSeesThem) {
  // The real use: the camera on the extracted centerline. A polyp's expected place is
  // the arc length of its wall point projected onto the extracted path and the angle
  // of the wall point about the path in the camera's own frame.
  const Centerline c = extract_centerline(phantom_->volume);
  const std::vector<glm::dvec3> line = c.positions();
  const CameraPath path(line, {0.0, -1.0, 0.0});
  FlattenedWallCameraParams p;
  p.row_step_mm = 0.5;
  p.columns = 360;
  const FlattenedWallCamera cam(path, p);
  const std::vector<float> depth = render_depth(cam, phantom_->volume);
  std::vector<std::pair<const LesionTruth*, glm::dvec2>> expected;
  for (const LesionTruth& l : phantom_->truth.lesions) {
    if (l.kind == LesionKind::kFlat) continue;
    // The wall point seen straight on: the path point whose normal plane holds it, near
    // the path point nearest to it.
    double near_s = 0.0, nearest = std::numeric_limits<double>::infinity();
    for (double s = 0.0; s <= path.length_mm(); s += 0.05) {
      const double dist = glm::length(l.wall_point - path.position_at(s));
      if (dist < nearest) nearest = dist, near_s = s;
    }
    double best_s = near_s, best = std::numeric_limits<double>::infinity();
    for (double s = std::max(0.0, near_s - 15.0); s <= std::min(path.length_mm(), near_s + 15.0); s += 0.05) {
      const double along = std::abs(glm::dot(l.wall_point - path.position_at(s), path.tangent_at(s)));
      if (along < best) best = along, best_s = s;
    }
    const glm::dvec3 d = l.wall_point - path.position_at(best_s);
    const glm::dvec3 u = path.frame_u_at(best_s), v = glm::cross(path.tangent_at(best_s), u);
    const double angle = std::atan2(glm::dot(d, v), glm::dot(d, u)) * 180.0 / kPi;
    expected.push_back({&l, {cam.x_of_angle(angle), cam.y_of_arc_length(best_s)}});
  }
  expect_polyps_found(cam, depth, expected, "extracted centerline");
}

}  // namespace
}  // namespace colonray
