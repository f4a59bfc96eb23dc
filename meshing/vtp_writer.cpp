#include "meshing/vtp_writer.h"

#include <bit>
#include <charconv>
#include <cstring>

#include "src/core/check.h"

namespace colonray {
namespace {

static_assert(std::endian::native == std::endian::little,
              "the binary writers store native little-endian values");

const char* type_name(VtpType t) {
  switch (t) {
    case VtpType::kFloat32:
      return "Float32";
    case VtpType::kFloat64:
      return "Float64";
    case VtpType::kInt32:
      return "Int32";
    case VtpType::kInt64:
      return "Int64";
  }
  return "";
}

std::size_t type_size(VtpType t) {
  switch (t) {
    case VtpType::kFloat32:
    case VtpType::kInt32:
      return 4;
    case VtpType::kFloat64:
    case VtpType::kInt64:
      return 8;
  }
  return 0;
}

bool safe_name(const std::string& name) {
  if (name.empty()) return false;
  for (const char c : name) {
    const bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
                    c == '_' || c == '.' || c == '-';
    if (!ok) return false;
  }
  return true;
}

// Shortest round-trip decimal text of value i of an array.
void append_value(std::string& out, VtpType type, const void* data, std::size_t i) {
  char buffer[40];
  std::to_chars_result r{};
  switch (type) {
    case VtpType::kFloat32: {
      float v;
      std::memcpy(&v, static_cast<const char*>(data) + 4 * i, 4);
      r = std::to_chars(buffer, buffer + sizeof buffer, v);
      break;
    }
    case VtpType::kFloat64: {
      double v;
      std::memcpy(&v, static_cast<const char*>(data) + 8 * i, 8);
      r = std::to_chars(buffer, buffer + sizeof buffer, v);
      break;
    }
    case VtpType::kInt32: {
      std::int32_t v;
      std::memcpy(&v, static_cast<const char*>(data) + 4 * i, 4);
      r = std::to_chars(buffer, buffer + sizeof buffer, v);
      break;
    }
    case VtpType::kInt64: {
      std::int64_t v;
      std::memcpy(&v, static_cast<const char*>(data) + 8 * i, 8);
      r = std::to_chars(buffer, buffer + sizeof buffer, v);
      break;
    }
  }
  CHECK(r.ec == std::errc(), "number formatting failed");
  out.append(buffer, r.ptr);
}

// One array: its element header and, for ASCII, its values. `offset` is the array's
// position in the appended block (binary).
void write_array(std::ostream& out, const VtpArray& a, bool ascii, std::uint64_t offset,
                 const char* indent) {
  out << indent << "<DataArray type=\"" << type_name(a.type) << "\" Name=\"" << a.name << "\"";
  if (a.components != 1) out << " NumberOfComponents=\"" << a.components << "\"";
  if (!ascii) {
    out << " format=\"appended\" offset=\"" << offset << "\"/>\n";
    return;
  }
  out << " format=\"ascii\">\n";
  const std::size_t n = a.tuples * static_cast<std::size_t>(a.components);
  std::string line;
  line.reserve(1 << 16);
  for (std::size_t i = 0; i < n; ++i) {
    if (i % 12 == 0) {
      if (i > 0) line += '\n';
      if (line.size() > (1 << 15)) {
        out << line;
        line.clear();
      }
      line += indent;
      line += "  ";
    } else {
      line += ' ';
    }
    append_value(line, a.type, a.data, i);
  }
  if (n > 0) line += '\n';
  out << line << indent << "</DataArray>\n";
}

std::uint64_t array_bytes(const VtpArray& a) {
  return static_cast<std::uint64_t>(a.tuples) * static_cast<std::uint64_t>(a.components) *
         type_size(a.type);
}

}  // namespace

void write_vtp(std::ostream& out, const VtpPolyData& data, bool ascii) {
  CHECK(data.offsets.empty() ||
            data.offsets.back() == static_cast<std::int64_t>(data.connectivity.size()),
        "polygon offsets end at ", data.offsets.empty() ? 0 : data.offsets.back(), " for ",
        data.connectivity.size(), " indices");
  CHECK(data.comment.find("--") == std::string::npos, "XML comments may not contain --");
  for (const VtpArray& a : data.point_data) {
    CHECK(safe_name(a.name), "array name \"", a.name, "\"");
    CHECK(a.tuples == data.points, "array ", a.name, " has ", a.tuples, " tuples for ", data.points,
          " points");
    CHECK(a.components >= 1 && (a.data != nullptr || a.tuples == 0), "array ", a.name);
  }
  for (const auto& [name, value] : data.field_strings) {
    CHECK(safe_name(name), "field name \"", name, "\"");
  }

  // The arrays in file order; binary offsets follow from their sizes.
  const VtpArray points{"Points", VtpType::kFloat64, 3, data.points, data.positions};
  const VtpArray connectivity{"connectivity", VtpType::kInt64, 1, data.connectivity.size(),
                              data.connectivity.data()};
  const VtpArray offsets{"offsets", VtpType::kInt64, 1, data.offsets.size(), data.offsets.data()};
  std::vector<const VtpArray*> order;
  for (const VtpArray& a : data.point_data) order.push_back(&a);
  order.push_back(&points);
  order.push_back(&connectivity);
  order.push_back(&offsets);
  std::vector<std::uint64_t> offset(order.size(), 0);
  std::uint64_t at = 0;
  for (std::size_t i = 0; i < order.size(); ++i) {
    offset[i] = at;
    at += sizeof(std::uint64_t) + array_bytes(*order[i]);
  }

  out << "<?xml version=\"1.0\"?>\n";
  if (!data.comment.empty()) out << "<!-- " << data.comment << " -->\n";
  out << "<VTKFile type=\"PolyData\" version=\"1.0\" byte_order=\"LittleEndian\" "
         "header_type=\"UInt64\">\n"
      << "  <PolyData>\n";
  if (!data.field_strings.empty()) {
    out << "    <FieldData>\n";
    for (const auto& [name, value] : data.field_strings) {
      out << "      <Array type=\"String\" Name=\"" << name
          << "\" NumberOfTuples=\"1\" format=\"ascii\">\n        ";
      for (const char c : value) out << static_cast<int>(static_cast<unsigned char>(c)) << ' ';
      out << "0\n      </Array>\n";
    }
    out << "    </FieldData>\n";
  }
  out << "    <Piece NumberOfPoints=\"" << data.points
      << "\" NumberOfVerts=\"0\" NumberOfLines=\"0\""
      << " NumberOfStrips=\"0\" NumberOfPolys=\"" << data.offsets.size() << "\">\n";
  out << "      <PointData";
  if (!data.normals_array.empty()) out << " Normals=\"" << data.normals_array << "\"";
  if (!data.scalars_array.empty()) out << " Scalars=\"" << data.scalars_array << "\"";
  out << ">\n";
  std::size_t k = 0;
  for (; k < data.point_data.size(); ++k) write_array(out, *order[k], ascii, offset[k], "        ");
  out << "      </PointData>\n      <Points>\n";
  write_array(out, *order[k], ascii, offset[k], "        ");
  ++k;
  out << "      </Points>\n      <Polys>\n";
  write_array(out, *order[k], ascii, offset[k], "        ");
  ++k;
  write_array(out, *order[k], ascii, offset[k], "        ");
  out << "      </Polys>\n    </Piece>\n  </PolyData>\n";
  if (!ascii) {
    out << "  <AppendedData encoding=\"raw\">\n   _";
    for (const VtpArray* a : order) {
      const std::uint64_t bytes = array_bytes(*a);
      out.write(reinterpret_cast<const char*>(&bytes), sizeof bytes);
      if (bytes > 0)
        out.write(static_cast<const char*>(a->data), static_cast<std::streamsize>(bytes));
    }
    out << "\n  </AppendedData>\n";
  }
  out << "</VTKFile>\n";
}

}  // namespace colonray
