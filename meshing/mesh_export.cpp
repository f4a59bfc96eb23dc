// OpenMesh asks for MeshIO.hh before any mesh kernel header, so that its readers and
// writers are registered for the mesh types that follow.
#include <OpenMesh/Core/IO/MeshIO.hh>

#include "meshing/mesh_export.h"

#include <algorithm>
#include <cctype>
#include <string>

#include "src/core/atomic_file.h"
#include "src/core/errors.h"

namespace colonray {
namespace {

std::string lower_extension(const std::filesystem::path& path) {
  std::string ext = path.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return ext;
}

void require_ply(const std::filesystem::path& path, const char* what) {
  const std::string ext = lower_extension(path);
  if (ext != ".ply") {
    throw InvalidInput(concat(path.string(), ": cannot ", what, " a mesh with extension \"", ext,
                              "\"; expected .ply"));
  }
}

// 17 significant digits: enough to read any double (and so any float) back exactly.
constexpr std::streamsize kAsciiPrecision = 17;

// OpenMesh's PLY writer exports every persistent property it finds through the
// exporter's kernel, with or without Options::Custom (measured with OpenMesh 9.0; a null
// kernel crashes it). Until the attribute export chooses which properties to write, we
// hand it a kernel without properties, so only positions and normals are written.
class GeometryExporter : public OpenMesh::IO::ExporterT<SurfaceMesh> {
 public:
  explicit GeometryExporter(const SurfaceMesh& mesh) : ExporterT(mesh) {}
  const OpenMesh::BaseKernel* kernel() override { return &no_properties_; }

 private:
  OpenMesh::BaseKernel no_properties_;
};

}  // namespace

void write_mesh(const SurfaceMesh& mesh, const std::filesystem::path& path,
                const MeshExportOptions& options) {
  require_ply(path, "write");
  AtomicOutput output(path);
  // The temporary keeps the .ply extension, by which OpenMesh picks its writer.
  OpenMesh::IO::Options opt = OpenMesh::IO::Options::VertexNormal;
  if (!options.ascii) opt += OpenMesh::IO::Options::Binary | OpenMesh::IO::Options::LSB;
  GeometryExporter exporter(mesh);
  if (!OpenMesh::IO::IOManager().write(output.temp_path().string(), exporter, opt,
                                       kAsciiPrecision)) {
    throw IoError(concat(path.string(), ": OpenMesh could not write the mesh (", mesh.n_vertices(),
                         " vertices, ", mesh.n_faces(), " faces)"));
  }
  output.commit();
}

SurfaceMesh read_mesh(const std::filesystem::path& path) {
  require_ply(path, "read");
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) {
    throw IoError(concat(path.string(), ": no such file"));
  }
  SurfaceMesh mesh;
  OpenMesh::IO::Options opt = OpenMesh::IO::Options::VertexNormal;
  if (!OpenMesh::IO::read_mesh(mesh, path.string(), opt)) {
    throw IoError(concat(path.string(), ": OpenMesh could not read it as a PLY mesh"));
  }
  if (!opt.check(OpenMesh::IO::Options::VertexNormal)) {
    throw IoError(concat(path.string(), ": the mesh has no vertex normals (nx, ny, nz)"));
  }
  return mesh;
}

}  // namespace colonray
