// Numerical stability of both ray paths: degenerate rays, cameras and fields.
//
// Every case states its expected outcome: hit or miss, the depth's tolerance against an
// analytic answer, finite unit normals, no NaN or inf anywhere. The implicit path is
// checked in exact mode against the trilinear interpolant (analytic for linear fields,
// a brute-force root otherwise) to 1e-3 voxel and against the analytic shape within the
// sampling bound; the mesh path (marching cubes -> to_surface_mesh -> MeshTracer)
// within the marching-cubes bound
//   vertex error + facet sagitta <= Σ h_a² / (8 r) + |h|² / (6 r)
// for a sphere or cylinder of radius r sampled with spacing h (vertices lie on grid
// edges where the edge's linear interpolant crosses iso, within h_a²/(8r) of the
// surface; a planar triangle whose corners lie on the surface and whose edges are at
// most the cell diagonal |h| long stays within |h|²/(6r) of it), plus kMinEdgeFraction
// of the cell diagonal.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <memory>
#include <numbers>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "meshing/marching_cubes.h"
#include "render/camera.h"
#include "render/film.h"
#include "render/implicit_tracer.h"
#include "render/integrator.h"
#include "render/mesh_tracer.h"
#include "render/shading.h"
#include "src/core/random.h"
#include "tests/implicit_fixtures.h"
#include "src/core/geometry.h"

