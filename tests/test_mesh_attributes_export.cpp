// Annotated mesh export: every format written, read back and compared value by value —
// PLY through OpenMesh (IO::Options::Custom), VTP, OBJ and STL through small parsers here,
// and all four through third-party readers (VTK 9 in Debian's Python,
// tests/third_party_readers.py).
#include "meshing/mesh_export.h"

#include <algorithm>
#include <array>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <OpenMesh/Core/IO/MeshIO.hh>
#include <nlohmann/json.hpp>

#include "meshing/marching_cubes.h"
#include "meshing/surface_mesh.h"
#include "src/core/errors.h"
#include "src/core/random.h"
#include "tests/temp_dir.h"

namespace colonray {
namespace fs = std::filesystem;
namespace {

// A marching-cubes sphere far from the world origin, with attributes of every supported
// type holding values that need all their digits.
SurfaceMesh annotated_mesh() {
  VolumeGeometry g;
  g.dims = {18, 18, 14};
  g.spacing = {0.7, 0.7, 1.0};
  g.origin = {-180.3, -250.1, 1320.7};
  Volume v(g, 0.0f);
  const glm::dvec3 centre = g.world_from_voxel(glm::dvec3(8.6, 8.2, 6.4));
  for (int k = 0; k < g.dims.z; ++k)
    for (int j = 0; j < g.dims.y; ++j)
      for (int i = 0; i < g.dims.x; ++i) {
        const double d = glm::length(g.world_from_voxel(glm::dvec3(i, j, k)) - centre);
        v.at(i, j, k) = static_cast<float>(std::clamp(-650.0 + 175.0 * (d - 4.5), -1000.0, 300.0));
      }
  SurfaceMesh mesh = to_surface_mesh(marching_cubes(v, MarchingCubesOptions{}));
  const auto si = ensure_vertex_property<float>(mesh, vertex_property::kShapeIndex);
  const auto cv = ensure_vertex_property<float>(mesh, vertex_property::kCurvedness);
  const auto k1 = ensure_vertex_property<float>(mesh, vertex_property::kK1);
  const auto contrast = ensure_vertex_property<int>(mesh, vertex_property::kContrast);
  const auto d1 = ensure_vertex_property<OpenMesh::Vec3f>(mesh, vertex_property::kK1Direction);
  const auto wall = ensure_vertex_property<double>(mesh, vertex_property::kWallThickness);
  const auto ao = ensure_vertex_property<float>(mesh, vertex_property::kAmbientOcclusion);
  for (const auto vh : mesh.vertices()) {
    Rng rng(20240607, 7, static_cast<std::uint64_t>(vh.idx()));
    mesh.property(si, vh) = static_cast<float>(rng.uniform());
    mesh.property(cv, vh) = static_cast<float>(rng.uniform(0.0, 0.3));
    mesh.property(k1, vh) = static_cast<float>(rng.uniform(-0.5, 0.5));
    mesh.property(contrast, vh) = vh.idx() % 5 == 0 ? 1234567 + vh.idx() : vh.idx() % 3;
    mesh.property(d1, vh) =
        OpenMesh::Vec3f(static_cast<float>(rng.normal()), static_cast<float>(rng.normal()),
                        static_cast<float>(rng.normal()));
    mesh.property(wall, vh) = rng.uniform(0.5, 3.0);  // needs all 17 digits
    mesh.property(ao, vh) = 0.5f;
  }
  return mesh;
}

const std::vector<std::string> kExported = {
    vertex_property::kShapeIndex, vertex_property::kCurvedness,  vertex_property::kK1,
    vertex_property::kContrast,   vertex_property::kK1Direction, vertex_property::kWallThickness};

MeshExportOptions export_options(bool ascii) {
  MeshExportOptions o;
  o.ascii = ascii;
  o.attributes = kExported;
  o.quality_attribute = vertex_property::kShapeIndex;
  return o;
}

std::string read_file(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

std::string ply_header(const fs::path& path) {
  const std::string all = read_file(path);
  return all.substr(0, all.find("end_header\n"));
}

std::vector<std::array<int, 3>> faces_of(const SurfaceMesh& mesh) {
  std::vector<std::array<int, 3>> faces;
  for (const auto fh : mesh.faces()) {
    std::array<int, 3> f{};
    int k = 0;
    for (const auto vh : mesh.fv_range(fh)) f[static_cast<std::size_t>(k++)] = vh.idx();
    faces.push_back(f);
  }
  return faces;
}

using Faces = std::vector<std::array<int, 3>>;

template <typename T>
const std::vector<T>& values_of(const SurfaceMesh& mesh, const std::string& name) {
  const auto h = find_vertex_property<T>(mesh, name.c_str());
  if (!h) throw std::runtime_error("no property " + name + " of the expected type");
  return mesh.property(*h).data_vector();
}

// --- PLY through OpenMesh ----------------------------------------------------------

TEST(MeshAttributesExport, PlyRoundTripThroughOpenMesh) {
  const SurfaceMesh mesh = annotated_mesh();
  ASSERT_GT(mesh.n_vertices(), 300u);
  TempDir dir;
  for (const bool ascii : {false, true}) {
    const fs::path path = dir.path() / (ascii ? "annotated_ascii.ply" : "annotated.ply");
    write_mesh(mesh, path, export_options(ascii));
    const std::string header = ply_header(path);
    const std::string what = path.filename().string() + " header:\n" + header;
    EXPECT_NE(header.find(ascii ? "format ascii 1.0\n" : "format binary_little_endian 1.0\n"),
              std::string::npos)
        << what;
    EXPECT_NE(header.find("comment SPACE=LPS\n"), std::string::npos) << what;
    const std::string properties =
        "property float x\nproperty float y\nproperty float z\n"
        "property float nx\nproperty float ny\nproperty float nz\n"
        "property float shape_index\nproperty float curvedness\nproperty float k1\nproperty int "
        "contrast\n"
        "property float k1_direction_x\nproperty float k1_direction_y\nproperty float "
        "k1_direction_z\n"
        "property double wall_thickness\nproperty float quality\n"
        "element face ";
    EXPECT_NE(header.find(properties), std::string::npos) << what;
    EXPECT_EQ(header.find("ao"), std::string::npos)
        << "an attribute not asked for leaked: " << what;

    SurfaceMesh back;
    OpenMesh::IO::Options opt = OpenMesh::IO::Options::VertexNormal | OpenMesh::IO::Options::Custom;
    ASSERT_TRUE(OpenMesh::IO::read_mesh(back, path.string(), opt)) << what;
    ASSERT_EQ(back.n_vertices(), mesh.n_vertices()) << what;
    ASSERT_EQ(faces_of(back), faces_of(mesh)) << what;
    for (const auto vh : mesh.vertices()) {
      const auto bh = back.vertex_handle(static_cast<unsigned>(vh.idx()));
      for (int c = 0; c < 3; ++c) {
        ASSERT_EQ(back.point(bh)[c], static_cast<double>(static_cast<float>(mesh.point(vh)[c])))
            << what;
        ASSERT_EQ(back.normal(bh)[c], mesh.normal(vh)[c]) << what;
      }
    }
    for (const char* name :
         {vertex_property::kShapeIndex, vertex_property::kCurvedness, vertex_property::kK1}) {
      EXPECT_EQ(values_of<float>(back, name), values_of<float>(mesh, name))
          << name << " in " << path;
    }
    EXPECT_EQ(values_of<float>(back, "quality"),
              values_of<float>(mesh, vertex_property::kShapeIndex))
        << path;
    EXPECT_EQ(values_of<int>(back, vertex_property::kContrast),
              values_of<int>(mesh, vertex_property::kContrast))
        << path;
    EXPECT_EQ(values_of<double>(back, vertex_property::kWallThickness),
              values_of<double>(mesh, vertex_property::kWallThickness))
        << path;
    const auto& d1 = values_of<OpenMesh::Vec3f>(mesh, vertex_property::kK1Direction);
    const char* axes[] = {"k1_direction_x", "k1_direction_y", "k1_direction_z"};
    for (int c = 0; c < 3; ++c) {
      const auto& got = values_of<float>(back, axes[c]);
      ASSERT_EQ(got.size(), d1.size());
      for (std::size_t i = 0; i < d1.size(); ++i)
        ASSERT_EQ(got[i], d1[i][c]) << axes[c] << " vertex " << i;
    }
  }
}

// --- VTP: a small reader for what write_mesh writes -----------------------------------

struct ParsedArray {
  std::string type;
  int components = 1;
  std::vector<double> values;  // every type fits a double exactly (Int32, Float32, Float64)
  std::vector<std::int64_t> integers;
};

struct ParsedVtp {
  std::string header;                         // the XML before the appended data
  std::map<std::string, ParsedArray> arrays;  // Points, connectivity, offsets, point data
  std::string space;                          // FieldData SPACE
  std::string normals_attribute, scalars_attribute;
};

std::string xml_attribute(const std::string& tag, const std::string& name) {
  const std::string key = " " + name + "=\"";
  const std::size_t at = tag.find(key);
  if (at == std::string::npos) return {};
  const std::size_t begin = at + key.size();
  return tag.substr(begin, tag.find('"', begin) - begin);
}

void decode(ParsedArray& a, const char* bytes, std::size_t count) {
  for (std::size_t i = 0; i < count; ++i) {
    if (a.type == "Float32") {
      float v;
      std::memcpy(&v, bytes + 4 * i, 4);
      a.values.push_back(v);
    } else if (a.type == "Float64") {
      double v;
      std::memcpy(&v, bytes + 8 * i, 8);
      a.values.push_back(v);
    } else if (a.type == "Int32") {
      std::int32_t v;
      std::memcpy(&v, bytes + 4 * i, 4);
      a.values.push_back(v);
    } else if (a.type == "Int64") {
      std::int64_t v;
      std::memcpy(&v, bytes + 8 * i, 8);
      a.integers.push_back(v);
    }
  }
}

ParsedVtp parse_vtp(const fs::path& path) {
  const std::string file = read_file(path);
  ParsedVtp out;
  const std::size_t appended = file.find("<AppendedData encoding=\"raw\">");
  out.header = file.substr(0, appended);
  const std::size_t blob =
      appended == std::string::npos ? std::string::npos : file.find('_', appended) + 1;
  const std::size_t field = out.header.find("<Array type=\"String\" Name=\"SPACE\"");
  if (field != std::string::npos) {
    std::istringstream codes(out.header.substr(out.header.find('>', field) + 1));
    int c = 0;
    while (codes >> c && c != 0) out.space += static_cast<char>(c);
  }
  const std::size_t point_data = out.header.find("<PointData");
  const std::string pd_tag =
      out.header.substr(point_data, out.header.find('>', point_data) - point_data);
  out.normals_attribute = xml_attribute(pd_tag, "Normals");
  out.scalars_attribute = xml_attribute(pd_tag, "Scalars");
  for (std::size_t at = out.header.find("<DataArray"); at != std::string::npos;
       at = out.header.find("<DataArray", at + 1)) {
    const std::size_t close = out.header.find('>', at);
    const std::string tag = out.header.substr(at, close - at + 1);
    ParsedArray a;
    a.type = xml_attribute(tag, "type");
    const std::string nc = xml_attribute(tag, "NumberOfComponents");
    a.components = nc.empty() ? 1 : std::stoi(nc);
    if (xml_attribute(tag, "format") == "appended") {
      const std::size_t offset = blob + std::stoull(xml_attribute(tag, "offset"));
      std::uint64_t bytes = 0;
      std::memcpy(&bytes, file.data() + offset, 8);
      const std::size_t size = a.type == "Float64" || a.type == "Int64" ? 8 : 4;
      decode(a, file.data() + offset + 8, bytes / size);
    } else {
      std::istringstream text(
          out.header.substr(close + 1, out.header.find("</DataArray>", close) - close - 1));
      std::string word;
      while (text >> word) {
        if (a.type == "Int64") {
          a.integers.push_back(std::stoll(word));
        } else if (a.type == "Float32") {
          a.values.push_back(std::strtof(word.c_str(), nullptr));  // as a float32 reader does
        } else {
          a.values.push_back(std::strtod(word.c_str(), nullptr));
        }
      }
    }
    out.arrays[xml_attribute(tag, "Name")] = std::move(a);
  }
  return out;
}

void expect_vtp_matches(const SurfaceMesh& mesh, const ParsedVtp& vtp, const std::string& what) {
  EXPECT_EQ(vtp.space, "LPS") << what;
  EXPECT_EQ(vtp.normals_attribute, "Normals") << what;
  EXPECT_EQ(vtp.scalars_attribute, vertex_property::kShapeIndex) << what;
  const std::size_t n = mesh.n_vertices();
  const ParsedArray& points = vtp.arrays.at("Points");
  ASSERT_EQ(points.type, "Float64") << what;
  ASSERT_EQ(points.values.size(), 3 * n) << what;
  const ParsedArray& normals = vtp.arrays.at("Normals");
  ASSERT_EQ(normals.components, 3) << what;
  for (const auto vh : mesh.vertices()) {
    const std::size_t i = static_cast<std::size_t>(vh.idx());
    for (int c = 0; c < 3; ++c) {
      ASSERT_EQ(points.values[3 * i + static_cast<std::size_t>(c)], mesh.point(vh)[c])
          << what << " vertex " << i;
      ASSERT_EQ(normals.values[3 * i + static_cast<std::size_t>(c)], mesh.normal(vh)[c])
          << what << " vertex " << i;
    }
  }
  std::vector<std::int64_t> connectivity, offsets;
  for (const auto& f : faces_of(mesh)) {
    connectivity.insert(connectivity.end(), f.begin(), f.end());
    offsets.push_back(static_cast<std::int64_t>(connectivity.size()));
  }
  EXPECT_EQ(vtp.arrays.at("connectivity").integers, connectivity) << what;
  EXPECT_EQ(vtp.arrays.at("offsets").integers, offsets) << what;
  for (const char* name :
       {vertex_property::kShapeIndex, vertex_property::kCurvedness, vertex_property::kK1}) {
    const ParsedArray& a = vtp.arrays.at(name);
    EXPECT_EQ(a.type, "Float32") << name;
    const auto& expected = values_of<float>(mesh, name);
    ASSERT_EQ(a.values, std::vector<double>(expected.begin(), expected.end()))
        << name << " " << what;
  }
  const auto& contrast = values_of<int>(mesh, vertex_property::kContrast);
  EXPECT_EQ(vtp.arrays.at(vertex_property::kContrast).type, "Int32");
  EXPECT_EQ(vtp.arrays.at(vertex_property::kContrast).values,
            std::vector<double>(contrast.begin(), contrast.end()))
      << what;
  EXPECT_EQ(vtp.arrays.at(vertex_property::kWallThickness).type, "Float64");
  EXPECT_EQ(vtp.arrays.at(vertex_property::kWallThickness).values,
            values_of<double>(mesh, vertex_property::kWallThickness))
      << what;
  const ParsedArray& d1 = vtp.arrays.at(vertex_property::kK1Direction);
  EXPECT_EQ(d1.components, 3);
  const auto& dirs = values_of<OpenMesh::Vec3f>(mesh, vertex_property::kK1Direction);
  ASSERT_EQ(d1.values.size(), 3 * dirs.size());
  for (std::size_t i = 0; i < dirs.size(); ++i)
    for (int c = 0; c < 3; ++c)
      ASSERT_EQ(d1.values[3 * i + static_cast<std::size_t>(c)], dirs[i][c]) << what;
  EXPECT_EQ(vtp.arrays.count(vertex_property::kAmbientOcclusion), 0u)
      << "an attribute not asked for leaked";
}

TEST(MeshAttributesExport, VtpBinaryAndAscii) {
  const SurfaceMesh mesh = annotated_mesh();
  TempDir dir;
  for (const bool ascii : {false, true}) {
    const fs::path path = dir.path() / (ascii ? "annotated_ascii.vtp" : "annotated.VTP");
    write_mesh(mesh, path, export_options(ascii));
    const ParsedVtp vtp = parse_vtp(path);
    expect_vtp_matches(mesh, vtp, path.filename().string() + ":\n" + vtp.header.substr(0, 1500));
  }
}

TEST(MeshAttributesExport, VtpActiveScalarsAreExportedEvenIfNotListed) {
  const SurfaceMesh mesh = annotated_mesh();
  TempDir dir;
  MeshExportOptions o;
  o.attributes = {vertex_property::kCurvedness};
  o.quality_attribute = vertex_property::kK1;
  write_mesh(mesh, dir.path() / "scalars.vtp", o);
  const ParsedVtp vtp = parse_vtp(dir.path() / "scalars.vtp");
  EXPECT_EQ(vtp.scalars_attribute, vertex_property::kK1);
  ASSERT_EQ(vtp.arrays.count(vertex_property::kK1), 1u) << vtp.header;
  const auto& k1 = values_of<float>(mesh, vertex_property::kK1);
  EXPECT_EQ(vtp.arrays.at(vertex_property::kK1).values, std::vector<double>(k1.begin(), k1.end()));
  EXPECT_EQ(vtp.arrays.count(vertex_property::kShapeIndex), 0u);
}

// --- OBJ and STL ----------------------------------------------------------------------

TEST(MeshAttributesExport, ObjAndStlGeometry) {
  const SurfaceMesh mesh = annotated_mesh();
  const auto faces = faces_of(mesh);
  TempDir dir;

  write_mesh(mesh, dir.path() / "mesh.obj");
  std::istringstream obj(read_file(dir.path() / "mesh.obj"));
  std::string line, first;
  std::getline(obj, first);
  EXPECT_EQ(first.rfind("# ", 0), 0u) << first;
  EXPECT_NE(first.find("SPACE=LPS"), std::string::npos) << first;
  std::vector<glm::dvec3> v, vn;
  std::vector<std::array<int, 3>> f;
  while (std::getline(obj, line)) {
    std::istringstream words(line);
    std::string kind;
    words >> kind;
    if (kind == "v" || kind == "vn") {
      std::string x, y, z;
      words >> x >> y >> z;
      (kind == "v" ? v : vn)
          .emplace_back(std::strtod(x.c_str(), nullptr), std::strtod(y.c_str(), nullptr),
                        std::strtod(z.c_str(), nullptr));
    } else if (kind == "f") {
      std::array<int, 3> face{};
      for (int& index : face) {
        std::string corner;
        words >> corner;
        const std::size_t slash = corner.find("//");
        index = std::stoi(corner.substr(0, slash)) - 1;
        EXPECT_EQ(corner.substr(slash + 2), corner.substr(0, slash)) << corner;
      }
      f.push_back(face);
    }
  }
  ASSERT_EQ(v.size(), mesh.n_vertices());
  ASSERT_EQ(vn.size(), mesh.n_vertices());
  EXPECT_EQ(f, faces);
  for (const auto vh : mesh.vertices()) {
    const std::size_t i = static_cast<std::size_t>(vh.idx());
    for (int c = 0; c < 3; ++c) {
      ASSERT_EQ(v[i][c], mesh.point(vh)[c]) << "OBJ keeps the double exactly, vertex " << i;
      ASSERT_EQ(static_cast<float>(vn[i][c]), mesh.normal(vh)[c]) << "vertex " << i;
    }
  }

  for (const bool ascii : {false, true}) {
    const fs::path path = dir.path() / (ascii ? "mesh_ascii.stl" : "mesh.stl");
    MeshExportOptions o;
    o.ascii = ascii;
    write_mesh(mesh, path, o);
    const std::string stl = read_file(path);
    std::vector<std::array<float, 12>> triangles;  // normal, then the three corners
    if (ascii) {
      EXPECT_EQ(stl.rfind("solid colonray SPACE=LPS\n", 0), 0u);
      std::istringstream text(stl);
      std::string word;
      std::array<float, 12> t{};
      int k = 0;
      while (text >> word) {
        if (word == "normal" || word == "vertex") {
          for (int c = 0; c < 3; ++c) {
            text >> word;
            t[static_cast<std::size_t>(k++)] = std::strtof(word.c_str(), nullptr);
          }
        } else if (word == "endfacet") {
          triangles.push_back(t);
          k = 0;
        }
      }
    } else {
      ASSERT_GE(stl.size(), 84u);
      EXPECT_NE(stl.substr(0, 80).find("SPACE=LPS"), std::string::npos);
      EXPECT_NE(stl.substr(0, 5), "solid");
      std::uint32_t count = 0;
      std::memcpy(&count, stl.data() + 80, 4);
      ASSERT_EQ(count, mesh.n_faces());
      ASSERT_EQ(stl.size(), 84u + 50u * count);
      for (std::uint32_t i = 0; i < count; ++i) {
        std::array<float, 12> t{};
        std::memcpy(t.data(), stl.data() + 84 + 50 * i, 48);
        triangles.push_back(t);
      }
    }
    ASSERT_EQ(triangles.size(), faces.size()) << path;
    for (std::size_t i = 0; i < faces.size(); ++i) {
      glm::dvec3 p[3];
      for (int c = 0; c < 3; ++c) {
        const auto& q = mesh.point(
            mesh.vertex_handle(static_cast<unsigned>(faces[i][static_cast<std::size_t>(c)])));
        p[c] = glm::dvec3(q[0], q[1], q[2]);
        for (int a = 0; a < 3; ++a) {
          ASSERT_EQ(triangles[i][static_cast<std::size_t>(3 + 3 * c + a)], static_cast<float>(q[a]))
              << path << " face " << i;
        }
      }
      const glm::dvec3 n = glm::normalize(glm::cross(p[1] - p[0], p[2] - p[0]));
      const glm::dvec3 got(triangles[i][0], triangles[i][1], triangles[i][2]);
      ASSERT_NEAR(glm::length(got), 1.0, 1e-6) << path << " face " << i;
      ASSERT_GT(glm::dot(got, n), 0.99999) << path << " face " << i;
      // Into the lumen: the sphere is tissue, so outward from its centre.
      const auto& nv = mesh.normal(mesh.vertex_handle(static_cast<unsigned>(faces[i][0])));
      ASSERT_GT(got.x * nv[0] + got.y * nv[1] + got.z * nv[2], 0.0) << path << " face " << i;
    }
  }
}

// --- errors -----------------------------------------------------------------------------

std::size_t file_count(const fs::path& folder) {
  std::size_t n = 0;
  for ([[maybe_unused]] const auto& entry : fs::directory_iterator(folder)) ++n;
  return n;
}

void expect_invalid(const SurfaceMesh& mesh, const fs::path& path, const MeshExportOptions& o,
                    const std::vector<std::string>& needles) {
  try {
    write_mesh(mesh, path, o);
    ADD_FAILURE() << path << " was written";
  } catch (const InvalidInput& e) {
    for (const std::string& needle : needles) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos)
          << "\"" << needle << "\" not in: " << e.what();
    }
  }
}

TEST(MeshAttributesExport, BadRequestsThrowAndWriteNothing) {
  SurfaceMesh mesh = annotated_mesh();
  TempDir dir;
  const fs::path ply = dir.path() / "m.ply";
  auto with = [](std::vector<std::string> names, std::string quality = {}) {
    MeshExportOptions o;
    o.attributes = std::move(names);
    o.quality_attribute = std::move(quality);
    return o;
  };
  // Unknown and absent names are named, with what the mesh has.
  expect_invalid(mesh, ply, with({"shape_index", "shap_index"}),
                 {"unknown attribute \"shap_index\"",
                  "the mesh has: shape_index, curvedness, k1, contrast, "
                  "k1_direction, wall_thickness, ao"});
  expect_invalid(mesh, ply, with({vertex_property::kDisplacement}),
                 {"\"displacement\" was not computed", "the mesh has: shape_index"});
  expect_invalid(mesh, dir.path() / "m.vtp", with({}, "curvedness_mesh"),
                 {"quality attribute \"curvedness_mesh\""});
  expect_invalid(mesh, ply, with({"k1", "k1"}), {"\"k1\" is listed twice"});
  expect_invalid(mesh, ply, with({}, vertex_property::kK1Direction), {"3-vector", "scalar"});
  expect_invalid(mesh, ply, with({"shape index"}), {"\"shape index\" must be letters"});
  // Geometry-only formats refuse attributes rather than drop them.
  expect_invalid(mesh, dir.path() / "m.obj", with({"shape_index"}),
                 {".obj files carry geometry only", ".ply or .vtp"});
  expect_invalid(mesh, dir.path() / "m.stl", with({}, "shape_index"),
                 {".stl files carry geometry only"});
  expect_invalid(mesh, dir.path() / "m.off", {}, {"\".off\"", ".ply, .vtp, .obj or .stl"});

  // Names the formats use themselves, and types that cannot be exported.
  auto quality = ensure_vertex_property<float>(mesh, "quality");
  auto nx = ensure_vertex_property<float>(mesh, "nx");
  auto flag = ensure_vertex_property<unsigned char>(mesh, "flag");
  auto normals = ensure_vertex_property<float>(mesh, "Normals");
  expect_invalid(mesh, ply, with({"quality"}), {"\"quality\"", "use themselves"});
  expect_invalid(mesh, ply, with({"nx"}), {"\"nx\""});
  expect_invalid(mesh, dir.path() / "m.vtp", with({"Normals"}), {"\"Normals\""});
  expect_invalid(mesh, ply, with({"flag"}), {"\"flag\" has an unsupported type"});
  auto vec = ensure_vertex_property<OpenMesh::Vec3f>(mesh, "dir");
  auto dir_x = ensure_vertex_property<float>(mesh, "dir_x");
  expect_invalid(mesh, ply, with({"dir", "dir_x"}), {"clashes", "dir_x"});
  EXPECT_NO_THROW(
      write_mesh(mesh, dir.path() / "fine.vtp", with({"dir", "dir_x"})));         // no clash in VTP
  EXPECT_NO_THROW(write_mesh(mesh, dir.path() / "fine.ply", with({"Normals"})));  // no clash in PLY
  EXPECT_EQ(file_count(dir.path()), 2u) << "only the two valid files";
  mesh.remove_property(quality);
  mesh.remove_property(nx);
  mesh.remove_property(flag);
  mesh.remove_property(normals);
  mesh.remove_property(vec);
  mesh.remove_property(dir_x);

  // Deleted elements.
  mesh.request_vertex_status();
  mesh.request_edge_status();
  mesh.request_face_status();
  mesh.delete_face(*mesh.faces().begin(), false);
  expect_invalid(mesh, ply, {}, {"deleted faces", "garbage_collection"});
  EXPECT_EQ(file_count(dir.path()), 2u);
}

TEST(MeshAttributesExport, ExportableProperties) {
  SurfaceMesh mesh = annotated_mesh();
  ensure_vertex_property<bool>(mesh, "not_exportable");
  EXPECT_EQ(exportable_vertex_properties(mesh),
            (std::vector<std::string>{"shape_index", "curvedness", "k1", "contrast", "k1_direction",
                                      "wall_thickness", "ao"}));
  EXPECT_TRUE(exportable_vertex_properties(SurfaceMesh()).empty());
}

// --- third-party readers ----------------------------------------------------------------

// Runs tests/third_party_readers.py with Debian's Python and VTK and returns its JSON.
nlohmann::json third_party_read(const std::vector<fs::path>& files, const fs::path& out_dir) {
  std::string command =
      std::string("/usr/bin/python3 ") + COLONRAY_SOURCE_DIR + "/tests/third_party_readers.py";
  for (const fs::path& f : files) command += " '" + f.string() + "'";
  const fs::path json_path = out_dir / "read.json";
  const fs::path err_path = out_dir / "read.err";
  command += " > '" + json_path.string() + "' 2> '" + err_path.string() + "'";
  const int status = std::system(command.c_str());
  if (status != 0) {
    ADD_FAILURE() << "the third-party reader script failed (status " << status
                  << "; python3-vtk9 is a declared dependency, see scripts/lib/common.sh): "
                  << command << "\n"
                  << read_file(err_path);
    return {};
  }
  return nlohmann::json::parse(read_file(json_path));
}

TEST(MeshAttributesExport, ThirdPartyReadersSeeTheAttributes) {
  const SurfaceMesh mesh = annotated_mesh();
  const std::size_t n = mesh.n_vertices();
  const auto faces = faces_of(mesh);
  TempDir dir;
  const fs::path vtp = dir.path() / "a.vtp", vtp_ascii = dir.path() / "a_ascii.vtp";
  const fs::path ply = dir.path() / "a.ply", ply_ascii = dir.path() / "a_ascii.ply";
  const fs::path stl = dir.path() / "a.stl", obj = dir.path() / "a.obj";
  write_mesh(mesh, vtp, export_options(false));
  write_mesh(mesh, vtp_ascii, export_options(true));
  write_mesh(mesh, ply, export_options(false));
  write_mesh(mesh, ply_ascii, export_options(true));
  write_mesh(mesh, stl);
  write_mesh(mesh, obj);
  const nlohmann::json got =
      third_party_read({vtp, vtp_ascii, ply, ply_ascii, stl, obj}, dir.path());
  ASSERT_FALSE(got.is_null());

  const auto& si = values_of<float>(mesh, vertex_property::kShapeIndex);
  const auto& contrast = values_of<int>(mesh, vertex_property::kContrast);
  const auto& wall = values_of<double>(mesh, vertex_property::kWallThickness);
  const auto& d1 = values_of<OpenMesh::Vec3f>(mesh, vertex_property::kK1Direction);

  for (const fs::path& path : {vtp, vtp_ascii}) {
    const auto& r = got.at(path.string());
    const std::string what = "vtkXMLPolyDataReader on " + path.filename().string();
    EXPECT_EQ(r.at("field_strings").at("SPACE"), nlohmann::json::array({"LPS"})) << what;
    EXPECT_EQ(r.at("normals"), "Normals") << what;
    EXPECT_EQ(r.at("scalars"), "shape_index") << what;
    EXPECT_EQ(r.at("points").at("type"), "double") << what;
    const auto& pts = r.at("points").at("values");
    ASSERT_EQ(pts.size(), 3 * n) << what;
    for (std::size_t i = 0; i < n; ++i)
      for (int c = 0; c < 3; ++c)
        ASSERT_EQ(pts[3 * i + static_cast<std::size_t>(c)].get<double>(),
                  mesh.point(mesh.vertex_handle(static_cast<unsigned>(i)))[c])
            << what << " vertex " << i;
    ASSERT_EQ(r.at("polygons").get<Faces>(), faces) << what;
    const auto& pd = r.at("point_data");
    EXPECT_EQ(pd.at("shape_index").at("type"), "float") << what;
    EXPECT_EQ(pd.at("shape_index").at("values").get<std::vector<double>>(),
              std::vector<double>(si.begin(), si.end()))
        << what;
    EXPECT_EQ(pd.at("contrast").at("type"), "int") << what;
    EXPECT_EQ(pd.at("contrast").at("values").get<std::vector<double>>(),
              std::vector<double>(contrast.begin(), contrast.end()))
        << what;
    EXPECT_EQ(pd.at("wall_thickness").at("type"), "double") << what;
    EXPECT_EQ(pd.at("wall_thickness").at("values").get<std::vector<double>>(), wall) << what;
    EXPECT_EQ(pd.at("k1_direction").at("components"), 3) << what;
    const auto dir_values = pd.at("k1_direction").at("values").get<std::vector<double>>();
    ASSERT_EQ(dir_values.size(), 3 * n) << what;
    for (std::size_t i = 0; i < n; ++i)
      for (int c = 0; c < 3; ++c)
        ASSERT_EQ(dir_values[3 * i + static_cast<std::size_t>(c)], d1[i][c]) << what;
    EXPECT_EQ(pd.at("Normals").at("components"), 3) << what;
    EXPECT_FALSE(pd.contains("ao")) << what;
  }

  for (const fs::path& path : {ply, ply_ascii}) {
    const auto& r = got.at(path.string());
    const std::string what = "PLY " + path.filename().string();
    // vtkPLYReader (what Slicer uses): geometry, normals and the SPACE comment.
    EXPECT_NE(std::find(r.at("vtk_comments").begin(), r.at("vtk_comments").end(), "SPACE=LPS"),
              r.at("vtk_comments").end())
        << what << ": " << r.at("vtk_comments").dump();
    ASSERT_EQ(r.at("vtk_points").at("values").size(), 3 * n) << what;
    ASSERT_EQ(r.at("vtk_polygons").get<Faces>(), faces) << what;
    ASSERT_FALSE(r.at("vtk_normals").is_null()) << what;
    const auto normals = r.at("vtk_normals").at("values").get<std::vector<double>>();
    for (std::size_t i = 0; i < n; ++i)
      for (int c = 0; c < 3; ++c)
        ASSERT_EQ(normals[3 * i + static_cast<std::size_t>(c)],
                  mesh.normal(mesh.vertex_handle(static_cast<unsigned>(i)))[c])
            << what;
    // The vertex element parsed independently in Python: custom properties by name.
    std::map<std::string, std::pair<std::string, std::vector<double>>> props;
    std::vector<std::string> order;
    for (const auto& p : r.at("vertex_element").at("properties")) {
      order.push_back(p.at("name"));
      props[p.at("name")] = {p.at("type"), p.at("values").get<std::vector<double>>()};
    }
    EXPECT_EQ(order, (std::vector<std::string>{"x", "y", "z", "nx", "ny", "nz", "shape_index",
                                               "curvedness", "k1", "contrast", "k1_direction_x",
                                               "k1_direction_y", "k1_direction_z", "wall_thickness",
                                               "quality"}))
        << what;
    EXPECT_EQ(props.at("shape_index").second, std::vector<double>(si.begin(), si.end())) << what;
    EXPECT_EQ(props.at("quality").second, std::vector<double>(si.begin(), si.end())) << what;
    EXPECT_EQ(props.at("contrast").first, "int") << what;
    EXPECT_EQ(props.at("contrast").second, std::vector<double>(contrast.begin(), contrast.end()))
        << what;
    EXPECT_EQ(props.at("wall_thickness").first, "double") << what;
    EXPECT_EQ(props.at("wall_thickness").second, wall) << what;
    for (int c = 0; c < 3; ++c) {
      const auto& values = props.at(std::string("k1_direction_") + "xyz"[c]).second;
      ASSERT_EQ(values.size(), n);
      for (std::size_t i = 0; i < n; ++i) ASSERT_EQ(values[i], d1[i][c]) << what << " vertex " << i;
    }
  }

  {
    const auto& r = got.at(stl.string());
    EXPECT_NE(r.at("header").get<std::string>().find("SPACE=LPS"), std::string::npos)
        << r.at("header");
    const auto tris = r.at("triangles").get<std::vector<std::vector<double>>>();
    ASSERT_EQ(tris.size(), faces.size());
    for (std::size_t i = 0; i < faces.size(); ++i) {
      ASSERT_EQ(tris[i].size(), 9u);
      for (int c = 0; c < 3; ++c) {
        const auto& q = mesh.point(
            mesh.vertex_handle(static_cast<unsigned>(faces[i][static_cast<std::size_t>(c)])));
        for (int a = 0; a < 3; ++a)
          ASSERT_EQ(tris[i][static_cast<std::size_t>(3 * c + a)], static_cast<float>(q[a]))
              << "vtkSTLReader face " << i;
      }
    }
  }
  {
    const auto& r = got.at(obj.string());
    EXPECT_NE(r.at("comment").get<std::string>().find("SPACE=LPS"), std::string::npos)
        << r.at("comment");
    const auto pts = r.at("points").at("values").get<std::vector<double>>();
    ASSERT_EQ(pts.size(), 3 * n);
    for (std::size_t i = 0; i < n; ++i)
      for (int c = 0; c < 3; ++c)
        ASSERT_NEAR(pts[3 * i + static_cast<std::size_t>(c)],
                    mesh.point(mesh.vertex_handle(static_cast<unsigned>(i)))[c], 1e-4)
            << "vtkOBJReader vertex " << i;
    ASSERT_EQ(r.at("polygons").get<Faces>(), faces);
    ASSERT_FALSE(r.at("normals").is_null());
  }
}

}  // namespace
}  // namespace colonray
