// Writing and reading colon surfaces as files, with per-vertex attributes.
//
// Formats, chosen by the extension (case-insensitive):
//   .ply  Stanford PLY, binary little-endian or ASCII: x y z, nx ny nz (float32), then the
//         chosen attributes as vertex properties named exactly as the attributes (float,
//         double, int; a 3-vector attribute becomes <name>_x, <name>_y, <name>_z), then an
//         optional `quality` (float32) for MeshLab; faces as `list uchar int
//         vertex_indices`. Positions are float32 in PLY: about 3e-5 mm of rounding at
//         500 mm from the world origin.
//   .vtp  VTK XML PolyData, binary (raw appended data) or ASCII: Points (float64, exact),
//         point-data arrays named as the attributes (Float32, Float64, Int32; 3-vectors as
//         3 components) plus "Normals" (Float32), triangles as Polys.
//   .obj  Wavefront OBJ, text, geometry only: v (shortest exact decimal of the double),
//         vn, f v//vn.
//   .stl  STL, binary (ASCII if options.ascii), geometry only: facet normals (unit face
//         normals, into the lumen — STL's "outward", away from the tissue), float32 corners.
// Every file is in world LPS millimetres with normals into the lumen and says so the way
// 3D Slicer reads it (vtkMRMLModelStorageNode): a `SPACE` field-data string "LPS" in .vtp,
// a `comment SPACE=LPS` line in .ply, "SPACE=LPS" in the .stl header and in the leading
// comment of the .obj; Slicer then converts to its RAS scene itself. ParaView and MeshLab
// show the coordinates as they are (LPS).
// docs/mesh-export.md describes each attribute and how to open the files.
//
// Why colonray writes these formats itself rather than through OpenMesh's writers:
// OpenMesh's PLY writer has no header comments (no SPACE=LPS), writes every persistent
// property it finds and only scalar ones; its OBJ writer drops properties and has no
// comment either; its STL writer returned false and wrote an empty file (shared/LIBS.md);
// it has no VTK XML writer. Reading stays with OpenMesh (read_mesh).
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "meshing/surface_mesh.h"

namespace colonray {

struct MeshExportOptions {
  // PLY, VTP and STL: text instead of binary. Floating-point values are written in their
  // shortest round-trip decimal form, so a text file reads back exactly the values a
  // binary one holds. OBJ is always text.
  bool ascii = false;
  // Vertex properties to export, by name, in this order (meshing/surface_mesh.h names:
  // shape_index, curvedness, k1, k2, k1_direction, k2_direction, contrast,
  // contrast_peak_hu, ao, displacement, wall_thickness, or any other vertex property the
  // mesh holds, e.g. "shape_index_mesh"). Supported property types: float, double, int
  // (labels: never uchar, which ASCII PLY readers mangle), OpenMesh::Vec3f and Vec3d.
  // Only .ply and .vtp carry attributes. Empty: geometry only (persistent properties
  // are never written unless listed).
  std::vector<std::string> attributes{};
  // A scalar (float, double or int) vertex property to single out for viewers. PLY: an
  // extra float32 vertex property `quality` with its values, which MeshLab reads as
  // per-vertex quality ("Colorize by vertex quality"). VTP: the active scalars
  // (PointData Scalars="..."), which ParaView and Slicer colour by first; it is exported
  // even if `attributes` does not list it. Empty: none.
  std::string quality_attribute{};
};

// Writes `mesh` to `path` in the format of its extension: positions, vertex normals and
// faces in mesh order, plus options.attributes (.ply, .vtp). The file is written beside
// the target and renamed into place (AtomicOutput), so a failure leaves no file behind,
// and every check below happens before anything is written.
// Throws InvalidInput:
//  - for an extension other than .ply, .vtp, .obj, .stl (naming it and listing those);
//  - for an attribute the mesh does not have, unknown or not computed (naming it and
//    listing the mesh's exportable properties), listed twice, of an unsupported type, or
//    whose name is not [A-Za-z0-9_.-]+ or clashes with a name the format uses itself
//    (x, y, z, nx, ny, nz, quality, vertex_indices in PLY; Normals in VTP);
//  - for a quality_attribute that is missing or not scalar;
//  - for attributes or a quality attribute with .obj or .stl (geometry only);
//  - if the mesh holds deleted vertices or faces (call garbage_collection() first), or,
//    for .stl, a face that is not a triangle.
// Throws IoError naming the file if its folder cannot be made or writing fails.
void write_mesh(const SurfaceMesh& mesh, const std::filesystem::path& path,
                const MeshExportOptions& options = {});

// Names of the vertex properties write_mesh can export from `mesh` (supported types,
// OpenMesh's internal ones excluded), in the mesh's property order.
std::vector<std::string> exportable_vertex_properties(const SurfaceMesh& mesh);

struct MeshReadOptions {
  // Refuse a mesh whose reading would need more than this many bytes
  // (ply_mesh_bytes of the header's vertex and face counts, meshing/ply_check.h), checked
  // before OpenMesh allocates anything (0: memory_limit_bytes(), half the physical memory).
  std::uint64_t max_bytes = 0;
};

// Reads a PLY mesh with its vertex normals (ASCII or binary). The whole file is checked
// first (check_ply_file, meshing/ply_check.h: header grammar, counts the file can hold,
// complete records, finite coordinates, vertex indices in range), then OpenMesh reads it.
// Throws InvalidInput unless the extension is .ply or for PLY content read_mesh does not
// support (naming the property), IoError naming the file if it is missing, unreadable,
// damaged (naming the header line or the element record), has no vertex normals, or
// needs more memory than options.max_bytes.
SurfaceMesh read_mesh(const std::filesystem::path& path, const MeshReadOptions& options = {});

}  // namespace colonray