namespace colonray {
namespace {

using testing::brute_force_crossing;
using testing::make_geometry;
using testing::sample_field;
using testing::voxels_per_mm;

constexpr float kIso = -650.0f;

std::string str(const glm::dvec3& v) {
  char buf[128];
  std::snprintf(buf, sizeof buf, "(%.12g, %.12g, %.12g)", v.x, v.y, v.z);
  return buf;
}
std::string str(const Ray& r) { return "ray from " + str(r.origin) + " dir " + str(r.direction); }


// Finite t, position and unit normals on a hit; +inf t on a miss.
void expect_valid(const SurfaceHit& h, const Ray& r, const std::string& what) {
  if (!h.hit) {
    EXPECT_TRUE(std::isinf(h.t) && h.t > 0) << what << " miss with t " << h.t << " " << str(r);
    return;
  }
  EXPECT_TRUE(std::isfinite(h.t)) << what << " " << str(r);
  EXPECT_GE(h.t, r.tnear - 1e-9) << what << " " << str(r);
  EXPECT_TRUE(finite3(h.position)) << what << " " << str(r);
  EXPECT_TRUE(finite3(h.normal) && finite3(h.geometric_normal)) << what << " " << str(r);
  EXPECT_NEAR(glm::length(h.normal), 1.0, 1e-6) << what << " " << str(r);
  EXPECT_NEAR(glm::length(h.geometric_normal), 1.0, 1e-6) << what << " " << str(r);
}

struct BothPaths {
  std::shared_ptr<const Volume> volume;
  std::unique_ptr<ImplicitTracer> implicit;
  std::unique_ptr<MeshTracer> mesh;
  std::size_t faces = 0;
};

BothPaths make_both(std::shared_ptr<const Volume> volume, float iso = kIso, const ImplicitOptions& options = {}) {
  BothPaths p;
  p.volume = std::move(volume);
  p.implicit = std::make_unique<ImplicitTracer>(p.volume, iso, options);
  std::size_t rejected = 0;
  p.mesh = testing::make_mesh_tracer(*p.volume, iso, &p.faces, &rejected);
  EXPECT_EQ(rejected, 0u) << "marching cubes produced faces OpenMesh rejected";
  return p;
}

double mesh_sphere_bound(const glm::dvec3& h, double r) {
  const double r_min = r - glm::length(h);
  return glm::dot(h, h) / (8.0 * r_min) + glm::dot(h, h) / (6.0 * r_min) + kMinEdgeFraction * glm::length(h);
}
double implicit_sphere_bound(const glm::dvec3& h, double r) {
  return glm::dot(h, h) / (8.0 * (r - glm::length(h)));
}

auto polyp_field(const glm::dvec3& c, double radius, double gradient) {
  return [=](const glm::dvec3& p) { return kIso + gradient * (radius - glm::length(p - c)); };
}

// A trivial shader: colour from the normal, darkened where a shadow ray to the camera's
// side is blocked (so occlusion queries run inside render_frame too).
class ProbeShader final : public Shader {
 public:
  glm::vec3 shade(const ShadingPoint& p, const ShadingServices& s) const override {
    const glm::dvec3 towards_eye = -p.ray.direction;
    Ray shadow{p.hit.position + s.tracer->secondary_ray_offset() * p.hit.geometric_normal, towards_eye, 0.0,
               std::max(0.0, p.hit.t - 2.0 * s.tracer->secondary_ray_offset())};
    if (glm::dot(p.hit.geometric_normal, towards_eye) < 0.0) shadow.origin = p.hit.position - s.tracer->secondary_ray_offset() * p.hit.geometric_normal;
    std::uint8_t blocked = 0;
    s.tracer->occluded({&shadow, 1}, {&blocked, 1});
    return glm::vec3(0.5 + 0.5 * p.hit.normal) * (blocked ? 0.5f : 1.0f);
  }
  glm::vec3 background() const override { return {0.1f, 0.2f, 0.3f}; }
};

// Renders a small frame on both paths and checks every pixel: colour finite, depth
// finite or +inf, normal finite. Returns the number of pixels hit on (implicit, mesh).
std::pair<int, int> expect_finite_frames(const BothPaths& paths, const PinholeCameraParams& params,
                                         const std::string& what) {
  const PinholeCamera camera(params);
  const ProbeShader shader;
  std::pair<int, int> hit_counts{0, 0};
  for (int which = 0; which < 2; ++which) {
    const SurfaceTracer& tracer = which == 0 ? static_cast<const SurfaceTracer&>(*paths.implicit)
                                             : static_cast<const SurfaceTracer&>(*paths.mesh);
    Film film(params.width, params.height);
    film.add_aov("depth");
    film.add_aov("normal");
    ShadingServices services;
    services.tracer = &tracer;
    render_frame(camera, tracer, shader, services, film, RenderSettings{});
    const auto& depth = film.channel(film.find_channel("depth")).data;
    const auto& nx = film.channel(film.find_channel("normal.x")).data;
    int bad = 0, hits = 0;
    for (std::size_t i = 0; i < film.pixel_count(); ++i) {
      const glm::vec3 c = film.color()[i];
      const bool ok = std::isfinite(c.x) && std::isfinite(c.y) && std::isfinite(c.z) && std::isfinite(nx[i]) &&
                      (std::isfinite(depth[i]) || (std::isinf(depth[i]) && depth[i] > 0));
      bad += !ok;
      hits += std::isfinite(depth[i]);
    }
    EXPECT_EQ(bad, 0) << what << " on the " << tracer.name() << " path";
    (which == 0 ? hit_counts.first : hit_counts.second) = hits;
  }
  return hit_counts;
}

PinholeCameraParams camera_at(const glm::dvec3& position, const glm::dvec3& look_at, double fov = 70.0, int size = 32) {
  PinholeCameraParams p;
  p.position = position;
  p.look_at = look_at;
  p.up = std::abs(glm::normalize(look_at - position).y) > 0.9 ? glm::dvec3(1, 0, 0) : glm::dvec3(0, -1, 0);
  p.fov_degrees = fov;
  p.width = p.height = size;
  return p;
}

// Checks one ray against a polyp of radius R at c on both paths: the implicit exact hit
// within 1e-3 voxel of the brute-force trilinear root and within the sampling bound of
// the sphere, the mesh hit within the marching-cubes bound. Expected: both hit.
void expect_polyp_hit(const BothPaths& paths, const Ray& ray, const glm::dvec3& c, double radius,
                      const std::string& what, double* worst_implicit = nullptr, double* worst_mesh = nullptr) {
  const VolumeGeometry& g = paths.volume->geometry();
  const SurfaceHit hi = paths.implicit->trace(ray);
  std::vector<SurfaceHit> hm(1);
  paths.mesh->intersect({&ray, 1}, hm);
  expect_valid(hi, ray, what + " implicit");
  expect_valid(hm[0], ray, what + " mesh");
  ASSERT_TRUE(hi.hit) << what << " implicit " << str(ray);
  ASSERT_TRUE(hm[0].hit) << what << " mesh " << str(ray);
  const auto reference = brute_force_crossing(*paths.volume, kIso, ray, 0.01, 1e9);
  ASSERT_TRUE(reference.has_value()) << what << " " << str(ray);
  EXPECT_LE(std::abs(hi.t - *reference) * voxels_per_mm(g, ray.direction), 1e-3) << what << " " << str(ray);
  const double ei = std::abs(glm::length(hi.position - c) - radius);
  const double em = std::abs(glm::length(hm[0].position - c) - radius);
  EXPECT_LE(ei, 1.05 * implicit_sphere_bound(g.spacing, radius) + 1e-9) << what << " implicit " << str(ray);
  EXPECT_LE(em, mesh_sphere_bound(g.spacing, radius)) << what << " mesh " << str(ray);
  if (worst_implicit) *worst_implicit = std::max(*worst_implicit, ei);
  if (worst_mesh) *worst_mesh = std::max(*worst_mesh, em);
}

// The standard polyp: R = 8.5 voxels around a sample point of a 25³ grid.
BothPaths standard_polyp(const glm::dvec3& spacing, const glm::dvec3& origin, glm::dvec3& centre, double& radius) {
  const VolumeGeometry g = make_geometry({25, 25, 25}, spacing, origin);
  centre = g.world_from_voxel({12, 12, 12});
  radius = 8.5 * spacing.x;
  return make_both(sample_field(g, polyp_field(centre, radius, 100.0 / spacing.x)));
}

// Expected: rays with exactly zero direction components (along the axes, along voxel
// faces and edges, through the sphere's centre sample) hit on both paths, within the
// bounds; diagonal rays through sample points (voxel corners) too.
TEST(Stability, AxisFaceEdgeAndCornerRays) {
  glm::dvec3 c;
  double r = 0.0;
  const BothPaths paths = standard_polyp({1, 1, 1}, {0, 0, 0}, c, r);
  double wi = 0.0, wm = 0.0;
  int count = 0;
  const glm::dvec3 axes[6] = {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}};
  // Offsets from the centre line: 0 (through the centre sample: along grid edges), whole
  // voxels (edges), half voxels (inside faces' planes on one axis), generic.
  const glm::dvec2 offsets[] = {{0, 0}, {1, 0}, {3, -2}, {0.5, 0}, {2.5, -1.5}, {0.37, 4.21}};
  for (const glm::dvec3& a : axes) {
    // Two axes perpendicular to a.
    const glm::dvec3 u = std::abs(a.x) > 0 ? glm::dvec3(0, 1, 0) : glm::dvec3(1, 0, 0);
    const glm::dvec3 v = glm::cross(a, u);
    for (const glm::dvec2& o : offsets) {
      const Ray ray{c - 11.0 * a + o.x * u + o.y * v, a, 0.0, 1e9};
      expect_polyp_hit(paths, ray, c, r, "axis ray", &wi, &wm);
      ++count;
    }
  }
  // Rays in a voxel-face plane (z integer) that are not axis-parallel: zero z component.
  for (int k = 0; k < 16; ++k) {
    const double angle = 0.39 * k;
    const glm::dvec3 d(std::cos(angle), std::sin(angle), 0.0);
    const Ray ray{c - 11.0 * d + glm::dvec3(0, 0, -3.0), d, 0.0, 1e9};
    expect_polyp_hit(paths, ray, c, r, "face-plane ray", &wi, &wm);
    ++count;
  }
  // Diagonals through sample points: (1, 1, 1)-type directions from a sample.
  for (int s = 0; s < 8; ++s) {
    const glm::dvec3 d = glm::normalize(glm::dvec3(s & 1 ? 1 : -1, s & 2 ? 1 : -1, s & 4 ? 1 : -1));
    for (const glm::dvec3& shift : {glm::dvec3(0, 0, 0), glm::dvec3(1, -1, 0), glm::dvec3(2, 0, -2)}) {
      const Ray ray{c - 7.0 * std::sqrt(3.0) * d + shift, d, 0.0, 1e9};  // starts on a sample
      expect_polyp_hit(paths, ray, c, r, "corner ray", &wi, &wm);
      ++count;
    }
  }
  std::printf("  %d axis/face/corner rays: max radial error implicit %.3g, mesh %.3g voxel (bounds %.3g, %.3g)\n",
              count, wi, wm, implicit_sphere_bound({1, 1, 1}, r), mesh_sphere_bound({1, 1, 1}, r));
  expect_finite_frames(paths, camera_at(c + glm::dvec3(0, 0, -11.0), c, 70.0), "axis camera");
}

// Expected: a ray whose closest approach b to the centre is well inside (b <= R − 0.2
// voxel, beyond both bounds) hits on both paths; well outside (b >= R + 0.2) misses on
// both; in between either outcome, but a hit always has finite unit normals, and the
// implicit path never misses a crossing that dense sampling (1e-4 voxel) finds.
TEST(Stability, GrazingRaysTangentToASphere) {
  glm::dvec3 c;
  double r = 0.0;
  const BothPaths paths = standard_polyp({1, 1, 1}, {0, 0, 0}, c, r);
  Rng rng(31);
  int grazing_hits = 0, grazing = 0;
  for (int i = 0; i < 60; ++i) {
    const glm::dvec3 d = glm::normalize(glm::dvec3(rng.normal(), rng.normal(), rng.normal()));
    glm::dvec3 side = glm::cross(d, glm::dvec3(0.3, 0.9, -0.2));
    side = glm::normalize(side);
    for (double delta : {-0.3, -0.1, -1e-3, 0.0, 1e-3, 0.1, 0.3}) {
      const double b = r + delta;
      const Ray ray{c + b * side - 11.0 * d, d, 0.0, 1e9};
      const SurfaceHit hi = paths.implicit->trace(ray);
      std::vector<SurfaceHit> hm(1);
      paths.mesh->intersect({&ray, 1}, hm);
      expect_valid(hi, ray, "grazing implicit");
      expect_valid(hm[0], ray, "grazing mesh");
      if (delta <= -0.2) {
        EXPECT_TRUE(hi.hit && hm[0].hit) << "b = R" << delta << " " << str(ray);
      } else if (delta >= 0.2) {
        EXPECT_FALSE(hi.hit || hm[0].hit) << "b = R+" << delta << " " << str(ray);
      } else {
        ++grazing;
        grazing_hits += hi.hit;
        // Densely around the closest approach (t = 11), where a grazing chord lies.
        Ray near_chord = ray;
        near_chord.tnear = 8.0;
        near_chord.tfar = 14.0;
        const auto reference = brute_force_crossing(*paths.volume, kIso, near_chord, 1e-4, 14.0);
        if (reference) {
          ASSERT_TRUE(hi.hit) << "dense sampling found a crossing the exact mode missed: " << str(ray);
          EXPECT_NEAR(hi.t, *reference, 1e-3) << str(ray);
        }
      }
    }
  }
  std::printf("  grazing rays within 0.1 voxel of the silhouette: %d of %d hit\n", grazing_hits, grazing);
}

// Expected: a camera exactly on a sample, on a grid edge or in a face plane sees the
// same depths (within 1e-6 mm) as a camera moved by 1e-7 voxel; every pixel finite.
TEST(Stability, CameraOnACellBoundary) {
  glm::dvec3 c;
  double r = 0.0;
  const BothPaths paths = standard_polyp({0.7, 0.7, 0.7}, {-3, 4, 5}, c, r);
  const VolumeGeometry& g = paths.volume->geometry();
  for (const glm::dvec3& index : {glm::dvec3(12, 12, 1), glm::dvec3(11, 13, 1.5), glm::dvec3(11.5, 12.25, 2)}) {
    const glm::dvec3 eye = g.world_from_voxel(index);
    const glm::dvec3 nudged = g.world_from_voxel(index + glm::dvec3(1e-7, -1e-7, 1e-7));
    const PinholeCamera on(camera_at(eye, c, 60.0, 24));
    const PinholeCamera off(camera_at(nudged, c, 60.0, 24));
    int compared = 0;
    for (int y = 0; y < 24; ++y) {
      for (int x = 0; x < 24; ++x) {
        Ray a, b;
        on.generate_ray(x + 0.5, y + 0.5, a);
        off.generate_ray(x + 0.5, y + 0.5, b);
        const SurfaceHit ha = paths.implicit->trace(a);
        const SurfaceHit hb = paths.implicit->trace(b);
        expect_valid(ha, a, "boundary camera");
        ASSERT_EQ(ha.hit, hb.hit) << "index " << str(index) << " pixel " << x << "," << y;
        if (!ha.hit) continue;
        ++compared;
        EXPECT_NEAR(ha.t, hb.t, 1e-6) << "index " << str(index) << " pixel " << x << "," << y;
      }
    }
    EXPECT_GT(compared, 200) << "index " << str(index);
    const auto hits = expect_finite_frames(paths, camera_at(eye, c, 60.0, 24), "camera on boundary " + str(index));
    EXPECT_EQ(hits.first, compared);
    EXPECT_NEAR(hits.second, compared, 0.03 * compared);  // silhouette pixels may differ
  }
}

// Expected: a camera inside the polyp's tissue hits on both paths at the way out, t = R
// within the bounds, normals pointing away from the centre (into the lumen).
TEST(Stability, CameraInsideTissue) {
  glm::dvec3 c;
  double r = 0.0;
  const BothPaths paths = standard_polyp({1, 1, 1}, {0, 0, 0}, c, r);
  Rng rng(41);
  const glm::dvec3 eye = c + glm::dvec3(0.3, -0.2, 0.1);
  for (int i = 0; i < 200; ++i) {
    const glm::dvec3 d = glm::normalize(glm::dvec3(rng.normal(), rng.normal(), rng.normal()));
    const Ray ray{eye, d, 0.0, 1e9};
    expect_polyp_hit(paths, ray, c, r, "from inside tissue");
    const SurfaceHit hi = paths.implicit->trace(ray);
    EXPECT_GT(glm::dot(hi.normal, glm::normalize(hi.position - c)), 0.99) << str(ray);
  }
  const auto hits = expect_finite_frames(paths, camera_at(eye, c + glm::dvec3(0, 0, 5), 90.0), "camera in tissue");
  EXPECT_EQ(hits.first, 32 * 32);
  EXPECT_EQ(hits.second, 32 * 32);
}

// Expected: a surface lying exactly on a sample layer (f = 10·i, iso = 50) is hit at
// index x = 5 exactly by the implicit path (1e-9 voxel) from either side, and by the mesh
// path within kMinEdgeFraction of a voxel (its vertices are kept off the samples).
TEST(Stability, IsoEqualToSampleValuesOnAPlane) {
  const VolumeGeometry g = make_geometry({11, 9, 8}, {0.8, 0.8, 0.8}, {10, 20, 30});
  const auto volume = sample_field(g, [&](const glm::dvec3& p) { return 10.0 * g.voxel_from_world(p).x; });
  // Round to the integer sample values 0, 10, ..., 100 exactly.
  auto exact = std::make_shared<Volume>(*volume);
  for (float& s : exact->samples()) s = std::round(s);
  const BothPaths paths = make_both(exact, 50.0f);
  Rng rng(51);
  for (int i = 0; i < 100; ++i) {
    const bool from_low = i % 2 == 0;  // from x < 5 (f < iso, lumen) or from x > 5 (tissue)
    const glm::dvec3 start(from_low ? 1.5 : 8.5, rng.uniform(1, 7), rng.uniform(1, 6));
    const glm::dvec3 target(5.0, rng.uniform(2, 6), rng.uniform(2, 5));
    const glm::dvec3 o = g.world_from_voxel(start);
    const Ray ray{o, glm::normalize(g.world_from_voxel(target) - o), 0.0, 1e9};
    const double t_plane = glm::length(g.world_from_voxel(target) - o);
    const SurfaceHit hi = paths.implicit->trace(ray);
    std::vector<SurfaceHit> hm(1);
    paths.mesh->intersect({&ray, 1}, hm);
    expect_valid(hi, ray, "iso = sample implicit");
    expect_valid(hm[0], ray, "iso = sample mesh");
    ASSERT_TRUE(hi.hit && hm[0].hit) << str(ray);
    const double vox = voxels_per_mm(g, ray.direction);
    EXPECT_LE(std::abs(hi.t - t_plane) * vox, 1e-9) << str(ray);
    EXPECT_LE(std::abs(g.voxel_from_world(hm[0].position).x - 5.0), kMinEdgeFraction + 1e-6) << str(ray);
    // Normals into the lumen (towards x < 5) on both paths.
    EXPECT_LT(hi.normal.x, -0.999);
    EXPECT_LT(hm[0].normal.x, -0.999);
  }
}

// Expected: a sphere quantized to steps of 100 HU with a whole shell of samples exactly at
// iso: every ray from the lumen aimed at the core hits on both paths, both hits in the
// shell (± 1 voxel), the implicit one not half a voxel before the mesh's, within 2 voxels of each
// other; no NaN; marching cubes emits no rejected faces.
TEST(Stability, IsoEqualToSampleValuesOnAQuantizedSphere) {
  const VolumeGeometry g = make_geometry({25, 25, 25}, {1, 1, 1});
  const glm::dvec3 c(12.2, 11.9, 12.1);
  const auto volume = sample_field(g, [&](const glm::dvec3& p) { return kIso + 100.0 * std::round(8.0 - glm::length(p - c)); });
  int at_iso = 0;
  for (float s : volume->samples()) at_iso += s == kIso;
  ASSERT_GT(at_iso, 500);
  const BothPaths paths = make_both(volume);
  Rng rng(61);
  double worst = 0.0, min_lead = 1e9;
  for (int i = 0; i < 300; ++i) {
    const glm::dvec3 d = glm::normalize(glm::dvec3(rng.normal(), rng.normal(), rng.normal()));
    // Aim inside the core (r <= 5 < 7.5) so that the ray certainly reaches f > iso.
    const glm::dvec3 target = c + 5.0 * rng.uniform() * glm::normalize(glm::dvec3(rng.normal(), rng.normal(), rng.normal()));
    const Ray ray{target - 14.0 * d, d, 0.0, 1e9};  // eye at r >= 9: clear lumen
    const SurfaceHit hi = paths.implicit->trace(ray);
    std::vector<SurfaceHit> hm(1);
    paths.mesh->intersect({&ray, 1}, hm);
    expect_valid(hi, ray, "quantized implicit");
    expect_valid(hm[0], ray, "quantized mesh");
    ASSERT_TRUE(hi.hit && hm[0].hit) << str(ray);
    worst = std::max(worst, std::abs(hi.t - hm[0].t));
    // The iso samples fill the shell 7.5 <= r < 8.5. Marching cubes counts them as tissue
    // and runs its surface on the shell's lumen side; the trilinear interpolant is
    // below iso inside the shell's mixed cells (it touches iso only at the samples, their
    // edges and faces: tangencies, hit or not by rounding), so the implicit hit lies
    // between the shell's outer side and the core. Both within the shell, one voxel of
    // slack; depths within 2 voxels of each other.
    EXPECT_LT(std::abs(hi.t - hm[0].t), 2.0) << str(ray) << " implicit " << hi.t << " mesh " << hm[0].t;
    const double ri = glm::length(hi.position - c), rm = glm::length(hm[0].position - c);
    EXPECT_GT(ri, 6.5) << str(ray);
    EXPECT_LT(ri, 9.5) << str(ray);
    EXPECT_GT(rm, 7.5) << str(ray);
    EXPECT_LT(rm, 9.5) << str(ray);
    min_lead = std::min(min_lead, hi.t - hm[0].t);
    EXPECT_GT(hi.t - hm[0].t, -0.5) << "the implicit hit should not lie before the mesh's " << str(ray);
  }
  std::printf("  quantized sphere (%d samples at iso): max |t implicit - t mesh| %.3g voxel, min t implicit - t mesh %.3g\n",
              at_iso, worst, min_lead);
  expect_finite_frames(paths, camera_at(c + glm::dvec3(0, 0, -11.5), c), "quantized sphere");
}

// A cell whose trilinear interpolant is crossed twice along its main diagonal: corners
// 000 and 111 at iso − 100, the other six at iso + 100. Along the diagonal
// f(s) − iso = 100·(−1 + 6s − 6s²), roots s = (1 ∓ 1/√3)/2.
std::shared_ptr<const Volume> double_crossing_volume(const glm::ivec3& dims, const glm::ivec3& cell) {
  auto v = std::make_shared<Volume>(make_geometry(dims, {1, 1, 1}), kIso - 100.0f);
  for (int k = 1; k < 7; ++k) {
    const glm::ivec3 corner = cell + glm::ivec3(k & 1, (k >> 1) & 1, (k >> 2) & 1);
    v->at(corner.x, corner.y, corner.z) = kIso + 100.0f;
  }
  return v;
}

// Expected: the exact mode and ISVR (the pair straddles the cell's midpoint) hit at the
// first root s1 = (1 − 1/√3)/2 of the diagonal (1e-9 voxel for exact); midpoint and
// linear miss (both ends below iso); the mesh hits marching cubes' corner triangle
// x + y + z = 1/2 (s = 1/6) — a different surface inside the cell, 0.045·√3 voxel away.
TEST(Stability, SurfaceCrossedTwiceWithinOneCell) {
  const double s1 = (1.0 - 1.0 / std::sqrt(3.0)) / 2.0;
  struct Setup {
    const char* name;
    glm::ivec3 dims, cell;
  };
  for (const Setup& setup : {Setup{"2x2x2 volume", {2, 2, 2}, {0, 0, 0}}, Setup{"interior cell", {6, 5, 7}, {2, 2, 3}}}) {
    const auto volume = double_crossing_volume(setup.dims, setup.cell);
    const glm::dvec3 d = glm::normalize(glm::dvec3(1, 1, 1));
    const glm::dvec3 corner = glm::dvec3(setup.cell);
    const Ray ray{corner - glm::dvec3(1.5), d, 0.0, 1e9};  // from outside the cell (and grid for 2^3)
    const double t_cell = 1.5 * std::sqrt(3.0);
    for (RootMode mode : {RootMode::kExact, RootMode::kIsvr, RootMode::kMidpoint, RootMode::kLinear}) {
      ImplicitOptions o;
      o.mode = mode;
      const ImplicitTracer tracer(volume, kIso, o);
      const SurfaceHit h = tracer.trace(ray);
      expect_valid(h, ray, std::string(setup.name) + " " + std::string(root_mode_name(mode)));
      std::vector<std::uint8_t> occ(1);
      tracer.occluded({&ray, 1}, occ);
      EXPECT_EQ(occ[0], h.hit ? 1 : 0) << setup.name << " " << root_mode_name(mode);
      if (mode == RootMode::kMidpoint || mode == RootMode::kLinear) {
        EXPECT_FALSE(h.hit) << setup.name << " " << root_mode_name(mode) << " should miss the double crossing";
        continue;
      }
      ASSERT_TRUE(h.hit) << setup.name << " " << root_mode_name(mode);
      const double s = (h.t - t_cell) / std::sqrt(3.0);
      EXPECT_NEAR(s, s1, mode == RootMode::kExact ? 1e-9 : 1e-3) << setup.name << " " << root_mode_name(mode);
      if (mode == RootMode::kExact) {
        // The exact trilinear normal on the diagonal is −(1, 1, 1)/√3 by symmetry.
        EXPECT_NEAR(glm::dot(h.geometric_normal, -d), 1.0, 1e-9) << setup.name;
      }
    }
    std::size_t faces = 0;
    const auto mesh = testing::make_mesh_tracer(*volume, kIso, &faces);
    std::vector<SurfaceHit> hm(1);
    mesh->intersect({&ray, 1}, hm);
    expect_valid(hm[0], ray, std::string(setup.name) + " mesh");
    ASSERT_TRUE(hm[0].hit) << setup.name << " mesh, " << faces << " triangles";
    EXPECT_NEAR((hm[0].t - t_cell) / std::sqrt(3.0), 1.0 / 6.0, 1e-5) << setup.name << " mesh";
    const BothPaths paths = make_both(volume);
    expect_finite_frames(paths, camera_at(corner - glm::dvec3(1.5), corner + glm::dvec3(0.5), 60.0, 16), setup.name);
  }
}

// Expected: constant fields (below, exactly at and above iso; zero gradient everywhere)
// give no hit and no occlusion on either path, and nothing is NaN.
TEST(Stability, FlatFieldsNeverHit) {
  Rng rng(71);
  for (float value : {-1000.0f, kIso, 500.0f}) {
    const auto volume = std::make_shared<const Volume>(make_geometry({9, 8, 7}, {0.7, 0.7, 1.0}, {1, 2, 3}), value);
    for (RootMode mode : {RootMode::kExact, RootMode::kIsvr, RootMode::kMidpoint, RootMode::kLinear}) {
      ImplicitOptions o;
      o.mode = mode;
      const BothPaths paths = make_both(volume, kIso, o);
      EXPECT_EQ(paths.faces, 0u) << "value " << value;
      std::vector<Ray> rays;
      for (int i = 0; i < 100; ++i) {
        const glm::dvec3 origin = volume->geometry().world_from_voxel({rng.uniform(-2, 10), rng.uniform(-2, 9), rng.uniform(-2, 8)});
        rays.push_back(Ray{origin, glm::normalize(glm::dvec3(rng.normal(), rng.normal(), rng.normal())), 0.0, 1e9});
      }
      rays.push_back(Ray{volume->geometry().world_from_voxel({0, 0, 0}), {1, 0, 0}, 0.0, 1e9});  // along an edge
      std::vector<SurfaceHit> hits(rays.size());
      std::vector<std::uint8_t> occ(rays.size(), 2);
      paths.implicit->intersect(rays, hits);
      paths.implicit->occluded(rays, occ);
      for (std::size_t i = 0; i < rays.size(); ++i) {
        EXPECT_FALSE(hits[i].hit) << "value " << value << " " << root_mode_name(mode) << " " << str(rays[i]);
        expect_valid(hits[i], rays[i], "flat");
        EXPECT_EQ(occ[i], 0);
      }
      const auto counts = expect_finite_frames(paths, camera_at({4, 5, 6}, {5, 5, 8}), "flat field");
      EXPECT_EQ(counts.first, 0);
      EXPECT_EQ(counts.second, 0);
    }
  }
}

// One sample layer of tissue (x index 10 at +1000 HU) in air (−1000 HU); iso −650: faces at
// x = 9.175 and 10.825 (linear between the samples, exact for both paths since the field
// varies along x only). Expected: rays from either side hit their face within 1e-6 voxel
// (implicit) and 1e-4 voxel (mesh, float vertices); rays through the plate are occluded;
// rays inside the plate parallel to it and rays in the air parallel to it miss.
std::shared_ptr<const Volume> plate_volume(float low, float high, bool half_space = false) {
  auto v = std::make_shared<Volume>(make_geometry({21, 17, 15}, {0.6, 0.9, 1.1}, {-50, 20, 7}), low);
  for (int k = 0; k < 15; ++k)
    for (int j = 0; j < 17; ++j)
      for (int i = 10; i <= (half_space ? 20 : 10); ++i) v->at(i, j, k) = high;
  return v;
}

TEST(Stability, SingleVoxelThinPlate) {
  const BothPaths paths = make_both(plate_volume(-1000.0f, 1000.0f));
  const VolumeGeometry& g = paths.volume->geometry();
  Rng rng(81);
  std::vector<Ray> through;
  for (int i = 0; i < 200; ++i) {
    const bool from_low = i % 2 == 0;
    const double face = from_low ? 9.175 : 10.825;
    const glm::dvec3 start(from_low ? 3.0 : 17.0, rng.uniform(2, 14), rng.uniform(2, 12));
    const glm::dvec3 target(face, rng.uniform(3, 13), rng.uniform(3, 11));
    const glm::dvec3 o = g.world_from_voxel(start);
    const glm::dvec3 hit_world = g.world_from_voxel(target);
    const Ray ray{o, glm::normalize(hit_world - o), 0.0, 1e9};
    const SurfaceHit hi = paths.implicit->trace(ray);
    std::vector<SurfaceHit> hm(1);
    paths.mesh->intersect({&ray, 1}, hm);
    expect_valid(hi, ray, "plate implicit");
    expect_valid(hm[0], ray, "plate mesh");
    ASSERT_TRUE(hi.hit && hm[0].hit) << str(ray);
    const double vox = voxels_per_mm(g, ray.direction);
    EXPECT_LE(std::abs(hi.t - glm::length(hit_world - o)) * vox, 1e-6) << str(ray);
    EXPECT_LE(std::abs(hm[0].t - glm::length(hit_world - o)) * vox, 1e-4) << str(ray);
    const double outward = from_low ? -1.0 : 1.0;  // into the lumen, towards the camera's side
    EXPECT_GT(hi.normal.x * outward, 0.999) << str(ray);
    EXPECT_GT(hi.geometric_normal.x * outward, 0.999) << str(ray);
    EXPECT_GT(hm[0].normal.x * outward, 0.999) << str(ray);
    through.push_back(Ray{o, ray.direction, 0.0, 2.0 * glm::length(hit_world - o)});
  }
  std::vector<std::uint8_t> occ_i(through.size()), occ_m(through.size());
  paths.implicit->occluded(through, occ_i);
  paths.mesh->occluded(through, occ_m);
  EXPECT_EQ(std::count(occ_i.begin(), occ_i.end(), 0), 0);
  EXPECT_EQ(std::count(occ_m.begin(), occ_m.end(), 0), 0);
  // Parallel rays: inside the plate (x = 10 exactly) and in the air (x = 5 and on the
  // sample layer x = 9): no crossing anywhere along them.
  for (double x : {10.0, 5.0, 9.0}) {
    for (int k = 0; k < 8; ++k) {
      const double a = 0.7 * k;
      const glm::dvec3 o = g.world_from_voxel({x, 8.0, 7.0});
      const Ray ray{o, glm::dvec3(0.0, std::cos(a), std::sin(a)), 0.0, 1e9};
      const SurfaceHit hi = paths.implicit->trace(ray);
      std::vector<SurfaceHit> hm(1);
      paths.mesh->intersect({&ray, 1}, hm);
      EXPECT_FALSE(hi.hit) << "parallel at x " << x << " " << str(ray);
      EXPECT_FALSE(hm[0].hit) << "parallel at x " << x << " " << str(ray);
    }
  }
  expect_finite_frames(paths, camera_at(g.world_from_voxel({2, 8, 7}), g.world_from_voxel({10, 8, 7}), 80.0), "plate");
}

// Expected: the same sphere (R = 8.5 voxels) at 10 mm and at 0.01 mm spacing behaves the
// same in voxel units on both paths: hits within the bounds, unit normals, and a
// secondary-ray offset of 1e-3 voxel.
TEST(Stability, VeryLargeAndVerySmallSpacing) {
  for (double h : {10.0, 0.01}) {
    glm::dvec3 c;
    double r = 0.0;
    const BothPaths paths = standard_polyp({h, h, h}, {h * -3.0, h * 5.0, 0.0}, c, r);
    EXPECT_NEAR(paths.implicit->secondary_ray_offset(), 1e-3 * h, 1e-15) << "spacing " << h;
    Rng rng(91);
    double wi = 0.0, wm = 0.0;
    for (int i = 0; i < 150; ++i) {
      const glm::dvec3 d = glm::normalize(glm::dvec3(rng.normal(), rng.normal(), rng.normal()));
      const glm::dvec3 target = c + 0.8 * r * glm::dvec3(rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5));
      expect_polyp_hit(paths, Ray{target - 11.0 * h * d, d, 0.0, 1e9}, c, r, "spacing " + std::to_string(h), &wi, &wm);
    }
    std::printf("  spacing %g mm: max radial error implicit %.3g, mesh %.3g voxel\n", h, wi / h, wm / h);
    expect_finite_frames(paths, camera_at(c - glm::dvec3(0, 0, 11.0 * h), c), "spacing " + std::to_string(h));
  }
}

