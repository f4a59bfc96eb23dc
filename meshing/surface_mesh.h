// The colon surface: an OpenMesh triangle mesh in world LPS millimetres whose vertex
// normals point into the lumen (DESIGN.md), plus the names of the per-vertex
// properties later stages attach (shape index, curvedness, contrast labels, AO, ...).
//
// Property names are the attribute names users see in exported meshes; keep them in
// this one header.
#pragma once

#include <cstdint>
#include <optional>
#include <string_view>

#include <OpenMesh/Core/Mesh/TriMesh_ArrayKernelT.hh>

namespace colonray {

struct SurfaceMeshTraits : public OpenMesh::DefaultTraits {
  // Double precision points: volumes may sit far from the world origin.
  using Point = OpenMesh::Vec3d;
  // Unit vertex normals from the volume gradient, pointing into the lumen.
  using Normal = OpenMesh::Vec3f;
  VertexAttributes(OpenMesh::Attributes::Normal);
  HalfedgeAttributes(OpenMesh::Attributes::PrevHalfedge);
  FaceAttributes(OpenMesh::Attributes::None);
  EdgeAttributes(OpenMesh::Attributes::None);
};

using SurfaceMesh = OpenMesh::TriMesh_ArrayKernelT<SurfaceMeshTraits>;

// Names of per-vertex properties (and of the exported attributes).
namespace vertex_property {
inline constexpr const char* kShapeIndex = "shape_index";        // float, [0, 1]
inline constexpr const char* kCurvedness = "curvedness";         // float, mm^-1, >= 0
inline constexpr const char* kK1 = "k1";                         // float, mm^-1, k1 >= k2
inline constexpr const char* kK2 = "k2";                         // float, mm^-1
inline constexpr const char* kK1Direction = "k1_direction";      // Vec3f, unit, tangent
inline constexpr const char* kK2Direction = "k2_direction";      // Vec3f, unit, tangent
inline constexpr const char* kContrast = "contrast";             // int, cluster id, 0 = none
inline constexpr const char* kContrastPeak = "contrast_peak_hu"; // float, HU, 0 where none
inline constexpr const char* kAmbientOcclusion = "ao";           // float, [0, 1], 1 = open
inline constexpr const char* kDisplacement = "displacement";     // float, mm
inline constexpr const char* kWallThickness = "wall_thickness";  // float, mm
}  // namespace vertex_property

// The vertex property `name` of type T, added (and marked persistent, so PLY and OM
// writers export it) if it does not exist yet.
template <typename T>
OpenMesh::VPropHandleT<T> ensure_vertex_property(SurfaceMesh& mesh, const char* name) {
  OpenMesh::VPropHandleT<T> handle;
  if (!mesh.get_property_handle(handle, name)) {
    mesh.add_property(handle, name);
    mesh.property(handle).set_persistent(true);
  }
  return handle;
}

// The vertex property `name` of type T if the mesh has one.
template <typename T>
std::optional<OpenMesh::VPropHandleT<T>> find_vertex_property(const SurfaceMesh& mesh,
                                                              const char* name) {
  OpenMesh::VPropHandleT<T> handle;
  if (!mesh.get_property_handle(handle, name)) return std::nullopt;
  return handle;
}

}  // namespace colonray

namespace colonray {

struct IsoSurface;

// What happened when a triangle soup became a SurfaceMesh.
struct MeshBuildReport {
  std::size_t vertices = 0;
  std::size_t faces = 0;
  // Triangles OpenMesh refused (complex edge or vertex, repeated vertex index): they
  // are counted here and reported by the caller, never dropped silently.
  std::size_t rejected_faces = 0;
};

// Builds the OpenMesh surface from marching-cubes output: points, vertex normals and
// faces in the same order. Faces that repeat a vertex are rejected before OpenMesh
// sees them (OpenMesh aborts on those).
SurfaceMesh to_surface_mesh(const IsoSurface& surface, MeshBuildReport* report = nullptr);

}  // namespace colonray
