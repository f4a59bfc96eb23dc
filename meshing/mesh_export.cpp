// OpenMesh asks for MeshIO.hh before any mesh kernel header, so that its readers and
// writers are registered for the mesh types that follow.
#include <OpenMesh/Core/IO/MeshIO.hh>

#include "meshing/mesh_export.h"

#include <algorithm>
#include <bit>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <optional>
#include <set>
#include <string>

#include <glm/glm.hpp>

#include "meshing/ply_check.h"
#include "meshing/vtp_writer.h"
#include "src/core/atomic_file.h"
#include "src/core/check.h"
#include "src/core/errors.h"
#include "src/core/memory_limit.h"

namespace colonray {
namespace {

static_assert(std::endian::native == std::endian::little,
              "the binary writers store native little-endian values");
static_assert(sizeof(OpenMesh::Vec3f) == 3 * sizeof(float) &&
                  sizeof(OpenMesh::Vec3d) == 3 * sizeof(double),
              "OpenMesh vectors are read as packed arrays");

enum class Format { kPly, kVtp, kObj, kStl };

std::string lower_extension(const std::filesystem::path& path) {
  std::string ext = path.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return ext;
}

Format format_of(const std::filesystem::path& path) {
  const std::string ext = lower_extension(path);
  if (ext == ".ply") return Format::kPly;
  if (ext == ".vtp") return Format::kVtp;
  if (ext == ".obj") return Format::kObj;
  if (ext == ".stl") return Format::kStl;
  throw InvalidInput(concat(path.string(), ": cannot write a mesh with extension \"", ext,
                            "\"; expected .ply, .vtp, .obj or .stl"));
}

// The colonray names users may ask for (meshing/surface_mesh.h), for error messages.
constexpr const char* kKnownAttributes[] = {vertex_property::kShapeIndex,
                                            vertex_property::kCurvedness,
                                            vertex_property::kK1,
                                            vertex_property::kK2,
                                            vertex_property::kK1Direction,
                                            vertex_property::kK2Direction,
                                            vertex_property::kContrast,
                                            vertex_property::kContrastPeak,
                                            vertex_property::kAmbientOcclusion,
                                            vertex_property::kDisplacement,
                                            vertex_property::kWallThickness};

enum class Scalar { kFloat32, kFloat64, kInt32 };

// One exported vertex property: `components` values of `scalar` per vertex, contiguous.
struct Attribute {
  std::string name;
  Scalar scalar = Scalar::kFloat32;
  int components = 1;
  const void* data = nullptr;
};

std::size_t scalar_size(Scalar s) {
  return s == Scalar::kFloat64 ? 8 : 4;
}

// The property called `name` if it has a supported type.
std::optional<Attribute> find_attribute(const SurfaceMesh& mesh, const std::string& name) {
  Attribute a;
  a.name = name;
  if (auto h = find_vertex_property<float>(mesh, name.c_str())) {
    a.data = mesh.property(*h).data_vector().data();
  } else if (auto hd = find_vertex_property<double>(mesh, name.c_str())) {
    a.scalar = Scalar::kFloat64;
    a.data = mesh.property(*hd).data_vector().data();
  } else if (auto hi = find_vertex_property<int>(mesh, name.c_str())) {
    a.scalar = Scalar::kInt32;
    a.data = mesh.property(*hi).data_vector().data();
  } else if (auto hv = find_vertex_property<OpenMesh::Vec3f>(mesh, name.c_str())) {
    a.components = 3;
    a.data = mesh.property(*hv).data_vector().data();
  } else if (auto hw = find_vertex_property<OpenMesh::Vec3d>(mesh, name.c_str())) {
    a.scalar = Scalar::kFloat64;
    a.components = 3;
    a.data = mesh.property(*hw).data_vector().data();
  } else {
    return std::nullopt;
  }
  return a;
}

bool internal_property(const std::string& name) {
  // OpenMesh's own: "v:points", "v:normals", "<...>"-style handles.
  return name.empty() || name.rfind("v:", 0) == 0 || name.front() == '<';
}

std::string join(const std::vector<std::string>& names) {
  if (names.empty()) return "none";
  std::string out;
  for (const std::string& n : names) out += (out.empty() ? "" : ", ") + n;
  return out;
}

bool safe_name(const std::string& name) {
  return !name.empty() && std::all_of(name.begin(), name.end(), [](char c) {
    return std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '.' || c == '-';
  });
}

Attribute resolve(const SurfaceMesh& mesh, const std::string& name, const char* what) {
  if (auto a = find_attribute(mesh, name)) return *a;
  const std::vector<std::string> has = exportable_vertex_properties(mesh);
  OpenMesh::BaseProperty* any = nullptr;
  for (auto it = mesh.vprops_begin(); it != mesh.vprops_end(); ++it) {
    if (*it && (*it)->name() == name) any = *it;
  }
  if (any) {
    throw InvalidInput(concat("mesh export: ", what, " \"", name,
                              "\" has an unsupported type; expected float, double, int or a "
                              "3-vector (the mesh's exportable properties: ",
                              join(has), ")"));
  }
  const bool known = std::any_of(std::begin(kKnownAttributes), std::end(kKnownAttributes),
                                 [&](const char* k) { return name == k; });
  if (known) {
    throw InvalidInput(concat("mesh export: ", what, " \"", name,
                              "\" was not computed for this mesh; the mesh has: ", join(has)));
  }
  std::vector<std::string> all(std::begin(kKnownAttributes), std::end(kKnownAttributes));
  throw InvalidInput(concat("mesh export: unknown ", what, " \"", name, "\"; the mesh has: ",
                            join(has), " (colonray's attributes: ", join(all), ")"));
}

// Everything write_mesh checks before it opens a file.
struct ExportPlan {
  Format format = Format::kPly;
  std::vector<Attribute> attributes;
  std::optional<Attribute> quality;
};

ExportPlan plan_export(const SurfaceMesh& mesh, const std::filesystem::path& path,
                       const MeshExportOptions& options) {
  ExportPlan plan;
  plan.format = format_of(path);
  CHECK(mesh.has_vertex_normals(), "SurfaceMesh always carries vertex normals");
  const bool geometry_only = plan.format == Format::kObj || plan.format == Format::kStl;
  if (geometry_only && (!options.attributes.empty() || !options.quality_attribute.empty())) {
    throw InvalidInput(
        concat(path.string(), ": ", lower_extension(path),
               " files carry geometry only; write .ply or .vtp to export attributes (",
               join(options.attributes), options.quality_attribute.empty() ? "" : ", quality ",
               options.quality_attribute, ")"));
  }
  auto count_deleted = [](const auto& range, auto&& deleted) {
    return std::count_if(range.begin(), range.end(), deleted);
  };
  if (mesh.has_vertex_status() &&
      count_deleted(mesh.all_vertices(), [&](auto vh) { return mesh.status(vh).deleted(); }) > 0) {
    throw InvalidInput(concat(
        path.string(), ": the mesh holds deleted vertices; call garbage_collection() first"));
  }
  if (mesh.has_face_status() &&
      count_deleted(mesh.all_faces(), [&](auto fh) { return mesh.status(fh).deleted(); }) > 0) {
    throw InvalidInput(
        concat(path.string(), ": the mesh holds deleted faces; call garbage_collection() first"));
  }
  if (plan.format == Format::kStl) {
    for (const auto fh : mesh.faces()) {
      if (mesh.valence(fh) != 3) {
        throw InvalidInput(concat(path.string(), ": face ", fh.idx(), " has ", mesh.valence(fh),
                                  " corners; STL holds triangles only"));
      }
    }
  }

  // Names the file format uses itself.
  const std::set<std::string> reserved =
      plan.format == Format::kPly
          ? std::set<std::string>{"x", "y", "z", "nx", "ny", "nz", "quality", "vertex_indices"}
          : std::set<std::string>{"Normals", "Points"};
  std::set<std::string> seen;  // file-level names (PLY splits vectors into _x, _y, _z)
  auto claim = [&](const std::string& file_name, const std::string& attribute) {
    if (reserved.count(file_name)) {
      throw InvalidInput(concat("mesh export: attribute \"", attribute, "\" would be written as \"",
                                file_name, "\", a name ", lower_extension(path),
                                " files use themselves"));
    }
    if (!seen.insert(file_name).second) {
      throw InvalidInput(concat("mesh export: attribute \"", attribute,
                                "\" is listed twice or clashes with another (\"", file_name,
                                "\")"));
    }
  };
  for (const std::string& name : options.attributes) {
    if (!safe_name(name)) {
      throw InvalidInput(concat("mesh export: attribute name \"", name,
                                "\" must be letters, digits, '_', '.' or '-'"));
    }
    Attribute a = resolve(mesh, name, "attribute");
    if (plan.format == Format::kPly && a.components == 3) {
      for (const char* axis : {"_x", "_y", "_z"}) claim(name + axis, name);
    } else {
      claim(name, name);
    }
    plan.attributes.push_back(std::move(a));
  }
  if (!options.quality_attribute.empty()) {
    Attribute q = resolve(mesh, options.quality_attribute, "quality attribute");
    if (q.components != 1) {
      throw InvalidInput(
          concat("mesh export: quality attribute \"", q.name,
                 "\" is a 3-vector; expected a scalar (float, double or int) property"));
    }
    if (plan.format == Format::kVtp &&
        std::none_of(plan.attributes.begin(), plan.attributes.end(),
                     [&](const Attribute& a) { return a.name == q.name; })) {
      plan.attributes.push_back(q);  // the active scalars must be in the file
    }
    plan.quality = q;
  }
  return plan;
}

// --- values -----------------------------------------------------------------------

double value_as_double(const Attribute& a, std::size_t i) {
  switch (a.scalar) {
    case Scalar::kFloat32:
      return static_cast<const float*>(a.data)[i];
    case Scalar::kFloat64:
      return static_cast<const double*>(a.data)[i];
    case Scalar::kInt32:
      return static_cast<const int*>(a.data)[i];
  }
  return 0.0;
}

template <typename T>
void append_number(std::string& out, T value) {
  char buffer[40];
  const auto r = std::to_chars(buffer, buffer + sizeof buffer, value);
  CHECK(r.ec == std::errc(), "number formatting failed");
  out.append(buffer, r.ptr);
}

void append_element(std::string& out, const Attribute& a, std::size_t element) {
  switch (a.scalar) {
    case Scalar::kFloat32:
      append_number(out, static_cast<const float*>(a.data)[element]);
      break;
    case Scalar::kFloat64:
      append_number(out, static_cast<const double*>(a.data)[element]);
      break;
    case Scalar::kInt32:
      append_number(out, static_cast<const int*>(a.data)[element]);
      break;
  }
}

template <typename T>
void append_binary(std::string& out, T value) {
  char bytes[sizeof(T)];
  std::memcpy(bytes, &value, sizeof(T));
  out.append(bytes, sizeof(T));
}

// Buffered output: appends to `chunk` and flushes it to the stream when it grows.
class ChunkWriter {
 public:
  explicit ChunkWriter(std::ostream& out) : out_(out) { chunk_.reserve(kFlushBytes + 4096); }
  ~ChunkWriter() { flush(); }
  ChunkWriter(const ChunkWriter&) = delete;
  ChunkWriter& operator=(const ChunkWriter&) = delete;
  std::string& chunk() { return chunk_; }
  void maybe_flush() {
    if (chunk_.size() >= kFlushBytes) flush();
  }
  void flush() {
    out_.write(chunk_.data(), static_cast<std::streamsize>(chunk_.size()));
    chunk_.clear();
  }