// Expected: a polyp of R = 20 mm sampled at 0.5 x 0.5 x 5 mm: implicit hits within 1e-3
// voxel of the brute-force trilinear root and within the (anisotropic) sampling bound
// of the sphere; mesh hits within the marching-cubes bound.
TEST(Stability, StronglyAnisotropicSpacing) {
  const glm::dvec3 h(0.5, 0.5, 5.0);
  const VolumeGeometry g = make_geometry({101, 101, 11}, h, {-25, -25, -25});
  const glm::dvec3 c(0.13, -0.21, 0.4);
  constexpr double kRadius = 20.0;
  const BothPaths paths = make_both(sample_field(g, polyp_field(c, kRadius, 100.0)));
  Rng rng(101);
  double wi = 0.0, wm = 0.0;
  for (int i = 0; i < 150; ++i) {
    // From the side, within the slab the grid covers.
    const double a = rng.uniform(0, 6.283185307179586);
    const glm::dvec3 eye = c + glm::dvec3(24.0 * std::cos(a), 24.0 * std::sin(a), rng.uniform(-8, 8));
    const glm::dvec3 target = c + glm::dvec3(rng.uniform(-8, 8), rng.uniform(-8, 8), rng.uniform(-8, 8));
    expect_polyp_hit(paths, Ray{eye, glm::normalize(target - eye), 0.0, 1e9}, c, kRadius, "anisotropic", &wi, &wm);
  }
  std::printf("  0.5 x 0.5 x 5 mm: max radial error implicit %.3g mm (bound %.3g), mesh %.3g mm (bound %.3g)\n", wi,
              implicit_sphere_bound(h, kRadius), wm, mesh_sphere_bound(h, kRadius));
  expect_finite_frames(paths, camera_at(c + glm::dvec3(24, 0, 0), c, 80.0), "anisotropic");
}

