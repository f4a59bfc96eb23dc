// The one translation unit with CGAL (shared/LIBS.md: CGAL + OpenMesh cost about 20 s and
// 1.1 GB to compile, and CGAL's flags such as -frounding-math stay out of everything else;
// features/CMakeLists.txt builds this file apart).
#include "features/mesh_curvature.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

#include <CGAL/Monge_via_jet_fitting.h>
#include <CGAL/Simple_cartesian.h>
#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#include "src/core/check.h"
#include "src/core/errors.h"
#include "src/core/progress.h"

namespace colonray {
namespace {

using Kernel = CGAL::Simple_cartesian<double>;
using MongeFit = CGAL::Monge_via_jet_fitting<Kernel>;
using MongeForm = MongeFit::Monge_form;

constexpr int kMaxRings = 8;

// Per-thread scratch: a visit stamp per vertex (so a BFS costs only what it touches),
// the BFS queue and the fitted points.
struct Scratch {
  std::vector<std::uint32_t> stamp;
  std::uint32_t generation = 0;
  std::vector<int> queue;
  std::vector<Kernel::Point_3> points;
};

// The vertex first (CGAL takes the first point as the origin of the fit), then its
// k-ring in breadth-first order of OpenMesh's circulators (deterministic).
void gather_k_ring(const SurfaceMesh& mesh, int v, int rings, Scratch& s) {
  if (s.stamp.size() != mesh.n_vertices()) {
    s.stamp.assign(mesh.n_vertices(), 0);
    s.generation = 0;
  }
  if (++s.generation == 0) {  // wrapped: clear the stamps once every 2^32 vertices
    std::fill(s.stamp.begin(), s.stamp.end(), 0u);
    s.generation = 1;
  }
  s.queue.clear();
  s.points.clear();
  s.queue.push_back(v);
  s.stamp[static_cast<std::size_t>(v)] = s.generation;
  std::size_t ring_begin = 0;
  for (int ring = 0; ring <= rings; ++ring) {
    const std::size_t ring_end = s.queue.size();
    for (std::size_t i = ring_begin; i < ring_end; ++i) {
      const auto vh = mesh.vertex_handle(static_cast<unsigned>(s.queue[i]));
      const auto& p = mesh.point(vh);
      s.points.emplace_back(p[0], p[1], p[2]);
      if (ring == rings) continue;
      for (const auto nb : mesh.vv_range(vh)) {
        std::uint32_t& mark = s.stamp[static_cast<std::size_t>(nb.idx())];
        if (mark == s.generation) continue;
        mark = s.generation;
        s.queue.push_back(nb.idx());
      }
    }
    ring_begin = ring_end;
  }
}

// Unit normal into the lumen: the vertex normal, or the area-weighted normal of the
// incident faces (they wind counter-clockwise seen from the lumen). Zero if neither exists.
glm::dvec3 lumen_normal(const SurfaceMesh& mesh, SurfaceMesh::VertexHandle vh) {
  const auto& nv = mesh.normal(vh);
  glm::dvec3 n(nv[0], nv[1], nv[2]);
  double len = glm::length(n);
  if (len > 0.0 && std::isfinite(len)) return n / len;
  n = glm::dvec3(0.0);
  for (const auto fh : mesh.vf_range(vh)) {
    glm::dvec3 p[3];
    int k = 0;
    for (const auto fv : mesh.fv_range(fh)) {
      if (k == 3) break;
      const auto& q = mesh.point(fv);
      p[k++] = glm::dvec3(q[0], q[1], q[2]);
    }
    if (k == 3) n += glm::cross(p[1] - p[0], p[2] - p[0]);
  }
  len = glm::length(n);
  return len > 0.0 && std::isfinite(len) ? n / len : glm::dvec3(0.0);
}

glm::dvec3 any_tangent(const glm::dvec3& n) {
  const glm::dvec3 a = std::abs(n.x) <= std::abs(n.y) && std::abs(n.x) <= std::abs(n.z)
                           ? glm::dvec3(1, 0, 0)
                       : std::abs(n.y) <= std::abs(n.z) ? glm::dvec3(0, 1, 0)
                                                        : glm::dvec3(0, 0, 1);
  return glm::normalize(glm::cross(n, a));
}

struct VertexCurvature {
  bool defined = false;
  double k1 = 0.0, k2 = 0.0;
  glm::dvec3 d1{0.0}, d2{0.0};
};

VertexCurvature fit_vertex(const SurfaceMesh& mesh, int v, const MeshCurvatureOptions& options,
                           Scratch& scratch) {
  VertexCurvature out;
  const auto vh = mesh.vertex_handle(static_cast<unsigned>(v));
  const glm::dvec3 n = lumen_normal(mesh, vh);
  if (n == glm::dvec3(0.0)) return out;
  const glm::dvec3 tangent = any_tangent(n);
  out.d1 = tangent;
  out.d2 = glm::cross(n, tangent);

  gather_k_ring(mesh, v, options.rings, scratch);
  const std::size_t d = static_cast<std::size_t>(options.fitting_degree);
  if (scratch.points.size() < (d + 1) * (d + 2) / 2) return out;

  MongeFit fit;
  MongeForm form = fit(scratch.points.begin(), scratch.points.end(), d, 2);
  // CGAL's curvatures are positive bending towards its normal; ours towards the tissue,
  // away from the lumen: orient the Monge frame with −n.
  form.comply_wrt_given_normal(Kernel::Vector_3(-n.x, -n.y, -n.z));
  const double k1 = form.principal_curvatures(0);
  const double k2 = form.principal_curvatures(1);
  const auto& dmax = form.maximal_principal_direction();
  glm::dvec3 d1(dmax.x(), dmax.y(), dmax.z());
  d1 -= glm::dot(d1, n) * n;
  const double d1_length = glm::length(d1);
  if (!std::isfinite(k1) || !std::isfinite(k2) || !(d1_length > 1e-6) ||
      !std::isfinite(d1_length)) {
    return out;
  }
  out.defined = true;
  if (curvedness(k1, k2) >= kPlanarCurvedness) {
    out.k1 = std::max(k1, k2);
    out.k2 = std::min(k1, k2);
    out.d1 = d1 / d1_length;
    if (k1 < k2) out.d1 = glm::cross(n, out.d1);  // CGAL keeps k1 >= k2; never relied on
    out.d2 = glm::cross(n, out.d1);
  }
  return out;
}

}  // namespace

CurvatureReport compute_mesh_curvature(SurfaceMesh& mesh, const MeshCurvatureOptions& options,
                                       Progress* progress) {
  if (options.rings < 1 || options.rings > kMaxRings) {
    throw InvalidInput(concat("mesh curvature: rings is ", options.rings, "; expected 1 to ",
                              kMaxRings, " (3 recommended)"));
  }
  if (options.fitting_degree < 2 || options.fitting_degree > 4) {
    throw InvalidInput(concat("mesh curvature: fitting_degree is ", options.fitting_degree,
                              "; expected 2, 3 or 4 (2 recommended)"));
  }
  if (mesh.has_vertex_status()) {
    for (const auto vh : mesh.all_vertices()) {
      if (mesh.status(vh).deleted()) {
        throw InvalidInput(concat("mesh curvature: vertex ", vh.idx(),
                                  " is deleted; call garbage_collection() first"));
      }
    }
  }
  const std::size_t n = mesh.n_vertices();
  // Properties are created before the parallel pass (adding one is not thread-safe).
  const CurvatureOutputs out = curvature_outputs(mesh, options.property_suffix, options.write_principal_curvatures,
                                                 options.write_principal_directions);
  CHECK(out.shape_index->size() == n, "property size ", out.shape_index->size(), " for ", n, " vertices");

  std::vector<std::uint8_t> undefined(n, 0);
  const SurfaceMesh& cmesh = mesh;
  tbb::enumerable_thread_specific<Scratch> scratch;
  tbb::parallel_for(
      tbb::blocked_range<std::size_t>(0, n, 256),
      [&](const tbb::blocked_range<std::size_t>& range) {
        Scratch& s = scratch.local();
        for (std::size_t i = range.begin(); i != range.end(); ++i) {
          const VertexCurvature c = fit_vertex(cmesh, static_cast<int>(i), options, s);
          undefined[i] = c.defined ? 0 : 1;
          out.write(i, shape_index(c.k1, c.k2), curvedness(c.k1, c.k2), c.k1, c.k2);
          out.write_directions(i, c.d1, c.d2);
        }
        if (progress) progress->advance(range.size());
      });
  CurvatureReport report;
  report.vertices = n;
  for (const std::uint8_t u : undefined) report.undefined += u;
  return report;
}

}  // namespace colonray
