#include "meshing/surface_mesh.h"

#include <OpenMesh/Core/System/omstream.hh>

#include "meshing/marching_cubes.h"

namespace colonray {

SurfaceMesh to_surface_mesh(const IsoSurface& surface, MeshBuildReport* report) {
  SurfaceMesh mesh;
  const std::size_t nv = surface.positions.size();
  const std::size_t nf = surface.triangles.size();
  // A marching-cubes mesh has about 3 edges per 2 triangles... E = 3F/2 for a closed mesh.
  mesh.reserve(nv, nf * 3 / 2 + 16, nf);
  for (std::size_t i = 0; i < nv; ++i) {
    const glm::dvec3& p = surface.positions[i];
    const auto vh = mesh.add_vertex(SurfaceMesh::Point(p.x, p.y, p.z));
    if (i < surface.normals.size()) {
      const glm::vec3& n = surface.normals[i];
      mesh.set_normal(vh, SurfaceMesh::Normal(n.x, n.y, n.z));
    }
  }
  // OpenMesh reports refused faces on omerr(); we count them instead of printing
  // hundreds of lines, and the caller reports the count.
  const bool was_enabled = ::omerr().is_enabled();
  ::omerr().disable();
  std::size_t rejected = 0;
  for (const auto& t : surface.triangles) {
    if (t[0] == t[1] || t[1] == t[2] || t[0] == t[2] || t[0] >= nv || t[1] >= nv || t[2] >= nv) {
      ++rejected;
      continue;
    }
    const auto fh = mesh.add_face(mesh.vertex_handle(static_cast<int>(t[0])),
                                  mesh.vertex_handle(static_cast<int>(t[1])),
                                  mesh.vertex_handle(static_cast<int>(t[2])));
    if (!fh.is_valid()) ++rejected;
  }
  if (was_enabled) ::omerr().enable();
  if (report) {
    report->vertices = mesh.n_vertices();
    report->faces = mesh.n_faces();
    report->rejected_faces = rejected;
  }
  return mesh;
}

}  // namespace colonray