// Expected: a 2 x 2 x 2 volume holding a plane (a linear field, so the trilinear
// interpolant is exact): rays from every side at least 11.5° off the plane hit at the
// analytic depth (1e-6 voxel implicit, 1e-4 mesh); a ray beside the cell misses.
TEST(Stability, TwoByTwoByTwoVolume) {
  const VolumeGeometry g = make_geometry({2, 2, 2}, {1.5, 0.75, 2.0}, {3, -2, 1});
  const glm::dvec3 n = glm::normalize(glm::dvec3(1.0, 0.5, 0.25));
  const glm::dvec3 p0 = g.world_from_voxel({0.5, 0.5, 0.5});
  const BothPaths paths = make_both(sample_field(g, [&](const glm::dvec3& p) { return kIso + 300.0 * glm::dot(n, p - p0); }));
  EXPECT_GT(paths.faces, 0u);
  Rng rng(111);
  int hits = 0;
  for (int i = 0; i < 300; ++i) {
    const glm::dvec3 target = g.world_from_voxel({rng.uniform(0.05, 0.95), rng.uniform(0.05, 0.95), rng.uniform(0.05, 0.95)});
    // Project the target onto the plane; keep it if it is inside the cell.
    const glm::dvec3 on_plane = target - glm::dot(n, target - p0) * n;
    const glm::dvec3 idx = g.voxel_from_world(on_plane);
    if (!(idx.x > 0.02 && idx.x < 0.98 && idx.y > 0.02 && idx.y < 0.98 && idx.z > 0.02 && idx.z < 0.98)) continue;
    const glm::dvec3 d = glm::normalize(glm::dvec3(rng.normal(), rng.normal(), rng.normal()));
    // From the lumen side, not grazing: float samples place the plane to ~1e-7 mm, which a
    // grazing ray stretches by 1 / cos along its depth.
    if (std::abs(glm::dot(d, n)) < 0.2) continue;
    const glm::dvec3 dir = glm::dot(d, n) > 0 ? d : -d;
    const glm::dvec3 o = on_plane - 5.0 * dir;
    const Ray ray{o, dir, 0.0, 1e9};
    const SurfaceHit hi = paths.implicit->trace(ray);
    std::vector<SurfaceHit> hm(1);
    paths.mesh->intersect({&ray, 1}, hm);
    expect_valid(hi, ray, "2^3 implicit");
    expect_valid(hm[0], ray, "2^3 mesh");
    ASSERT_TRUE(hi.hit && hm[0].hit) << str(ray);
    ++hits;
    const double vox = voxels_per_mm(g, dir);
    EXPECT_LE(std::abs(hi.t - 5.0) * vox, 1e-6) << str(ray);
    EXPECT_LE(std::abs(hm[0].t - 5.0) * vox, 1e-4) << str(ray);
    EXPECT_NEAR(glm::dot(hi.normal, -n), 1.0, 1e-6);
  }
  EXPECT_GT(hits, 50);
  // A ray that passes beside the cell misses.
  const Ray beside{g.world_from_voxel({-1, -1, 3}), {0, 0, 1}, 0.0, 1e9};
  EXPECT_FALSE(paths.implicit->trace(beside).hit);
  expect_finite_frames(paths, camera_at(p0 - 6.0 * n, p0, 70.0, 16), "2x2x2");
}

