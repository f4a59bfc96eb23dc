// read_mesh's checks of a PLY file before OpenMesh reads it (meshing/ply_check.h): every
// file below is one that OpenMesh 9 would reserve, loop or misread on.
#include "meshing/ply_check.h"

#include <unistd.h>

#include <bit>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <string>

#include <gtest/gtest.h>

#include "meshing/mesh_export.h"
#include "src/core/errors.h"

namespace colonray {
namespace fs = std::filesystem;
namespace {

class PlyCheck : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("colonray_ply_check_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  fs::path write(const std::string& name, const std::string& bytes) const {
    const fs::path path = dir_ / name;
    std::ofstream(path, std::ios::binary) << bytes;
    return path;
  }

  // The message of the error read_mesh throws (of type E) on `bytes`.
  template <typename E>
  std::string refusal(const std::string& bytes) const {
    const fs::path path = write("m.ply", bytes);
    try {
      read_mesh(path);
    } catch (const E& e) {
      const std::string message = e.what();
      EXPECT_NE(message.find(path.string()), std::string::npos) << "the message names the file: " << message;
      return message;
    } catch (const std::exception& e) {
      ADD_FAILURE() << "wrong exception type: " << e.what();
      return {};
    }
    ADD_FAILURE() << "accepted:\n" << bytes;
    return {};
  }

