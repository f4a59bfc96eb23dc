#include "meshing/mesh_export.h"

#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>

#include <gtest/gtest.h>

#include "meshing/marching_cubes.h"
#include "meshing/mesh_topology.h"
#include "meshing/surface_mesh.h"
#include "src/core/errors.h"

namespace colonray {
namespace fs = std::filesystem;
namespace {

// A fresh folder per test, removed afterwards.
class MeshExport : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("colonray_mesh_export_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  // Files in `folder`, hidden temporaries included.
  static std::size_t file_count(const fs::path& folder) {
    std::size_t n = 0;
    for ([[maybe_unused]] const auto& entry : fs::directory_iterator(folder)) ++n;
    return n;
  }

  fs::path dir_;
};

// A marching-cubes sphere far from the world origin (as scans sit in LPS).
SurfaceMesh sphere_mesh() {
  VolumeGeometry g;
  g.dims = {20, 20, 16};
  g.spacing = {0.7, 0.7, 1.0};
  g.origin = {-180.3, -250.1, 1320.7};
  Volume v(g, 0.0f);
  const glm::dvec3 centre = g.world_from_voxel(glm::dvec3(9.6, 9.2, 7.4));
  for (int k = 0; k < g.dims.z; ++k)
    for (int j = 0; j < g.dims.y; ++j)
      for (int i = 0; i < g.dims.x; ++i) {
        const double d = glm::length(g.world_from_voxel(glm::dvec3(i, j, k)) - centre);
        v.at(i, j, k) = static_cast<float>(std::clamp(-650.0 + 175.0 * (d - 5.0), -1000.0, 300.0));
      }
  MeshBuildReport report;
  SurfaceMesh mesh = to_surface_mesh(marching_cubes(v, MarchingCubesOptions{}), &report);
  EXPECT_EQ(report.rejected_faces, 0u);
  return mesh;
}

std::string read_header(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::string header, line;
  while (std::getline(in, line)) {
    header += line + "\n";
    if (line == "end_header") break;
  }
  return header;
}

void expect_round_trip(const SurfaceMesh& original, const SurfaceMesh& back,
                       const std::string& what) {
  ASSERT_EQ(back.n_vertices(), original.n_vertices()) << what;
  ASSERT_EQ(back.n_faces(), original.n_faces()) << what;
  for (std::size_t n = 0; n < original.n_vertices(); ++n) {
    const auto vh = original.vertex_handle(static_cast<unsigned>(n));
    const auto p = original.point(vh), q = back.point(back.vertex_handle(static_cast<unsigned>(n)));
    for (int c = 0; c < 3; ++c) {
      // OpenMesh's PLY stores positions as float32: exact to the stored float.
      ASSERT_EQ(q[c], static_cast<double>(static_cast<float>(p[c]))) << what << " vertex " << n;
      ASSERT_NEAR(q[c], p[c], 1e-4) << what << " vertex " << n;
    }
    ASSERT_EQ(back.normal(back.vertex_handle(static_cast<unsigned>(n))), original.normal(vh))
        << what << " vertex " << n;
  }
  // Faces in the same order over the same vertices.
  auto f_back = back.faces().begin();
  for (const auto fh : original.faces()) {
    std::vector<int> a, b;
    for (const auto vh : original.fv_range(fh)) a.push_back(vh.idx());
    for (const auto vh : back.fv_range(*f_back)) b.push_back(vh.idx());
    ASSERT_EQ(a, b) << what << " face " << fh.idx();
    ++f_back;
  }
  const MeshTopology t = analyze_topology(back);
  EXPECT_TRUE(t.closed_and_consistent()) << what;
  EXPECT_EQ(t.euler_characteristic, 2) << what;
}

TEST_F(MeshExport, BinaryAndAsciiRoundTrip) {
  SurfaceMesh mesh = sphere_mesh();
  ASSERT_GT(mesh.n_faces(), 200u);
  // A persistent property must not leak into the file until the attribute export
  // decides which ones to write.
  const auto si = ensure_vertex_property<float>(mesh, vertex_property::kShapeIndex);
  for (const auto vh : mesh.vertices()) mesh.property(si, vh) = 0.25f;

  const fs::path binary = dir_ / "sphere.ply";
  write_mesh(mesh, binary);
  const std::string bh = read_header(binary);
  EXPECT_NE(bh.find("format binary_little_endian"), std::string::npos) << bh;
  EXPECT_NE(bh.find("property float nx"), std::string::npos) << bh;
  EXPECT_EQ(bh.find("shape_index"), std::string::npos) << bh;
  expect_round_trip(mesh, read_mesh(binary), "binary");

  const fs::path ascii = dir_ / "nested" / "sphere_ascii.PLY";  // folder made, case ignored
  write_mesh(mesh, ascii, MeshExportOptions{.ascii = true});
  const std::string ah = read_header(ascii);
  EXPECT_NE(ah.find("format ascii"), std::string::npos) << ah;
  EXPECT_EQ(ah.find("shape_index"), std::string::npos) << ah;
  expect_round_trip(mesh, read_mesh(ascii), "ascii");

  EXPECT_EQ(file_count(dir_), 2u);  // sphere.ply and nested/, no temporaries
  EXPECT_EQ(file_count(dir_ / "nested"), 1u);
}

TEST_F(MeshExport, OverwritesAnExistingFile) {
  const SurfaceMesh mesh = sphere_mesh();
  const fs::path path = dir_ / "out.ply";
  { std::ofstream(path) << "old contents"; }
  write_mesh(mesh, path);
  EXPECT_EQ(read_mesh(path).n_faces(), mesh.n_faces());
  EXPECT_EQ(file_count(dir_), 1u);
}

TEST_F(MeshExport, FailuresThrowAndLeaveNothing) {
  const SurfaceMesh mesh = sphere_mesh();

  // The folder cannot be made: a regular file stands where it should be.
  const fs::path blocker = dir_ / "not_a_folder";
  { std::ofstream(blocker) << "x"; }
  try {
    write_mesh(mesh, blocker / "sub" / "mesh.ply");
    FAIL() << "writing below a regular file succeeded";
  } catch (const IoError& e) {
    EXPECT_NE(std::string(e.what()).find("mesh.ply"), std::string::npos) << e.what();
  }

  // The target is an existing folder: the write succeeds, the rename fails.
  fs::create_directories(dir_ / "taken.ply");
  EXPECT_THROW(write_mesh(mesh, dir_ / "taken.ply"), IoError);
  EXPECT_TRUE(fs::is_directory(dir_ / "taken.ply"));
  EXPECT_EQ(file_count(dir_), 2u);  // the blocker and the folder, no temporaries

  // OpenMesh itself cannot write (procfs takes no new files, even for root).
  if (fs::is_directory("/proc/self")) {
    try {
      write_mesh(mesh, "/proc/colonray_mesh_export_test.ply");
      FAIL() << "writing into /proc succeeded";
    } catch (const IoError& e) {
      EXPECT_NE(std::string(e.what()).find("colonray_mesh_export_test.ply"), std::string::npos)
          << e.what();
    }
    EXPECT_FALSE(fs::exists("/proc/colonray_mesh_export_test.ply"));
  }

  // Extensions write_mesh does not write (.ply, .vtp, .obj, .stl are covered by
  // test_mesh_attributes_export.cpp).
  for (const char* name : {"mesh.off", "mesh.vtk", "mesh"}) {
    try {
      write_mesh(mesh, dir_ / name);
      FAIL() << name << " was accepted";
    } catch (const InvalidInput& e) {
      EXPECT_NE(std::string(e.what()).find(".ply"), std::string::npos) << e.what();
    }
  }
  EXPECT_EQ(file_count(dir_), 2u);

  // Reading: missing file, not a PLY, no normals.
  EXPECT_THROW(read_mesh(dir_ / "missing.ply"), IoError);
  EXPECT_THROW(read_mesh(dir_ / "mesh.obj"), InvalidInput);
  { std::ofstream(dir_ / "garbage.ply") << "this is not a mesh\n"; }
  EXPECT_THROW(read_mesh(dir_ / "garbage.ply"), IoError);
  {
    std::ofstream(dir_ / "no_normals.ply")
        << "ply\nformat ascii 1.0\nelement vertex 3\n"
           "property float x\nproperty float y\nproperty float z\n"
           "element face 1\nproperty list uchar int vertex_indices\n"
           "end_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n";
  }
  try {
    read_mesh(dir_ / "no_normals.ply");
    FAIL() << "a PLY without normals was accepted";
  } catch (const IoError& e) {
    EXPECT_NE(std::string(e.what()).find("normals"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace colonray