// Expected: ±3e4 HU and ±1e30 HU half-spaces with iso −650: the face at the linear
// fraction (iso − low)/(high − low) between samples 9 and 10 (0.48917 and 0.5), hit by
// both paths (1e-6 voxel implicit, 1e-4 mesh), finite unit normals along −x.
TEST(Stability, ExtremeHuValues) {
  for (float magnitude : {3e4f, 1e30f}) {
    const auto volume = plate_volume(-magnitude, magnitude, /*half_space=*/true);
    const BothPaths paths = make_both(volume);
    const VolumeGeometry& g = volume->geometry();
    const double face = 9.0 + (static_cast<double>(kIso) + magnitude) / (2.0 * magnitude);
    Rng rng(121);
    for (int i = 0; i < 100; ++i) {
      const glm::dvec3 o = g.world_from_voxel({2.0, rng.uniform(2, 14), rng.uniform(2, 12)});
      const glm::dvec3 target = g.world_from_voxel({face, rng.uniform(3, 13), rng.uniform(3, 11)});
      const Ray ray{o, glm::normalize(target - o), 0.0, 1e9};
      const SurfaceHit hi = paths.implicit->trace(ray);
      std::vector<SurfaceHit> hm(1);
      paths.mesh->intersect({&ray, 1}, hm);
      expect_valid(hi, ray, "extreme implicit");
      expect_valid(hm[0], ray, "extreme mesh");
      ASSERT_TRUE(hi.hit && hm[0].hit) << "magnitude " << magnitude << " " << str(ray);
      const double vox = voxels_per_mm(g, ray.direction);
      EXPECT_LE(std::abs(hi.t - glm::length(target - o)) * vox, 1e-6) << "magnitude " << magnitude;
      EXPECT_LE(std::abs(hm[0].t - glm::length(target - o)) * vox, 1e-4) << "magnitude " << magnitude;
      EXPECT_LT(hi.normal.x, -0.999);
      EXPECT_LT(hm[0].normal.x, -0.999);
    }
    expect_finite_frames(paths, camera_at(g.world_from_voxel({2, 8, 7}), g.world_from_voxel({10, 8, 7}), 80.0),
                         "extreme HU " + std::to_string(magnitude));
  }
}