  fs::path dir_;
};

const std::string kHeader =
    "ply\nformat ascii 1.0\nelement vertex 3\n"
    "property float x\nproperty float y\nproperty float z\n"
    "property float nx\nproperty float ny\nproperty float nz\n"
    "element face 1\nproperty list uchar int vertex_indices\nend_header\n";
const std::string kBody = "0 0 0 0 0 1\n1 0 0 0 0 1\n0 2 0 0 0 1\n3 0 1 2\n";

// Little- or big-endian bytes of a value.
template <typename T>
std::string bytes_of(T value, bool big_endian) {
  std::string s(sizeof(T), '\0');
  std::memcpy(s.data(), &value, sizeof(T));
  if (big_endian) std::reverse(s.begin(), s.end());
  return s;
}

// The triangle of kBody as a binary file: vertices as float, the face as uchar + 3 int.
std::string binary_triangle(bool big_endian, const std::string& header_tail = "end_header\n",
                            float first_x = 0.0f) {
  std::string s = std::string("ply\nformat ") + (big_endian ? "binary_big_endian" : "binary_little_endian") +
                  " 1.0\nelement vertex 3\n"
                  "property float x\nproperty float y\nproperty float z\n"
                  "property float nx\nproperty float ny\nproperty float nz\n"
                  "element face 1\nproperty list uchar int vertex_indices\n" +
                  header_tail;
  const float v[3][6] = {{first_x, 0, 0, 0, 0, 1}, {1, 0, 0, 0, 0, 1}, {0, 2, 0, 0, 0, 1}};
  for (const auto& row : v)
    for (const float f : row) s += bytes_of(f, big_endian);
  s += '\3';
  for (const std::int32_t i : {0, 1, 2}) s += bytes_of(i, big_endian);
  return s;
}

void expect_triangle(const SurfaceMesh& mesh, const std::string& what) {
  ASSERT_EQ(mesh.n_vertices(), 3u) << what;
  ASSERT_EQ(mesh.n_faces(), 1u) << what;
  EXPECT_EQ(mesh.point(SurfaceMesh::VertexHandle(2))[1], 2.0) << what;
  EXPECT_EQ(mesh.normal(SurfaceMesh::VertexHandle(1))[2], 1.0f) << what;
}

TEST_F(PlyCheck, ValidAsciiBinaryBigEndianAndCrlfFilesReadTheSameTriangle) {
  expect_triangle(read_mesh(write("a.ply", kHeader + kBody)), "ascii");
  expect_triangle(read_mesh(write("le.ply", binary_triangle(false))), "binary little endian");
  expect_triangle(read_mesh(write("be.ply", binary_triangle(true))), "binary big endian");
  std::string crlf;
  for (const char c : kHeader) crlf += c == '\n' ? std::string("\r\n") : std::string(1, c);
  expect_triangle(read_mesh(write("crlf.ply", crlf + kBody)), "CRLF header");
  const PlyCounts counts = check_ply_file(dir_ / "le.ply", 1 << 20);
  EXPECT_EQ(counts.vertices, 3u);
  EXPECT_EQ(counts.faces, 1u);
  EXPECT_TRUE(counts.binary);
}

TEST_F(PlyCheck, HugeCountsAreRefusedAgainstTheFileSizeBeforeAnyAllocation) {
  // OpenMesh reserves 4·10^9 vertices (about 540 GB) before reading one.
  std::string header = kHeader;
  header.replace(header.find("vertex 3"), 8, "vertex 4000000000");
  const auto start = std::chrono::steady_clock::now();
  const std::string message = refusal<IoError>(header + kBody);
  EXPECT_NE(message.find("4000000000 vertex records"), std::string::npos) << message;
  EXPECT_NE(message.find(std::to_string(kBody.size()) + " bytes after the header"), std::string::npos) << message;
  EXPECT_LT(std::chrono::steady_clock::now() - start, std::chrono::seconds(60));
  header = kHeader;
  header.replace(header.find("face 1"), 6, "face 99999999999");
  EXPECT_NE(refusal<IoError>(header + kBody).find("below 2^32"), std::string::npos);
}

TEST_F(PlyCheck, TheMemoryLimitIsTheEstimateOfTheHeaderCountsAndCanBeRaised) {
  const fs::path path = write("a.ply", kHeader + kBody);
  // 3 vertices of 136 bytes and a face of 4 (the array kernel's layout).
  EXPECT_EQ(ply_mesh_bytes(PlyCounts{3, 1, false}), 3u * 136u + 4u);
  try {
    read_mesh(path, MeshReadOptions{411});
    FAIL() << "411 bytes were enough for 412";
  } catch (const IoError& e) {
    EXPECT_NE(std::string(e.what()).find("3 vertices and 1 faces need about 412 bytes to read, more than the limit of "
                                         "411 bytes (raise it with MeshReadOptions::max_bytes)"),
              std::string::npos)
        << e.what();
  }
  expect_triangle(read_mesh(path, MeshReadOptions{412}), "exactly the limit");
}

TEST_F(PlyCheck, HeadersOpenMeshWouldLoopOrCrashOnAreRefusedNamingTheLine) {
  // No end_header: OpenMesh reads its last word forever.
  EXPECT_NE(refusal<IoError>("ply\nformat ascii 1.0\nelement vertex 3\n").find("no end_header"), std::string::npos);
  // A property before any element: OpenMesh takes back() of an empty list.
  EXPECT_NE(refusal<IoError>("ply\nformat ascii 1.0\nproperty float x\nend_header\n").find("line 3: a property before any element"),
            std::string::npos);
  // An obj_info line holding a keyword, which OpenMesh would obey.
  std::string header = kHeader;
  header.insert(header.find("element face"), "obj_info element face 7\n");
  EXPECT_NE(refusal<IoError>(header + kBody).find("line 10: obj_info holds the keyword \"element\""), std::string::npos);
  // Two spaces: OpenMesh's words differ from the line's.
  header = kHeader;
  header.replace(header.find("element vertex 3"), 16, "element  vertex 3");
  EXPECT_NE(refusal<IoError>(header + kBody).find("line 3: words must be separated by single spaces"), std::string::npos);
  // A comment just before end_header shifts OpenMesh's binary body by a byte.
  EXPECT_NE(refusal<IoError>(binary_triangle(false, "comment last\nend_header\n")).find("comment directly before end_header"),
            std::string::npos);
  // ...but not with CRLF line endings, where OpenMesh's step happens to be right.
  std::string crlf_header = binary_triangle(false, "comment last\nend_header\n");
  const std::size_t body_at = crlf_header.find("end_header\n") + 11;
  std::string head = crlf_header.substr(0, body_at), crlf;
  for (const char c : head) crlf += c == '\n' ? std::string("\r\n") : std::string(1, c);
  expect_triangle(read_mesh(write("crlf.ply", crlf + crlf_header.substr(body_at))), "binary CRLF, comment last");
}

TEST_F(PlyCheck, ContentOpenMeshWouldMisreadIsRefusedAsUnsupported) {
  std::string header = kHeader;
  header.replace(header.find("property float x"), 16, "property int x");
  EXPECT_NE(refusal<InvalidInput>(header + kBody).find("property x of type int; expected float or double"),
            std::string::npos);
  header = kHeader;
  header.insert(header.find("element face"), "property list uchar float weights\n");
  EXPECT_NE(refusal<InvalidInput>(header + kBody).find("list property weights of element vertex"), std::string::npos);
  header = kHeader;
  header.insert(header.find("element face"), "property double red\n");
  EXPECT_NE(refusal<InvalidInput>(header + kBody).find("colour property red of type double"), std::string::npos);
}

TEST_F(PlyCheck, BodiesAreWalkedWholeBeforeOpenMeshReadsThem) {
  // A face claiming 2·10^9 indices: OpenMesh would push as many handles at the end of the file.
  std::string body = kBody;
  body.replace(body.find("3 0 1 2"), 7, "2000000000 0 1 2");
  std::string header = kHeader;
  header.replace(header.find("uchar int"), 9, "int int");
  EXPECT_NE(refusal<IoError>(header + body).find("face 0: the file ends inside the record"), std::string::npos);
  // A negative count (OpenMesh reads it as 2^32 - 1).
  body = kBody;
  body.replace(body.find("3 0 1 2"), 7, "-1 0 1 2");
  EXPECT_NE(refusal<IoError>(header + body).find("face 0: a list of -1 vertex indices"), std::string::npos);
  // An index past the vertices.
  body = kBody;
  body.replace(body.find("3 0 1 2"), 7, "3 0 1 3");
  EXPECT_NE(refusal<IoError>(kHeader + body).find("face 0: vertex index 3 is not below the vertex count 3"),
            std::string::npos);
  // Truncated records, ASCII and binary.
  EXPECT_NE(refusal<IoError>(kHeader + kBody.substr(0, 30)).find("more than the 30 bytes after the header can hold"),
            std::string::npos);
  EXPECT_NE(refusal<IoError>(kHeader + kBody.substr(0, kBody.size() - 3) + "\n").find("face 0: the file ends inside the record"),
            std::string::npos);
  const std::string binary = binary_triangle(false);
  EXPECT_NE(refusal<IoError>(binary.substr(0, binary.size() - 2)).find("face 0: the file ends inside the record"),
            std::string::npos);
  // Values that are not numbers of their type, or not finite.
  body = kBody;
  body.replace(0, 1, "nan");
  EXPECT_NE(refusal<IoError>(kHeader + body).find("vertex 0: x: \"nan\" is not a finite float"), std::string::npos);
  body = kBody;
  body.replace(0, 1, "1e39");
  EXPECT_NE(refusal<IoError>(kHeader + body).find("is not a finite float"), std::string::npos);
  EXPECT_NE(refusal<IoError>(binary_triangle(false, "end_header\n", std::numeric_limits<float>::infinity()))
                .find("vertex 0: x is not finite"),
            std::string::npos);
  // Bytes after the last record.
  EXPECT_NE(refusal<IoError>(binary + "xy").find("2 more bytes than its elements"), std::string::npos);
  expect_triangle(read_mesh(write("ws.ply", kHeader + kBody + "\n \n")), "trailing white space");
}

}  // namespace
}  // namespace colonray
