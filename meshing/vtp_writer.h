// A small writer for VTK XML PolyData files (.vtp, VTK file format version 1.0), enough
// for surface meshes with point data: Points, Polys, PointData arrays and FieldData
// strings. Hand-written because VTK itself is not a dependency of the C++ code (only of
// the Python test) and the format is small; the files are read by vtkXMLPolyDataReader,
// ParaView and 3D Slicer (tests/third_party_readers.py checks it).
//
// Binary files hold the arrays as raw appended data (<AppendedData encoding="raw">, each
// block a UInt64 byte count then the little-endian values); ASCII files hold them inline
// as decimal text (shortest round-trip form, so both read back the same values). FieldData
// strings are always inline text (VTK's encoding: character codes, each string ended by 0).
#pragma once

#include <cstddef>
#include <cstdint>
#include <ostream>
#include <span>
#include <string>
#include <vector>

namespace colonray {

enum class VtpType : std::uint8_t { kFloat32, kFloat64, kInt32, kInt64 };

// One data array: `tuples` × `components` values of `type`, contiguous, tuple-major.
struct VtpArray {
  std::string name;  // [A-Za-z0-9_.-]+ (not escaped)
  VtpType type = VtpType::kFloat32;
  int components = 1;
  std::size_t tuples = 0;
  const void* data = nullptr;  // must stay valid during write_vtp
};

struct VtpPolyData {
  std::size_t points = 0;
  const double* positions = nullptr;  // 3 per point
  std::vector<VtpArray> point_data;
  std::string normals_array;  // name of the point-data array marked Normals="...", or empty
  std::string scalars_array;  // name of the point-data array marked Scalars="...", or empty
  // Polygons: connectivity holds the point indices of all polygons one after the other;
  // offsets[i] is the end of polygon i in it (VTK's convention).
  std::span<const std::int64_t> connectivity;
  std::span<const std::int64_t> offsets;
  // FieldData string arrays of one value each, e.g. {"SPACE", "LPS"}.
  std::vector<std::pair<std::string, std::string>> field_strings;
  std::string comment;  // an XML comment before <VTKFile> (no "--"), or empty
};

// Writes `data` to `out`. Throws InternalError if an array's size or a name is
// inconsistent (the caller validates user input first). The stream's error state is the
// caller's to check.
void write_vtp(std::ostream& out, const VtpPolyData& data, bool ascii);

}  // namespace colonray