// Expected: the standard polyp at 1e5 mm from the origin gives the same depths as at the
// origin: within 1e-6 mm on the implicit path, 1e-3 mm on the mesh path (float local
// frame), and the same hits.
TEST(Stability, FarFromTheOrigin) {
  glm::dvec3 c_near;
  double r = 0.0;
  const BothPaths near_paths = standard_polyp({0.8, 0.8, 0.8}, {-9.0, 4.0, 2.0}, c_near, r);
  // The same samples, moved: only the tracers' handling of large coordinates differs.
  const glm::dvec3 shift(1e5, -1e5, 1e5);
  VolumeGeometry far_geometry = near_paths.volume->geometry();
  far_geometry.origin += shift;
  const glm::dvec3 c_far = c_near + shift;
  const BothPaths far_paths = make_both(std::make_shared<const Volume>(
      far_geometry, std::vector<float>(near_paths.volume->samples().begin(), near_paths.volume->samples().end())));
  EXPECT_GT(far_paths.implicit->secondary_ray_offset(), 0.0);
  EXPECT_LT(far_paths.implicit->secondary_ray_offset(), 1e-3);
  Rng rng(131);
  double worst_implicit = 0.0, worst_mesh = 0.0;
  for (int i = 0; i < 300; ++i) {
    const glm::dvec3 d = glm::normalize(glm::dvec3(rng.normal(), rng.normal(), rng.normal()));
    const glm::dvec3 offset = glm::dvec3(rng.uniform(-3, 3), rng.uniform(-3, 3), rng.uniform(-3, 3)) - 9.0 * d;
    const Ray a{c_near + offset, d, 0.0, 1e9};
    const Ray b{c_far + offset, d, 0.0, 1e9};
    const SurfaceHit ia = near_paths.implicit->trace(a), ib = far_paths.implicit->trace(b);
    std::vector<SurfaceHit> ma(1), mb(1);
    near_paths.mesh->intersect({&a, 1}, ma);
    far_paths.mesh->intersect({&b, 1}, mb);
    expect_valid(ib, b, "far implicit");
    expect_valid(mb[0], b, "far mesh");
    ASSERT_EQ(ia.hit, ib.hit) << str(b);
    if (ia.hit) {
      worst_implicit = std::max(worst_implicit, std::abs(ia.t - ib.t));
      EXPECT_NEAR(ia.t, ib.t, 1e-6) << str(b);
      EXPECT_LT(glm::length(ib.position - shift - ia.position), 1e-6) << str(b);
    }
    if (ma[0].hit && mb[0].hit) {
      worst_mesh = std::max(worst_mesh, std::abs(ma[0].t - mb[0].t));
      EXPECT_NEAR(ma[0].t, mb[0].t, 1e-3) << str(b);
    }
  }
  std::printf("  at 1e5 mm: max depth difference implicit %.3g mm, mesh %.3g mm\n", worst_implicit, worst_mesh);
  expect_finite_frames(far_paths, camera_at(c_far + glm::dvec3(0, 0, -9.0), c_far), "far from the origin");
}

