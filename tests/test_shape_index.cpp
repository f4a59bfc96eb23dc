#include "features/shape_index.h"

#include <cmath>
#include <limits>
#include <numbers>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "meshing/surface_mesh.h"
#include "src/core/errors.h"
#include "src/core/parallel.h"
#include "tests/curvature_fixtures.h"

namespace colonray {
namespace {

using testing::AirCylinder;
using testing::AirSphere;
using testing::AnalyticShape;
using testing::TissueEllipsoid;
using testing::TissueHalfSpace;
using testing::TissueSphere;
using testing::TissueTorus;

std::string describe(const VolumeGeometry& g) {
  std::ostringstream out;
  out << "grid " << g.dims.x << " x " << g.dims.y << " x " << g.dims.z << ", spacing "
      << g.spacing.x << " x " << g.spacing.y << " x " << g.spacing.z << " mm, det(direction) "
      << glm::determinant(g.direction);
  return out.str();
}

TEST(ShapeIndexFunction, NamedShapesAndPlanarPoints) {
  const double k = 0.1;
  EXPECT_DOUBLE_EQ(shape_index(-k, -k), 0.0);    // cup
  EXPECT_DOUBLE_EQ(shape_index(0.0, -k), 0.25);  // rut
  EXPECT_DOUBLE_EQ(shape_index(k, -k), 0.5);     // saddle
  EXPECT_DOUBLE_EQ(shape_index(k, 0.0), 0.75);   // ridge
  EXPECT_DOUBLE_EQ(shape_index(k, k), 1.0);      // cap
  EXPECT_DOUBLE_EQ(shape_index(-k, k), 0.5);     // order does not matter
  EXPECT_DOUBLE_EQ(shape_index(0.0, k), 0.75);
  EXPECT_DOUBLE_EQ(shape_index(0.0, 0.0), 0.5);    // planar
  EXPECT_DOUBLE_EQ(shape_index(1e-8, 3e-9), 0.5);  // below kPlanarCurvedness
  EXPECT_DOUBLE_EQ(curvedness(0.0, 0.0), 0.0);
  EXPECT_DOUBLE_EQ(curvedness(k, k), k);
  EXPECT_DOUBLE_EQ(curvedness(0.0, -k), k / std::sqrt(2.0));
  // Monotone in the angle, inside [0, 1].
  double last = -1.0;
  for (int i = 0; i <= 100; ++i) {
    // k1 − k2 = 2 cos a >= 0, k1 + k2 = 2 sin a: SI = 1/2 + a/π.
    const double a = -0.5 * std::numbers::pi + std::numbers::pi * i / 100.0;
    const double si = shape_index(std::cos(a) + std::sin(a), std::sin(a) - std::cos(a));
    EXPECT_NEAR(si, i == 50 ? 0.5 : 0.5 + a / std::numbers::pi, 1e-12) << a;
    EXPECT_GE(si, 0.0) << a;
    EXPECT_LE(si, 1.0) << a;
    EXPECT_GE(si, last - 1e-12) << a;
    last = si;
  }
}

// f = c + b·(x − x0) + ½ (x − x0)ᵀ A (x − x0) on a rotated, reflected, anisotropic grid:
// smoothing leaves gradient and Hessian of a quadratic unchanged, so the evaluator must
// return them exactly (up to float storage), whatever the sub-voxel position.
TEST(VolumetricCurvature, QuadraticFieldDerivativesInWorldSpace) {
  glm::dmat3 direction = testing::rotation({0.3, -0.5, 0.8}, 37.0);
  direction[1] = -direction[1];  // a reflection: det = −1
  const glm::dvec3 x0(12.0, -40.0, 300.0);
  const VolumeGeometry g = testing::grid_around(x0, 12.0, {0.7, 0.8, 1.25}, direction);
  const glm::dvec3 b(3.0, -2.0, 5.0);
  const glm::dmat3 a(2.0, 0.5, -0.3, 0.5, -1.0, 0.7, -0.3, 0.7, 1.5);  // symmetric
  Volume v(g, 0.0f);
  for (int k = 0; k < g.dims.z; ++k)
    for (int j = 0; j < g.dims.y; ++j)
      for (int i = 0; i < g.dims.x; ++i) {
        const glm::dvec3 d = g.world_from_voxel(glm::dvec3(i, j, k)) - x0;
        v.at(i, j, k) = static_cast<float>(100.0 + glm::dot(b, d) + 0.5 * glm::dot(d, a * d));
      }
  const VolumetricCurvature curvature(v, VolumetricCurvatureOptions{.sigma_mm = 1.0});
  for (const glm::dvec3& offset : {glm::dvec3(0.0), glm::dvec3(0.31, -0.77, 0.43),
                                   glm::dvec3(-2.2, 1.9, 3.05), glm::dvec3(4.1, 0.2, -3.3)}) {
    const CurvatureSample s = curvature.at(x0 + offset);
    const glm::dvec3 g_true = b + a * offset;
    for (int r = 0; r < 3; ++r) {
      EXPECT_NEAR(s.gradient[r], g_true[r], 2e-3)
          << "offset " << offset.x << " " << offset.y << " " << offset.z << " component " << r
          << "; " << describe(g);
      for (int c = 0; c < 3; ++c) {
        EXPECT_NEAR(s.hessian[c][r], a[c][r], 2e-3)
            << "offset " << offset.x << " " << offset.y << " " << offset.z << " entry " << r << c
            << "; " << describe(g);
      }
    }
  }
}

struct Accuracy {
  std::size_t vertices = 0;
  double median_si_error = 0.0;  // |SI − SI_true|
  double median_cv_error = 0.0;  // |CV − CV_true| / CV_true
  double p90_si_error = 0.0;
  double p90_cv_error = 0.0;
  double median_k1_error = 0.0;  // |k1 − k1_true| · R_min (relative to the largest curvature)
  std::string text() const {
    std::ostringstream out;
    out << vertices << " vertices: SI error median " << median_si_error << " (p90 " << p90_si_error
        << "), CV relative error median " << median_cv_error << " (p90 " << p90_cv_error << ")";
    return out.str();
  }
};

// Volumetric curvature at the mesh vertices at least `margin` mm inside the grid, against
// the analytic curvatures of the level set through each vertex.
Accuracy volumetric_accuracy(const AnalyticShape& shape, const Volume& v, double sigma_mm,
                             double margin) {
  SurfaceMesh mesh = testing::extract_surface(v);
  const CurvatureReport report =
      compute_volumetric_curvature(v, mesh, VolumetricCurvatureOptions{.sigma_mm = sigma_mm});
  EXPECT_EQ(report.vertices, mesh.n_vertices());
  EXPECT_EQ(report.undefined, 0u) << shape.name();
  const auto si = *find_vertex_property<float>(mesh, vertex_property::kShapeIndex);
  const auto cv = *find_vertex_property<float>(mesh, vertex_property::kCurvedness);
  std::vector<double> si_err, cv_err;
  for (const auto vh : mesh.vertices()) {
    const auto& q = mesh.point(vh);
    const glm::dvec3 p(q[0], q[1], q[2]);
    if (!testing::inside_by(v.geometry(), p, margin)) continue;
    const testing::Curvatures c = shape.curvatures(p);
    si_err.push_back(std::abs(mesh.property(si, vh) - shape_index(c.k1, c.k2)));
    const double cv_true = curvedness(c.k1, c.k2);
    cv_err.push_back(std::abs(mesh.property(cv, vh) - cv_true) / cv_true);
  }
  Accuracy a;
  a.vertices = si_err.size();
  a.median_si_error = testing::median(si_err);
  a.median_cv_error = testing::median(cv_err);
  a.p90_si_error = testing::percentile(si_err, 0.9);
  a.p90_cv_error = testing::percentile(cv_err, 0.9);
  return a;
}

// Margin: the filter reaches 4σ; beyond it the replicated border is seen.
constexpr double kMargin = 5.0;

TEST(VolumetricCurvature, TissueSphereSeenFromAirIsACap) {
  const glm::dvec3 c(-31.3, 17.9, 402.6);
  for (const double sigma : {1.0, 2.0}) {
    for (const bool rotated : {false, true}) {
      glm::dmat3 direction(1.0);
      if (rotated) {
        direction = testing::rotation({1.0, 2.0, -0.5}, 23.0);
        direction[2] = -direction[2];
      }
      const double r = 8.0;
      const TissueSphere shape(c, r);
      const Volume v = testing::make_ct_volume(
          testing::grid_around(c + glm::dvec3(0.21, -0.13, 0.37), r + 3.0 * sigma + kMargin,
                               {0.7, 0.7, 1.0}, direction),
          shape);
      const Accuracy a = volumetric_accuracy(shape, v, sigma, 0.0);
      const std::string what = shape.name() + ", sigma " + std::to_string(sigma) + ", " +
                               describe(v.geometry()) + ": " + a.text();
      ASSERT_GT(a.vertices, 1000u) << what;
      EXPECT_LT(a.median_si_error, 0.02) << what;
      EXPECT_LT(a.median_cv_error, 0.05) << what;
      // Not only the median: a sphere is the easy case.
      EXPECT_LT(a.p90_si_error, 0.02) << what;
      EXPECT_LT(a.p90_cv_error, 0.05) << what;
      RecordProperty(
          "sphere_" + std::to_string(static_cast<int>(sigma)) + (rotated ? "_rotated" : ""),
          a.text());
    }
  }
}

TEST(VolumetricCurvature, SignConventionNormalAndUmbilicDirections) {
  const glm::dvec3 c(5.0, 6.0, 7.0);
  const double r = 10.0;
  const Volume v = testing::make_ct_volume(testing::grid_around(c, r + 8.0), TissueSphere(c, r));
  const VolumetricCurvature curvature(v);
  // The −650 HU iso-surface lies 0.253 mm into the air: at r + 0.253.
  const double r_iso = r - 0.6 * (-0.42158);  // Φ⁻¹(350/1040) = −0.42158
  for (const glm::dvec3& dir : {glm::dvec3(1, 0, 0), glm::normalize(glm::dvec3(1, -2, 3)),
                                glm::normalize(glm::dvec3(-1, -1, -1))}) {
    const CurvatureSample s = curvature.at(c + r_iso * dir);
    ASSERT_TRUE(s.defined);
    EXPECT_GT(s.value, -1000.0);
    EXPECT_LT(s.value, 40.0);
    EXPECT_LT(glm::dot(s.gradient, dir), 0.0) << "HU grows into the tissue";
    EXPECT_NEAR(s.k1, 1.0 / r_iso, 0.02 / r_iso) << "k1 positive: a cap (DESIGN.md)";
    EXPECT_NEAR(s.k2, 1.0 / r_iso, 0.02 / r_iso);
    EXPECT_NEAR(s.shape_index, 1.0, 0.005);
    EXPECT_NEAR(s.curvedness, 1.0 / r_iso, 0.02 / r_iso);
    EXPECT_GT(glm::dot(s.normal, dir), 0.9999) << "normal into the lumen (air, outside)";
    // Umbilic: any tangent pair, but unit, tangent and right-handed.
    EXPECT_NEAR(glm::length(s.k1_direction), 1.0, 1e-12);
    EXPECT_NEAR(glm::length(s.k2_direction), 1.0, 1e-12);
    EXPECT_NEAR(glm::dot(s.k1_direction, s.normal), 0.0, 1e-12);
    EXPECT_NEAR(glm::dot(s.k2_direction, s.normal), 0.0, 1e-12);
    EXPECT_NEAR(glm::dot(glm::cross(s.k1_direction, s.k2_direction), s.normal), 1.0, 1e-12);
  }
}

TEST(VolumetricCurvature, AirSphereSeenFromInsideIsACup) {
  const glm::dvec3 c(100.2, -50.7, -20.1);
  const double r = 9.0;
  const AirSphere shape(c, r);
  const Volume v = testing::make_ct_volume(testing::grid_around(c, r + 3.0 + kMargin), shape);
  const Accuracy a = volumetric_accuracy(shape, v, 1.0, 0.0);
  const std::string what = shape.name() + ", " + describe(v.geometry()) + ": " + a.text();
  ASSERT_GT(a.vertices, 1000u) << what;
  EXPECT_LT(a.median_si_error, 0.02) << what;
  EXPECT_LT(a.median_cv_error, 0.05) << what;
  // The 90th percentile too: a median passes with a wrong region (a saddle side, a
  // flipped rut) of up to half the vertices.
  EXPECT_LT(a.p90_si_error, 0.02) << what;
  EXPECT_LT(a.p90_cv_error, 0.05) << what;
  RecordProperty("air_sphere", a.text());
}

TEST(VolumetricCurvature, ObliqueAirCylinderIsARut) {
  const glm::dvec3 c(3.3, -7.1, 55.5);
  const glm::dvec3 axis = glm::normalize(glm::dvec3(1.0, 0.6, 0.8));
  const double r = 9.0;
  const AirCylinder shape(c, axis, r);
  const Volume v = testing::make_ct_volume(testing::grid_around(c, r + 3.0 + kMargin), shape);
  const Accuracy a = volumetric_accuracy(shape, v, 1.0, kMargin);
  const std::string what = shape.name() + ", " + describe(v.geometry()) + ": " + a.text();
  ASSERT_GT(a.vertices, 500u) << what;
  EXPECT_LT(a.median_si_error, 0.02) << what;
  EXPECT_LT(a.median_cv_error, 0.05) << what;
  // The 90th percentile too: a median passes with a wrong region (a saddle side, a
  // flipped rut) of up to half the vertices.
  EXPECT_LT(a.p90_si_error, 0.02) << what;
  EXPECT_LT(a.p90_cv_error, 0.05) << what;
  RecordProperty("cylinder", a.text());

  // The principal directions: k1 (= 0) along the axis, k2 around it.
  SurfaceMesh mesh = testing::extract_surface(v);
  compute_volumetric_curvature(v, mesh,
                               VolumetricCurvatureOptions{.write_principal_directions = true});
  const auto d1 = *find_vertex_property<OpenMesh::Vec3f>(mesh, vertex_property::kK1Direction);
  const auto d2 = *find_vertex_property<OpenMesh::Vec3f>(mesh, vertex_property::kK2Direction);
  std::vector<double> along;
  for (const auto vh : mesh.vertices()) {
    const auto& q = mesh.point(vh);
    if (!testing::inside_by(v.geometry(), glm::dvec3(q[0], q[1], q[2]), kMargin)) continue;
    const auto& a1 = mesh.property(d1, vh);
    const auto& a2 = mesh.property(d2, vh);
    const auto& n = mesh.normal(vh);
    EXPECT_NEAR(a1.norm(), 1.0f, 1e-5f);
    EXPECT_NEAR(a2.norm(), 1.0f, 1e-5f);
    EXPECT_NEAR(OpenMesh::dot(a1, n), 0.0f, 1e-5f) << "tangent to the vertex normal";
    EXPECT_NEAR(OpenMesh::dot(a1, a2), 0.0f, 1e-5f);
    along.push_back(std::abs(a1[0] * axis.x + a1[1] * axis.y + a1[2] * axis.z));
  }
  EXPECT_GT(testing::median(along), 0.995) << "k1 direction along the cylinder axis";
}

TEST(VolumetricCurvature, TorusPerPointCurvatures) {
  const glm::dvec3 c(-12.4, 33.3, 210.2);
  const TissueTorus shape(c, {0.0, 0.0, 1.0}, 16.0, 8.0);
  VolumeGeometry g = testing::grid_around(c, 16.0 + 8.0 + 3.0 + kMargin);
  // The torus is flat: 8 mm tube, so z needs only ±(8 + 3 + margin).
  const int nz = static_cast<int>(std::ceil(2.0 * (8.0 + 3.0 + kMargin) / g.spacing.z)) + 1;
  g.origin.z = c.z - 0.5 * (nz - 1) * g.spacing.z;
  g.dims.z = nz;
  const Volume v = testing::make_ct_volume(g, shape);
  const Accuracy a = volumetric_accuracy(shape, v, 1.0, 0.0);
  const std::string what = shape.name() + ", " + describe(v.geometry()) + ": " + a.text();
  ASSERT_GT(a.vertices, 5000u) << what;
  EXPECT_LT(a.median_si_error, 0.02) << what;
  EXPECT_LT(a.median_cv_error, 0.05) << what;
  // The 90th percentile too: a median passes with a wrong region (a saddle side, a
  // flipped rut) of up to half the vertices.
  EXPECT_LT(a.p90_si_error, 0.02) << what;
  EXPECT_LT(a.p90_cv_error, 0.05) << what;
  RecordProperty("torus", a.text());
}

TEST(VolumetricCurvature, EllipsoidPerPointCurvatures) {
  const glm::dvec3 c(40.0, -20.0, 120.0);
  const TissueEllipsoid shape(c, testing::rotation({0.2, 1.0, 0.4}, 31.0), {14.0, 12.0, 11.0},
                              12.0);
  const Volume v = testing::make_ct_volume(testing::grid_around(c, 14.0 + 3.0 + kMargin), shape);
  const Accuracy a = volumetric_accuracy(shape, v, 1.0, 0.0);
  const std::string what = shape.name() + ", " + describe(v.geometry()) + ": " + a.text();
  ASSERT_GT(a.vertices, 3000u) << what;
  EXPECT_LT(a.median_si_error, 0.02) << what;
  EXPECT_LT(a.median_cv_error, 0.05) << what;
  // The 90th percentile too: a median passes with a wrong region (a saddle side, a
  // flipped rut) of up to half the vertices.
  EXPECT_LT(a.p90_si_error, 0.02) << what;
  EXPECT_LT(a.p90_cv_error, 0.05) << what;
  RecordProperty("ellipsoid", a.text());
}

TEST(VolumetricCurvature, PlanarAndConstantFieldsAreFiniteAndDefined) {
  // A tilted plane: curvature essentially zero, everything finite.
  const glm::dvec3 p0(1.0, 2.0, 3.0);
  const TissueHalfSpace plane(p0, {0.3, -0.5, 0.8});
  const Volume v = testing::make_ct_volume(testing::grid_around(p0, 15.0), plane);
  SurfaceMesh mesh = testing::extract_surface(v);
  const CurvatureReport report = compute_volumetric_curvature(
      v, mesh, VolumetricCurvatureOptions{.write_principal_directions = true});
  EXPECT_EQ(report.undefined, 0u);
  const auto si = *find_vertex_property<float>(mesh, vertex_property::kShapeIndex);
  const auto cv = *find_vertex_property<float>(mesh, vertex_property::kCurvedness);
  const auto d1 = *find_vertex_property<OpenMesh::Vec3f>(mesh, vertex_property::kK1Direction);
  std::size_t checked = 0;
  for (const auto vh : mesh.vertices()) {
    const auto& q = mesh.point(vh);
    const float s = mesh.property(si, vh), k = mesh.property(cv, vh);
    ASSERT_TRUE(std::isfinite(s) && std::isfinite(k)) << "vertex " << vh.idx();
    ASSERT_GE(s, 0.0f);
    ASSERT_LE(s, 1.0f);
    ASSERT_NEAR(mesh.property(d1, vh).norm(), 1.0f, 1e-5f);
    if (!testing::inside_by(v.geometry(), glm::dvec3(q[0], q[1], q[2]), kMargin)) continue;
    ++checked;
    // The fixture's 0.6 mm edge sampled at 0.7 mm aliases slightly along the oblique plane
    // (about 0.03 HU ripples), which reads as radii of curvature of metres.
    EXPECT_LT(k, 1e-3f) << "vertex " << vh.idx() << ": radius of curvature below 1 m on a plane";
  }
  EXPECT_GT(checked, 300u);

  // A constant volume: no gradient, no surface direction. Planar values, reported.
  const Volume flat(testing::grid_around(p0, 6.0), -1000.0f);
  const CurvatureSample s = volumetric_curvature(flat, p0);
  EXPECT_FALSE(s.defined);
  EXPECT_EQ(s.shape_index, 0.5);
  EXPECT_EQ(s.curvedness, 0.0);
  EXPECT_EQ(s.k1, 0.0);
  EXPECT_EQ(s.k2, 0.0);
  EXPECT_EQ(s.normal, glm::dvec3(0.0));
  SurfaceMesh probe;
  probe.add_vertex(SurfaceMesh::Point(p0.x, p0.y, p0.z));
  probe.add_vertex(SurfaceMesh::Point(p0.x + 1.0, p0.y, p0.z));
  const CurvatureReport flat_report = compute_volumetric_curvature(flat, probe);
  EXPECT_EQ(flat_report.vertices, 2u);
  EXPECT_EQ(flat_report.undefined, 2u);
  const auto flat_si = *find_vertex_property<float>(probe, vertex_property::kShapeIndex);
  EXPECT_EQ(probe.property(flat_si, probe.vertex_handle(0)), 0.5f);

  // Far outside the grid the replicated border is seen: finite, in range.
  const CurvatureSample outside = volumetric_curvature(v, p0 + glm::dvec3(1e4, 0.0, 0.0));
  EXPECT_TRUE(std::isfinite(outside.curvedness));
  EXPECT_GE(outside.shape_index, 0.0);
  EXPECT_LE(outside.shape_index, 1.0);
  const CurvatureSample beyond = volumetric_curvature(v, p0 + glm::dvec3(1e9, 0.0, 0.0));
  EXPECT_FALSE(beyond.defined);
  EXPECT_EQ(beyond.shape_index, 0.5);
}

TEST(VolumetricCurvature, SameResultForAnyThreadCountAndAsSinglePoints) {
  const glm::dvec3 c(0.5, 0.25, -0.75);
  const TissueTorus shape(c, {0.3, 0.2, 1.0}, 12.0, 8.0);
  const Volume v = testing::make_ct_volume(testing::grid_around(c, 12.0 + 8.0 + 5.0), shape);
  const VolumetricCurvatureOptions options{.write_principal_directions = true};
  SurfaceMesh one = testing::extract_surface(v);
  SurfaceMesh many = one;
  {
    const ThreadLimit limit(1);
    compute_volumetric_curvature(v, one, options);
  }
  compute_volumetric_curvature(v, many, options);
  const VolumetricCurvature curvature(v, options);
  for (const char* name : {vertex_property::kShapeIndex, vertex_property::kCurvedness,
                           vertex_property::kK1, vertex_property::kK2}) {
    const auto a = *find_vertex_property<float>(one, name);
    const auto b = *find_vertex_property<float>(many, name);
    ASSERT_EQ(one.property(a).data_vector(), many.property(b).data_vector()) << name;
  }
  const auto si = *find_vertex_property<float>(many, vertex_property::kShapeIndex);
  const auto k1 = *find_vertex_property<float>(many, vertex_property::kK1);
  for (unsigned i = 0; i < many.n_vertices(); i += 97) {
    const auto& p = many.point(many.vertex_handle(i));
    const CurvatureSample s = curvature.at(glm::dvec3(p[0], p[1], p[2]));
    EXPECT_EQ(many.property(si, many.vertex_handle(i)), static_cast<float>(s.shape_index)) << i;
    EXPECT_EQ(many.property(k1, many.vertex_handle(i)), static_cast<float>(s.k1)) << i;
  }
}

TEST(VolumetricCurvature, PropertyNamesFollowTheOptions) {
  const glm::dvec3 c(0.0);
  const Volume v = testing::make_ct_volume(testing::grid_around(c, 12.0), TissueSphere(c, 6.0));
  SurfaceMesh mesh = testing::extract_surface(v);
  compute_volumetric_curvature(v, mesh,
                               VolumetricCurvatureOptions{.write_principal_curvatures = false,
                                                          .property_suffix = "_volume"});
  EXPECT_TRUE(find_vertex_property<float>(mesh, "shape_index_volume").has_value());
  EXPECT_TRUE(find_vertex_property<float>(mesh, "curvedness_volume").has_value());
  EXPECT_FALSE(find_vertex_property<float>(mesh, "k1_volume").has_value());
  EXPECT_FALSE(find_vertex_property<float>(mesh, vertex_property::kShapeIndex).has_value());
  EXPECT_FALSE(find_vertex_property<OpenMesh::Vec3f>(mesh, "k1_direction_volume").has_value());
  OpenMesh::VPropHandleT<float> handle;
  ASSERT_TRUE(mesh.get_property_handle(handle, "shape_index_volume"));
  EXPECT_TRUE(mesh.property(handle).persistent()) << "exported by PLY writers";
}

TEST(VolumetricCurvature, RejectsBadInput) {
  const VolumeGeometry g = testing::grid_around(glm::dvec3(0.0), 5.0, {0.7, 0.7, 1.0});
  const Volume v(g, 0.0f);
  auto expect_invalid = [&](double sigma, const char* needle) {
    try {
      VolumetricCurvature(v, VolumetricCurvatureOptions{.sigma_mm = sigma});
      FAIL() << "sigma " << sigma << " accepted";
    } catch (const InvalidInput& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  };
  expect_invalid(0.0, "sigma 0 mm");
  expect_invalid(0.49, "half the largest spacing");  // largest spacing 1.0 mm
  expect_invalid(-1.0, "sigma -1");
  expect_invalid(std::numeric_limits<double>::quiet_NaN(), "sigma");
  expect_invalid(11.3, "16 times the smallest");  // 16 × 0.7 = 11.2
  EXPECT_NO_THROW(VolumetricCurvature(v, VolumetricCurvatureOptions{.sigma_mm = 0.5}));
  EXPECT_THROW(VolumetricCurvature(Volume(), VolumetricCurvatureOptions{}), InvalidInput);

  const VolumetricCurvature curvature(v);
  EXPECT_THROW(curvature.at(glm::dvec3(std::numeric_limits<double>::infinity(), 0.0, 0.0)),
               InvalidInput);
  SurfaceMesh mesh;
  mesh.add_vertex(SurfaceMesh::Point(0.0, 0.0, 0.0));
  mesh.add_vertex(SurfaceMesh::Point(0.0, std::nan(""), 0.0));
  try {
    compute_volumetric_curvature(v, mesh);
    FAIL() << "a non-finite vertex was accepted";
  } catch (const InvalidInput& e) {
    EXPECT_NE(std::string(e.what()).find("vertex 1"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace colonray
