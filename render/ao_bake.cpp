#include "render/ao_bake.h"

#include <cmath>
#include <vector>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "src/core/progress.h"

namespace colonray {

namespace {

// Stream separating vertex keys from pixel keys (x, y) of the same seed.
constexpr std::uint64_t kVertexStream = 0xa0baceULL;

bool finite_nonzero(const glm::dvec3& v) {
  return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z) && glm::dot(v, v) > 1e-24;
}

}  // namespace

void bake_vertex_ao(SurfaceMesh& mesh, const SurfaceTracer& tracer, const AoSampler& sampler, std::uint64_t seed,
                    Progress* progress) {
  const auto handle = ensure_vertex_property<float>(mesh, vertex_property::kAmbientOcclusion);
  const std::size_t n = mesh.n_vertices();
  std::vector<float> values(n, 1.0f);
  const bool has_normals = mesh.has_vertex_normals();
  // Writes go to disjoint entries of `values`; the mesh is only read inside the loop.
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 256), [&](const tbb::blocked_range<std::size_t>& range) {
    for (std::size_t i = range.begin(); i != range.end(); ++i) {
      const SurfaceMesh::VertexHandle v(static_cast<int>(i));
      const SurfaceMesh::Point& p = mesh.point(v);
      glm::dvec3 normal(0.0);
      if (has_normals) {
        const SurfaceMesh::Normal& vn = mesh.normal(v);
        normal = glm::dvec3(vn[0], vn[1], vn[2]);
      }
      if (!finite_nonzero(normal)) {
        normal = glm::dvec3(0.0);
        for (auto f = mesh.cvf_iter(v); f.is_valid(); ++f) {
          auto h = mesh.cfv_iter(*f);
          const SurfaceMesh::Point a = mesh.point(*h);
          const SurfaceMesh::Point b = mesh.point(*++h);
          const SurfaceMesh::Point c = mesh.point(*++h);
          const SurfaceMesh::Point cross = (b - a) % (c - a);
          normal += glm::dvec3(cross[0], cross[1], cross[2]);
        }
      }
      if (finite_nonzero(normal)) {
        normal = glm::normalize(normal);
        values[i] = static_cast<float>(sampler.occlusion_factor(tracer, glm::dvec3(p[0], p[1], p[2]), normal, normal,
                                                                seed, kVertexStream, i));
      }
      if (progress) progress->advance(1);
    }
  });
  for (std::size_t i = 0; i < n; ++i) mesh.property(handle, SurfaceMesh::VertexHandle(static_cast<int>(i))) = values[i];
}

}  // namespace colonray
