#include "features/mesh_curvature.h"

#include <cmath>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "meshing/surface_mesh.h"
#include "src/core/errors.h"
#include "src/core/parallel.h"
#include "tests/curvature_fixtures.h"
#include "tests/mesh_fixtures.h"

namespace colonray {
namespace {

using testing::AirCylinder;
using testing::AirSphere;
using testing::AnalyticShape;
using testing::TissueEllipsoid;
using testing::TissueSphere;
using testing::TissueTorus;

struct Accuracy {
  std::size_t vertices = 0;
  double median_si_error = 0.0;
  double median_cv_error = 0.0;
  double p90_si_error = 0.0;
  double p90_cv_error = 0.0;
  std::string text() const {
    std::ostringstream out;
    out << vertices << " vertices: SI error median " << median_si_error << " (p90 " << p90_si_error
        << "), CV relative error median " << median_cv_error << " (p90 " << p90_cv_error << ")";
    return out.str();
  }
};

// Margin from the grid border: the mesh is open there and rings are cut.
constexpr double kMargin = 4.0;

Accuracy mesh_accuracy(const AnalyticShape& shape, const Volume& v, double margin,
                       const MeshCurvatureOptions& options = {}) {
  SurfaceMesh mesh = testing::extract_surface(v);
  const CurvatureReport report = compute_mesh_curvature(mesh, options);
  EXPECT_EQ(report.vertices, mesh.n_vertices());
  // A 1-ring has fewer than the 6 points of a quadric at vertices of valence < 5.
  if (options.rings >= 2) {
    EXPECT_EQ(report.undefined, 0u) << shape.name();
  }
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

std::string describe(const AnalyticShape& shape, const Volume& v, const Accuracy& a) {
  const VolumeGeometry& g = v.geometry();
  std::ostringstream out;
  out << shape.name() << ", grid " << g.dims.x << " x " << g.dims.y << " x " << g.dims.z
      << ", spacing " << g.spacing.x << " x " << g.spacing.y << " x " << g.spacing.z
      << " mm: " << a.text();
  return out.str();
}

TEST(MeshCurvature, IcosphereSignConvention) {
  // Independent of marching cubes: exact points on a sphere, analytic normals.
  const glm::dvec3 c(10.0, -20.0, 30.0);
  const double r = 10.0;
  for (const auto lumen : {testing::Lumen::kOutside, testing::Lumen::kInside}) {
    SurfaceMesh mesh = testing::make_icosphere(c, r, 5, lumen);
    const CurvatureReport report =
        compute_mesh_curvature(mesh, MeshCurvatureOptions{.write_principal_directions = true});
    EXPECT_EQ(report.undefined, 0u);
    const auto si = *find_vertex_property<float>(mesh, vertex_property::kShapeIndex);
    const auto cv = *find_vertex_property<float>(mesh, vertex_property::kCurvedness);
    const auto k1 = *find_vertex_property<float>(mesh, vertex_property::kK1);
    const auto k2 = *find_vertex_property<float>(mesh, vertex_property::kK2);
    const auto d1 = *find_vertex_property<OpenMesh::Vec3f>(mesh, vertex_property::kK1Direction);
    const auto d2 = *find_vertex_property<OpenMesh::Vec3f>(mesh, vertex_property::kK2Direction);
    const bool cap = lumen == testing::Lumen::kOutside;  // a polyp seen from the air
    std::vector<double> si_err, cv_err;
    for (const auto vh : mesh.vertices()) {
      si_err.push_back(std::abs(mesh.property(si, vh) - (cap ? 1.0 : 0.0)));
      cv_err.push_back(std::abs(mesh.property(cv, vh) * r - 1.0));
      ASSERT_GE(mesh.property(k1, vh), mesh.property(k2, vh)) << "vertex " << vh.idx();
      ASSERT_GT(cap ? mesh.property(k2, vh) : -mesh.property(k1, vh), 0.0f)
          << "vertex " << vh.idx();
      // Umbilic: any tangent pair, but unit, tangent, right-handed.
      const auto& a = mesh.property(d1, vh);
      const auto& b = mesh.property(d2, vh);
      const auto& n = mesh.normal(vh);
      ASSERT_NEAR(a.norm(), 1.0f, 1e-5f);
      ASSERT_NEAR(OpenMesh::dot(a, n), 0.0f, 1e-5f);
      ASSERT_NEAR(OpenMesh::dot(OpenMesh::cross(a, b), n), 1.0f, 1e-5f);
    }
    const std::string what = std::string(cap ? "tissue" : "air") + " icosphere R=10, " +
                             std::to_string(mesh.n_vertices()) + " vertices";
    EXPECT_LT(testing::median(si_err), 0.01) << what;
    EXPECT_LT(testing::median(cv_err), 0.01) << what;
  }
}

TEST(MeshCurvature, TissueSphereSeenFromAirIsACap) {
  const glm::dvec3 c(-31.3, 17.9, 402.6);
  const double r = 8.0;
  const TissueSphere shape(c, r);
  const Volume v = testing::make_ct_volume(
      testing::grid_around(c + glm::dvec3(0.21, -0.13, 0.37), r + 4.0), shape);
  const Accuracy a = mesh_accuracy(shape, v, 0.0);
  const std::string what = describe(shape, v, a);
  ASSERT_GT(a.vertices, 1000u) << what;
  EXPECT_LT(a.median_si_error, 0.02) << what;
  EXPECT_LT(a.median_cv_error, 0.05) << what;
  // The 90th percentile too (a median passes with a wrong region of up to half the
  // vertices). Jet fitting is noisier than the volumetric estimator: measured p90 SI
  // error 0.018-0.026, CV relative error 0.06-0.11.
  EXPECT_LT(a.p90_si_error, 0.05) << what;
  EXPECT_LT(a.p90_cv_error, 0.15) << what;
  RecordProperty("sphere", a.text());
}

TEST(MeshCurvature, AirSphereSeenFromInsideIsACup) {
  const glm::dvec3 c(100.2, -50.7, -20.1);
  const double r = 9.0;
  const AirSphere shape(c, r);
  const Volume v = testing::make_ct_volume(testing::grid_around(c, r + 4.0), shape);
  const Accuracy a = mesh_accuracy(shape, v, 0.0);
  const std::string what = describe(shape, v, a);
  ASSERT_GT(a.vertices, 1000u) << what;
  EXPECT_LT(a.median_si_error, 0.02) << what;
  EXPECT_LT(a.median_cv_error, 0.05) << what;
  // The 90th percentile too (a median passes with a wrong region of up to half the
  // vertices). Jet fitting is noisier than the volumetric estimator: measured p90 SI
  // error 0.018-0.026, CV relative error 0.06-0.11.
  EXPECT_LT(a.p90_si_error, 0.05) << what;
  EXPECT_LT(a.p90_cv_error, 0.15) << what;
  RecordProperty("air_sphere", a.text());
}

TEST(MeshCurvature, ObliqueAirCylinderIsARut) {
  const glm::dvec3 c(3.3, -7.1, 55.5);
  const glm::dvec3 axis = glm::normalize(glm::dvec3(1.0, 0.6, 0.8));
  const double r = 9.0;
  const AirCylinder shape(c, axis, r);
  const Volume v = testing::make_ct_volume(testing::grid_around(c, r + 4.0 + kMargin), shape);
  const Accuracy a = mesh_accuracy(shape, v, kMargin);
  const std::string what = describe(shape, v, a);
  ASSERT_GT(a.vertices, 500u) << what;
  EXPECT_LT(a.median_si_error, 0.02) << what;
  EXPECT_LT(a.median_cv_error, 0.05) << what;
  // The 90th percentile too (a median passes with a wrong region of up to half the
  // vertices). Jet fitting is noisier than the volumetric estimator: measured p90 SI
  // error 0.018-0.026, CV relative error 0.06-0.11.
  EXPECT_LT(a.p90_si_error, 0.05) << what;
  EXPECT_LT(a.p90_cv_error, 0.15) << what;
  RecordProperty("cylinder", a.text());

  SurfaceMesh mesh = testing::extract_surface(v);
  compute_mesh_curvature(mesh, MeshCurvatureOptions{.write_principal_directions = true});
  const auto d1 = *find_vertex_property<OpenMesh::Vec3f>(mesh, vertex_property::kK1Direction);
  std::vector<double> along;
  for (const auto vh : mesh.vertices()) {
    const auto& q = mesh.point(vh);
    if (!testing::inside_by(v.geometry(), glm::dvec3(q[0], q[1], q[2]), kMargin)) continue;
    const auto& a1 = mesh.property(d1, vh);
    along.push_back(std::abs(a1[0] * axis.x + a1[1] * axis.y + a1[2] * axis.z));
  }
  EXPECT_GT(testing::median(along), 0.99) << "k1 direction along the cylinder axis";
}

TEST(MeshCurvature, TorusPerPointCurvatures) {
  const glm::dvec3 c(-12.4, 33.3, 210.2);
  const TissueTorus shape(c, {0.0, 0.0, 1.0}, 16.0, 8.0);
  VolumeGeometry g = testing::grid_around(c, 16.0 + 8.0 + 4.0);
  const int nz = static_cast<int>(std::ceil(2.0 * (8.0 + 4.0) / g.spacing.z)) + 1;
  g.origin.z = c.z - 0.5 * (nz - 1) * g.spacing.z;
  g.dims.z = nz;
  const Volume v = testing::make_ct_volume(g, shape);
  const Accuracy a = mesh_accuracy(shape, v, 0.0);
  const std::string what = describe(shape, v, a);
  ASSERT_GT(a.vertices, 5000u) << what;
  EXPECT_LT(a.median_si_error, 0.02) << what;
  EXPECT_LT(a.median_cv_error, 0.05) << what;
  // The 90th percentile too (a median passes with a wrong region of up to half the
  // vertices). Jet fitting is noisier than the volumetric estimator: measured p90 SI
  // error 0.018-0.026, CV relative error 0.06-0.11, the torus 0.34 (its saddle side).
  EXPECT_LT(a.p90_si_error, 0.05) << what;
  EXPECT_LT(a.p90_cv_error, 0.5) << what;
  RecordProperty("torus", a.text());
}

TEST(MeshCurvature, EllipsoidPerPointCurvatures) {
  const glm::dvec3 c(40.0, -20.0, 120.0);
  const TissueEllipsoid shape(c, testing::rotation({0.2, 1.0, 0.4}, 31.0), {14.0, 12.0, 11.0},
                              12.0);
  const Volume v = testing::make_ct_volume(testing::grid_around(c, 14.0 + 4.0), shape);
  const Accuracy a = mesh_accuracy(shape, v, 0.0);
  const std::string what = describe(shape, v, a);
  ASSERT_GT(a.vertices, 3000u) << what;
  EXPECT_LT(a.median_si_error, 0.02) << what;
  EXPECT_LT(a.median_cv_error, 0.05) << what;
  // The 90th percentile too (a median passes with a wrong region of up to half the
  // vertices). Jet fitting is noisier than the volumetric estimator: measured p90 SI
  // error 0.018-0.026, CV relative error 0.06-0.11.
  EXPECT_LT(a.p90_si_error, 0.05) << what;
  EXPECT_LT(a.p90_cv_error, 0.2) << what;
  RecordProperty("ellipsoid", a.text());
}

TEST(MeshCurvature, RingCountMatters) {
  // LIBS.md: the 1-ring is unusable on marching-cubes meshes (and undefined where a vertex
  // has fewer than 5 neighbours); 3 rings are not.
  const glm::dvec3 c(1.1, 2.2, 3.3);
  const TissueSphere shape(c, 10.0);
  const Volume v = testing::make_ct_volume(testing::grid_around(c, 14.0), shape);
  const Accuracy one = mesh_accuracy(shape, v, 0.0, MeshCurvatureOptions{.rings = 1});
  const Accuracy three = mesh_accuracy(shape, v, 0.0, MeshCurvatureOptions{.rings = 3});
  EXPECT_GT(one.median_cv_error, 3.0 * three.median_cv_error)
      << "1 ring: " << one.text() << "; 3 rings: " << three.text();
  RecordProperty("sphere_1_ring", one.text());
  RecordProperty("sphere_3_rings", three.text());
}

TEST(MeshCurvature, PlaneIsPlanarAndTinyComponentsAreUndefined) {
  SurfaceMesh plane =
      testing::make_plane({5.0, 6.0, 7.0}, glm::normalize(glm::dvec3(1.0, 1.0, 0.0)),
                          glm::normalize(glm::dvec3(-1.0, 1.0, 1.0)), 10.0, 20);
  const CurvatureReport report =
      compute_mesh_curvature(plane, MeshCurvatureOptions{.write_principal_directions = true});
  EXPECT_EQ(report.undefined, 0u);
  const auto si = *find_vertex_property<float>(plane, vertex_property::kShapeIndex);
  const auto cv = *find_vertex_property<float>(plane, vertex_property::kCurvedness);
  const auto d1 = *find_vertex_property<OpenMesh::Vec3f>(plane, vertex_property::kK1Direction);
  for (const auto vh : plane.vertices()) {
    EXPECT_EQ(plane.property(si, vh), 0.5f) << "vertex " << vh.idx();
    EXPECT_EQ(plane.property(cv, vh), 0.0f) << "vertex " << vh.idx();
    EXPECT_NEAR(plane.property(d1, vh).norm(), 1.0f, 1e-6f) << "vertex " << vh.idx();
  }

  // One triangle and an isolated vertex: 3 and 1 points, fewer than the 6 a quadric needs.
  SurfaceMesh tiny;
  testing::add_vertex(tiny, {0, 0, 0}, {0, 0, 1});
  testing::add_vertex(tiny, {1, 0, 0}, {0, 0, 1});
  testing::add_vertex(tiny, {0, 1, 0}, {0, 0, 1});
  testing::add_vertex(tiny, {5, 5, 5}, {0, 0, 0});  // isolated, no normal
  testing::add_triangle(tiny, 0, 1, 2);
  const CurvatureReport tiny_report = compute_mesh_curvature(tiny);
  EXPECT_EQ(tiny_report.vertices, 4u);
  EXPECT_EQ(tiny_report.undefined, 4u);
  const auto tiny_si = *find_vertex_property<float>(tiny, vertex_property::kShapeIndex);
  for (const auto vh : tiny.vertices()) EXPECT_EQ(tiny.property(tiny_si, vh), 0.5f);
}

TEST(MeshCurvature, SameResultForAnyThreadCount) {
  const glm::dvec3 c(0.5, 0.25, -0.75);
  const Volume v = testing::make_ct_volume(testing::grid_around(c, 16.0),
                                           TissueTorus(c, {0.3, 0.2, 1.0}, 8.0, 5.0));
  SurfaceMesh one = testing::extract_surface(v);
  SurfaceMesh many = one;
  const MeshCurvatureOptions options{.property_suffix = "_mesh"};
  {
    const ThreadLimit limit(1);
    compute_mesh_curvature(one, options);
  }
  compute_mesh_curvature(many, options);
  for (const char* name : {"shape_index_mesh", "curvedness_mesh", "k1_mesh", "k2_mesh"}) {
    const auto a = find_vertex_property<float>(one, name);
    const auto b = find_vertex_property<float>(many, name);
    ASSERT_TRUE(a && b) << name;
    ASSERT_EQ(one.property(*a).data_vector(), many.property(*b).data_vector()) << name;
  }
  EXPECT_FALSE(find_vertex_property<float>(many, vertex_property::kShapeIndex).has_value());
}

TEST(MeshCurvature, RejectsBadOptionsAndDeletedVertices) {
  SurfaceMesh mesh = testing::make_icosphere(glm::dvec3(0.0), 5.0, 2, testing::Lumen::kOutside);
  for (const int rings : {0, 9, -1}) {
    try {
      compute_mesh_curvature(mesh, MeshCurvatureOptions{.rings = rings});
      FAIL() << "rings " << rings << " accepted";
    } catch (const InvalidInput& e) {
      EXPECT_NE(std::string(e.what()).find("rings is " + std::to_string(rings)), std::string::npos)
          << e.what();
    }
  }
  for (const int degree : {1, 5}) {
    EXPECT_THROW(compute_mesh_curvature(mesh, MeshCurvatureOptions{.fitting_degree = degree}),
                 InvalidInput)
        << degree;
  }
  mesh.request_vertex_status();
  mesh.request_edge_status();
  mesh.request_face_status();
  mesh.delete_vertex(mesh.vertex_handle(3));
  try {
    compute_mesh_curvature(mesh);
    FAIL() << "a mesh with deleted vertices was accepted";
  } catch (const InvalidInput& e) {
    EXPECT_NE(std::string(e.what()).find("garbage_collection"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace colonray
