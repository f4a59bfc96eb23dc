// The checks read_mesh runs on a PLY file before OpenMesh reads it.
//
// OpenMesh 9's PLY reader trusts its input: it reserves the header's vertex and face
// counts before reading a record, loops over a face's claimed vertex count, loops forever
// on a header without end_header, indexes an empty element list when a property comes
// before any element, and reads a value of an unexpected type (an integer coordinate, a
// double colour) without consuming its bytes, so that every later value is misread.
// check_ply_file reads the header with a grammar no looser than OpenMesh's (so both see the
// same elements and properties) and walks every record of the body, so that OpenMesh only
// ever reads a file whose every count and value the file itself holds.
#pragma once

#include <cstdint>
#include <filesystem>

namespace colonray {

struct PlyCounts {
  std::uint64_t vertices = 0;
  std::uint64_t faces = 0;
  bool binary = false;
};

// OpenMesh's memory for a mesh of `counts` as it reserves it (the array kernel of
// SurfaceMesh: per vertex its point, normal and outgoing halfedge plus three edges of two
// halfedges; per face its halfedge), in bytes.
std::uint64_t ply_mesh_bytes(const PlyCounts& counts);

// Checks `path` as a PLY file (ASCII, binary little or big endian) that read_mesh can
// hand to OpenMesh:
//  - header: "ply", "format <ascii|binary_little_endian|binary_big_endian> 1.0", then
//    comment, obj_info, element and property lines and "end_header", at most 1 MiB, one
//    line ending (LF or CRLF) throughout, words separated by single spaces;
//  - elements: unique names, "vertex" (with float or double x, y, z, nx, ny, nz) before
//    "face"; every element with a count has properties; no more records claimed than the
//    bytes after the header can hold;
//  - properties: unique names per element; the only list is the face's vertex_indices (or
//    vertex_index), of integer indices counted by uchar, uint8, uint16 or int; colours
//    (red, green, blue, alpha, diffuse_*) are integers or float; u, v, s, t float or double;
//  - body: every record complete; ASCII values parse as their type; coordinates and
//    normals finite; float colours within ±1e6; face vertex indices within the vertex
//    count; nothing after the last record but (ASCII) white space.
// Refuses a file whose mesh would need more than max_bytes (ply_mesh_bytes) before any
// of it is read. Throws IoError naming the file and the header line or the element and
// record (damaged, truncated, over the limit), InvalidInput naming the property for
// valid PLY that read_mesh does not support.
PlyCounts check_ply_file(const std::filesystem::path& path, std::uint64_t max_bytes);

}  // namespace colonray
