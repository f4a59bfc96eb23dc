// Writing and reading colon surfaces as files, through OpenMesh's IO.
//
// For now PLY only, with vertex positions (world LPS mm) and unit vertex normals (into
// the lumen). OpenMesh's PLY writer stores positions as float32 even for our double
// points: about 3e-5 mm of rounding at 500 mm from the world origin. The attribute export will add
// .vtp, .obj and .stl and the per-vertex properties named in surface_mesh.h; MeshExportOptions is
// where the list of attribute names will go.
#pragma once

#include <filesystem>

#include "meshing/surface_mesh.h"

namespace colonray {

struct MeshExportOptions {
  // PLY: ASCII instead of binary little-endian. ASCII writes 17 significant digits, so
  // it reads back exactly the floats a binary file holds.
  bool ascii = false;
  // (Planned: `std::vector<std::string> attributes`, vertex property names to export;
  // until then only positions and normals are written, never other properties.)
};

// Writes `mesh` to `path`: positions and vertex normals, faces in mesh order. The file
// is written beside the target and renamed into place (AtomicOutput), so a failure
// leaves no file behind. Throws InvalidInput naming the extension unless it is .ply
// (case-insensitive), IoError naming the file if the folder cannot be made or OpenMesh
// reports a write failure.
void write_mesh(const SurfaceMesh& mesh, const std::filesystem::path& path,
                const MeshExportOptions& options = {});

// Reads a PLY mesh with its vertex normals (ASCII or binary). Throws InvalidInput unless
// the extension is .ply, IoError naming the file if it is missing, unreadable or has no
// vertex normals.
SurfaceMesh read_mesh(const std::filesystem::path& path);

}  // namespace colonray