 private:
  static constexpr std::size_t kFlushBytes = 1 << 20;
  std::ostream& out_;
  std::string chunk_;
};

constexpr const char* kDescription = "colonray mesh: world LPS millimetres, normals into the lumen";

// --- PLY --------------------------------------------------------------------------

const char* ply_type(Scalar s) {
  switch (s) {
    case Scalar::kFloat32:
      return "float";
    case Scalar::kFloat64:
      return "double";
    case Scalar::kInt32:
      return "int";
  }
  return "";
}

void write_ply(std::ostream& out, const SurfaceMesh& mesh, const ExportPlan& plan, bool ascii) {
  out << "ply\n"
      << (ascii ? "format ascii 1.0\n" : "format binary_little_endian 1.0\n")
      << "comment SPACE=LPS\n"
      << "comment " << kDescription << "\n"
      << "element vertex " << mesh.n_vertices() << "\n"
      << "property float x\nproperty float y\nproperty float z\n"
      << "property float nx\nproperty float ny\nproperty float nz\n";
  for (const Attribute& a : plan.attributes) {
    if (a.components == 1) {
      out << "property " << ply_type(a.scalar) << " " << a.name << "\n";
    } else {
      for (const char* axis : {"_x", "_y", "_z"})
        out << "property " << ply_type(a.scalar) << " " << a.name << axis << "\n";
    }
  }
  if (plan.quality) out << "property float quality\n";
  out << "element face " << mesh.n_faces() << "\n"
      << "property list uchar int vertex_indices\n"
      << "end_header\n";

  ChunkWriter writer(out);
  std::string& chunk = writer.chunk();
  for (const auto vh : mesh.vertices()) {
    const auto& p = mesh.point(vh);
    const auto& n = mesh.normal(vh);
    const std::size_t i = static_cast<std::size_t>(vh.idx());
    if (ascii) {
      for (int c = 0; c < 3; ++c) {
        if (c > 0) chunk += ' ';
        append_number(chunk, static_cast<float>(p[c]));
      }
      for (int c = 0; c < 3; ++c) {
        chunk += ' ';
        append_number(chunk, n[c]);
      }
      for (const Attribute& a : plan.attributes) {
        for (int c = 0; c < a.components; ++c) {
          chunk += ' ';
          append_element(chunk, a,
                         i * static_cast<std::size_t>(a.components) + static_cast<std::size_t>(c));
        }
      }
      if (plan.quality) {
        chunk += ' ';
        append_number(chunk, static_cast<float>(value_as_double(*plan.quality, i)));
      }
      chunk += '\n';
    } else {
      for (int c = 0; c < 3; ++c) append_binary(chunk, static_cast<float>(p[c]));
      for (int c = 0; c < 3; ++c) append_binary(chunk, static_cast<float>(n[c]));
      for (const Attribute& a : plan.attributes) {
        const std::size_t bytes = scalar_size(a.scalar) * static_cast<std::size_t>(a.components);
        chunk.append(static_cast<const char*>(a.data) + bytes * i, bytes);
      }
      if (plan.quality) append_binary(chunk, static_cast<float>(value_as_double(*plan.quality, i)));
    }
    writer.maybe_flush();
  }
  for (const auto fh : mesh.faces()) {
    const unsigned valence = mesh.valence(fh);
    CHECK(valence <= 255, "face ", fh.idx(), " has ", valence, " corners");
    if (ascii) {
      append_number(chunk, valence);
      for (const auto vh : mesh.fv_range(fh)) {
        chunk += ' ';
        append_number(chunk, vh.idx());
      }
      chunk += '\n';
    } else {
      append_binary(chunk, static_cast<std::uint8_t>(valence));
      for (const auto vh : mesh.fv_range(fh))
        append_binary(chunk, static_cast<std::int32_t>(vh.idx()));
    }
    writer.maybe_flush();
  }
}

// --- VTP --------------------------------------------------------------------------

VtpType vtp_type(Scalar s) {
  switch (s) {
    case Scalar::kFloat32:
      return VtpType::kFloat32;
    case Scalar::kFloat64:
      return VtpType::kFloat64;
    case Scalar::kInt32:
      return VtpType::kInt32;
  }
  return VtpType::kFloat32;
}

void write_vtp_mesh(std::ostream& out, const SurfaceMesh& mesh, const ExportPlan& plan,
                    bool ascii) {
  const std::size_t nv = mesh.n_vertices();
  std::vector<std::int64_t> connectivity, offsets;
  connectivity.reserve(3 * mesh.n_faces());
  offsets.reserve(mesh.n_faces());
  for (const auto fh : mesh.faces()) {
    for (const auto vh : mesh.fv_range(fh)) connectivity.push_back(vh.idx());
    offsets.push_back(static_cast<std::int64_t>(connectivity.size()));
  }
  VtpPolyData data;
  data.points = nv;
  // OpenMesh stores the double points contiguously (one Vec3d per vertex).
  data.positions = nv > 0 ? mesh.point(mesh.vertex_handle(0)).data() : nullptr;
  data.connectivity = connectivity;
  data.offsets = offsets;
  data.normals_array = "Normals";
  if (plan.quality) data.scalars_array = plan.quality->name;
  data.point_data.push_back(VtpArray{"Normals", VtpType::kFloat32, 3, nv,
                                     nv > 0 ? mesh.normal(mesh.vertex_handle(0)).data() : nullptr});
  for (const Attribute& a : plan.attributes) {
    data.point_data.push_back(VtpArray{a.name, vtp_type(a.scalar), a.components, nv, a.data});
  }
  data.field_strings.emplace_back("SPACE", "LPS");
  data.comment = kDescription;
  write_vtp(out, data, ascii);
}

// --- OBJ and STL --------------------------------------------------------------------

void write_obj(std::ostream& out, const SurfaceMesh& mesh) {
  out << "# " << kDescription << ", SPACE=LPS\n"
      << "# " << mesh.n_vertices() << " vertices, " << mesh.n_faces() << " faces\n";
  ChunkWriter writer(out);
  std::string& chunk = writer.chunk();
  for (const auto vh : mesh.vertices()) {
    const auto& p = mesh.point(vh);
    chunk += "v";
    for (int c = 0; c < 3; ++c) {
      chunk += ' ';
      append_number(chunk, p[c]);
    }
    chunk += '\n';
    writer.maybe_flush();
  }
  for (const auto vh : mesh.vertices()) {
    const auto& n = mesh.normal(vh);
    chunk += "vn";
    for (int c = 0; c < 3; ++c) {
      chunk += ' ';
      append_number(chunk, n[c]);
    }
    chunk += '\n';
    writer.maybe_flush();
  }
  for (const auto fh : mesh.faces()) {
    chunk += 'f';
    for (const auto vh : mesh.fv_range(fh)) {
      chunk += ' ';
      append_number(chunk, vh.idx() + 1);
      chunk += "//";
      append_number(chunk, vh.idx() + 1);
    }
    chunk += '\n';
    writer.maybe_flush();
  }
}

// Unit face normal (p1 − p0) × (p2 − p0): into the lumen, as the winding is
// counter-clockwise seen from the lumen. Zero for a degenerate triangle.
glm::vec3 face_normal(const glm::dvec3 (&p)[3]) {
  const glm::dvec3 n = glm::cross(p[1] - p[0], p[2] - p[0]);
  const double len = glm::length(n);
  return len > 0.0 && std::isfinite(len) ? glm::vec3(n / len) : glm::vec3(0.0f);
}

void write_stl(std::ostream& out, const SurfaceMesh& mesh, bool ascii) {
  ChunkWriter writer(out);
  std::string& chunk = writer.chunk();
  if (ascii) {
    chunk += "solid colonray SPACE=LPS\n";
  } else {
    // 80 bytes that do not start with "solid" (readers take such files for ASCII).
    char header[80];
    std::memset(header, ' ', sizeof header);
    const std::string text = std::string(kDescription) + ", SPACE=LPS";
    std::memcpy(header, text.data(), std::min(text.size(), sizeof header));
    chunk.append(header, sizeof header);
    append_binary(chunk, static_cast<std::uint32_t>(mesh.n_faces()));
  }
  for (const auto fh : mesh.faces()) {
    glm::dvec3 p[3];
    int k = 0;
    for (const auto vh : mesh.fv_range(fh)) {
      const auto& q = mesh.point(vh);
      p[k++] = glm::dvec3(q[0], q[1], q[2]);
    }
    const glm::vec3 n = face_normal(p);
    if (ascii) {
      chunk += "facet normal";
      for (int c = 0; c < 3; ++c) {
        chunk += ' ';
        append_number(chunk, n[c]);
      }
      chunk += "\nouter loop\n";
      for (const glm::dvec3& v : p) {
        chunk += "vertex";
        for (int c = 0; c < 3; ++c) {
          chunk += ' ';
          append_number(chunk, static_cast<float>(v[c]));
        }
        chunk += '\n';
      }
      chunk += "endloop\nendfacet\n";
    } else {
      for (int c = 0; c < 3; ++c) append_binary(chunk, n[c]);
      for (const glm::dvec3& v : p) {
        for (int c = 0; c < 3; ++c) append_binary(chunk, static_cast<float>(v[c]));
      }
      append_binary(chunk, std::uint16_t{0});
    }
    writer.maybe_flush();
  }
  if (ascii) chunk += "endsolid colonray\n";
}

}  // namespace

std::vector<std::string> exportable_vertex_properties(const SurfaceMesh& mesh) {
  std::vector<std::string> names;
  for (auto it = mesh.vprops_begin(); it != mesh.vprops_end(); ++it) {
    if (!*it || internal_property((*it)->name())) continue;
    if (find_attribute(mesh, (*it)->name())) names.push_back((*it)->name());
  }
  return names;
}

void write_mesh(const SurfaceMesh& mesh, const std::filesystem::path& path,
                const MeshExportOptions& options) {
  const ExportPlan plan = plan_export(mesh, path, options);
  AtomicOutput output(path);
  {
    std::ofstream out(output.temp_path(), std::ios::binary | std::ios::trunc);
    if (!out)
      throw IoError(concat(path.string(), ": cannot open a temporary file beside it for writing"));
    switch (plan.format) {
      case Format::kPly:
        write_ply(out, mesh, plan, options.ascii);
        break;
      case Format::kVtp:
        write_vtp_mesh(out, mesh, plan, options.ascii);
        break;
      case Format::kObj:
        write_obj(out, mesh);
        break;
      case Format::kStl:
        write_stl(out, mesh, options.ascii);
        break;
    }
    out.flush();
    if (!out) {
      throw IoError(concat(path.string(), ": writing the mesh failed (", mesh.n_vertices(),
                           " vertices, ", mesh.n_faces(), " faces)"));
    }
    out.close();
    if (out.fail()) throw IoError(concat(path.string(), ": closing the written mesh failed"));
  }
  output.commit();
}

SurfaceMesh read_mesh(const std::filesystem::path& path, const MeshReadOptions& options) {
  if (lower_extension(path) != ".ply") {
    throw InvalidInput(concat(path.string(), ": cannot read a mesh with extension \"",
                              lower_extension(path), "\"; expected .ply"));
  }
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) {
    throw IoError(concat(path.string(), ": no such file"));
  }
  check_ply_file(path, options.max_bytes ? options.max_bytes : memory_limit_bytes());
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