// Expected: from a camera on the axis of an air tube (the colon lumen) of radius R = 7
// voxels along an oblique axis, every ray that leaves the axis at more than 37° hits
// the wall on both paths: the implicit exact depth within 1e-3 voxel of the brute-force
// trilinear root and its distance from the axis within the sampling bound of R, the mesh
// hit within the marching-cubes bound (the sphere bounds: the cylinder's one curvature
// 1/R is the sphere's), both normals pointing back towards the axis (into the lumen).
TEST(Stability, CylinderFromItsAxis) {
  const glm::dvec3 spacing(0.8, 0.8, 0.8);
  const VolumeGeometry g = make_geometry({29, 29, 29}, spacing, glm::dvec3(-11.2));
  const glm::dvec3 centre = g.world_from_voxel({14.3, 13.8, 14.1});  // off the samples
  const glm::dvec3 axis = glm::normalize(glm::dvec3(1.0, 0.4, 0.2));
  const double radius = 7.0 * spacing.x;
  auto distance_from_axis = [&](const glm::dvec3& p) {
    const glm::dvec3 d = p - centre;
    return glm::length(d - glm::dot(d, axis) * axis);
  };
  const BothPaths paths = make_both(
      sample_field(g, [&](const glm::dvec3& p) { return kIso + 125.0 * (distance_from_axis(p) - radius); }));
  double worst_implicit = 0.0, worst_mesh = 0.0;
  int rays = 0;
  for (int i = 0; i < 24; ++i) {
    for (int j = 1; j < 12; ++j) {
      const double phi = 2.0 * std::numbers::pi * i / 24.0, theta = std::numbers::pi * j / 12.0;
      const glm::dvec3 dir(std::sin(theta) * std::cos(phi), std::sin(theta) * std::sin(phi), std::cos(theta));
      if (std::abs(glm::dot(dir, axis)) > 0.8) continue;
      const Ray ray{centre, dir, 0.0, 1e9};
      const std::string what = "cylinder ray " + str(dir);
      const SurfaceHit hi = paths.implicit->trace(ray);
      std::vector<SurfaceHit> hm(1);
      paths.mesh->intersect({&ray, 1}, hm);
      expect_valid(hi, ray, what + " implicit");
      expect_valid(hm[0], ray, what + " mesh");
      ASSERT_TRUE(hi.hit && hm[0].hit) << what;
      const auto reference = brute_force_crossing(*paths.volume, kIso, ray, 0.01, 1e9);
      ASSERT_TRUE(reference.has_value()) << what;
      EXPECT_LE(std::abs(hi.t - *reference) * voxels_per_mm(g, ray.direction), 1e-3) << what;
      const double ei = std::abs(distance_from_axis(hi.position) - radius);
      const double em = std::abs(distance_from_axis(hm[0].position) - radius);
      EXPECT_LE(ei, 1.05 * implicit_sphere_bound(spacing, radius) + 1e-9) << what;
      EXPECT_LE(em, mesh_sphere_bound(spacing, radius)) << what;
      for (const SurfaceHit* h : {&hi, static_cast<const SurfaceHit*>(&hm[0])}) {
        const glm::dvec3 d = h->position - centre;
        const glm::dvec3 to_axis = -glm::normalize(d - glm::dot(d, axis) * axis);
        EXPECT_GT(glm::dot(h->normal, to_axis), 0.95) << what;
      }
      worst_implicit = std::max(worst_implicit, ei);
      worst_mesh = std::max(worst_mesh, em);
      ++rays;
    }
  }
  EXPECT_GT(rays, 150);
  std::printf("  cylinder, %d rays: max radial error implicit %.3g mm (bound %.3g), mesh %.3g mm (bound %.3g)\n", rays,
              worst_implicit, implicit_sphere_bound(spacing, radius), worst_mesh, mesh_sphere_bound(spacing, radius));
}

}  // namespace
}  // namespace colonray
