#include "src/io/volume_io.h"

#include <cmath>
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "src/core/errors.h"
#include "tests/temp_dir.h"

namespace colonray {
namespace {

namespace fs = std::filesystem;

Volume ramp_volume() {
  VolumeGeometry g;
  g.dims = {5, 4, 3};
  g.spacing = {0.7, 0.8, 1.25};
  g.origin = {-10.0, 20.5, 1e4};
  g.direction = glm::dmat3(glm::dvec3(0, 1, 0), glm::dvec3(-1, 0, 0), glm::dvec3(0, 0, 1));
  Volume v(g, 0.0f);
  for (std::size_t n = 0; n < v.size(); ++n) v.samples()[n] = -1000.0f + 37.25f * static_cast<float>(n);
  return v;
}

void expect_same_geometry(const VolumeGeometry& a, const VolumeGeometry& b) {
  EXPECT_EQ(a.dims, b.dims);
  for (int i = 0; i < 3; ++i) {
    EXPECT_DOUBLE_EQ(a.spacing[i], b.spacing[i]);
    EXPECT_DOUBLE_EQ(a.origin[i], b.origin[i]);
    for (int j = 0; j < 3; ++j) EXPECT_DOUBLE_EQ(a.direction[i][j], b.direction[i][j]);
  }
}

TEST(VolumeIo, RawFloatRoundTripIsExact) {
  TempDir dir;
  const Volume v = ramp_volume();
  write_volume(v, dir.path() / "ramp.json");
  EXPECT_TRUE(fs::exists(dir.path() / "ramp.raw"));
  const Volume back = read_volume(dir.path() / "ramp.raw");
  expect_same_geometry(v.geometry(), back.geometry());
  for (std::size_t n = 0; n < v.size(); ++n) ASSERT_EQ(v.samples()[n], back.samples()[n]) << n;
}

TEST(VolumeIo, Int16RoundsAndClamps) {
  TempDir dir;
  VolumeGeometry g;
  g.dims = {4, 1, 1};
  Volume v(g, std::vector<float>{-1000.4f, 40.6f, 1e6f, -1e6f});
  write_volume(v, dir.path() / "v.json", {SampleType::kInt16});
  EXPECT_EQ(fs::file_size(dir.path() / "v.raw"), 8u);
  const Volume back = read_volume(dir.path() / "v.json");
  EXPECT_EQ(back.samples()[0], -1000.0f);
  EXPECT_EQ(back.samples()[1], 41.0f);
  EXPECT_EQ(back.samples()[2], 32767.0f);
  EXPECT_EQ(back.samples()[3], -32768.0f);
}

TEST(VolumeIo, RescaleAndBigEndian) {
  TempDir dir;
  const std::uint16_t be[2] = {0x0100, 0x0200};  // big-endian 1 and 2 read on a little-endian host
  std::ofstream(dir.path() / "s.raw", std::ios::binary).write(reinterpret_cast<const char*>(be), 4);
  std::ofstream(dir.path() / "s.json") << R"({"dims":[2,1,1],"spacing":[1,1,1],"type":"uint16",
    "byte_order":"big","rescale_slope":0.5,"rescale_intercept":-1024})";
  const Volume v = read_volume(dir.path() / "s.json");
  EXPECT_EQ(v.samples()[0], 0.5f * 1 - 1024.0f);
  EXPECT_EQ(v.samples()[1], 0.5f * 2 - 1024.0f);
}

std::string error_of(const fs::path& p, const VolumeReadOptions& o = {}) {
  try {
    read_volume(p, o);
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(VolumeIo, TruncatedFileIsRefusedNamingIt) {
  TempDir dir;
  write_volume(ramp_volume(), dir.path() / "t.json");
  fs::resize_file(dir.path() / "t.raw", 100);
  const std::string msg = error_of(dir.path() / "t.json");
  EXPECT_NE(msg.find("t.raw"), std::string::npos) << msg;
  EXPECT_NE(msg.find("truncated"), std::string::npos) << msg;
}

TEST(VolumeIo, HugeHeaderIsRefusedBeforeAllocating) {
  TempDir dir;
  std::ofstream(dir.path() / "h.raw") << "x";
  std::ofstream(dir.path() / "h.json") << R"({"dims":[100000,100000,100000],"spacing":[1,1,1],"type":"int16"})";
  const std::string msg = error_of(dir.path() / "h.json");
  EXPECT_NE(msg.find("MiB"), std::string::npos) << msg;
  // Within memory but larger than the file: refused by the size check.
  std::ofstream(dir.path() / "h.json") << R"({"dims":[100,100,100],"spacing":[1,1,1],"type":"int16"})";
  EXPECT_NE(error_of(dir.path() / "h.json").find("truncated"), std::string::npos);
}

TEST(VolumeIo, BadSidecarsNameTheProblem) {
  TempDir dir;
  std::ofstream(dir.path() / "b.raw") << std::string(8, '\0');
  auto sidecar = [&](const std::string& text) {
    std::ofstream(dir.path() / "b.json") << text;
    return error_of(dir.path() / "b.json");
  };
  EXPECT_NE(sidecar("{not json").find("not valid JSON"), std::string::npos);
  EXPECT_NE(sidecar(R"({"spacing":[1,1,1],"type":"uint8"})").find("'dims'"), std::string::npos);
  EXPECT_NE(sidecar(R"({"dims":[8,1,1],"spacing":[1,0,1],"type":"uint8"})").find("spacing"), std::string::npos);
  EXPECT_NE(sidecar(R"({"dims":[8,1,1],"spacing":[1,-2,1],"type":"uint8"})").find("spacing"), std::string::npos);
  EXPECT_NE(sidecar(R"({"dims":[8,1,1],"spacing":[1,1,1],"type":"complex"})").find("complex"), std::string::npos);
  EXPECT_NE(sidecar(R"({"dims":[-8,1,1],"spacing":[1,1,1],"type":"uint8"})").find("dims"), std::string::npos);
  EXPECT_NE(error_of(dir.path() / "missing.json").find("no such file"), std::string::npos);
  EXPECT_THROW(read_volume(dir.path() / "b.xyz"), Error);
}

TEST(VolumeIo, NonFiniteVoxelsNeedAnExplicitReplacement) {
  TempDir dir;
  VolumeGeometry g;
  g.dims = {3, 1, 1};
  write_volume(Volume(g, std::vector<float>{1.0f, NAN, INFINITY}), dir.path() / "n.json");
  EXPECT_NE(error_of(dir.path() / "n.json").find("2 voxels are NaN or infinite"), std::string::npos);
  VolumeReadOptions o;
  o.replace_non_finite = -1000.0f;
  const Volume v = read_volume(dir.path() / "n.json", o);
  EXPECT_EQ(v.samples()[1], -1000.0f);
  EXPECT_EQ(v.samples()[2], -1000.0f);
}

TEST(VolumeIo, FailedWriteLeavesNothingBehind) {
  TempDir dir;
  EXPECT_THROW(write_volume(ramp_volume(), dir.path() / "v.nii.gz.unknown"), InvalidInput);
  const fs::path blocker = dir.path() / "file";
  std::ofstream(blocker) << "x";
  EXPECT_THROW(write_volume(ramp_volume(), blocker / "v.json"), IoError);
  std::size_t entries = 0;
  for ([[maybe_unused]] const auto& e : fs::directory_iterator(dir.path())) ++entries;
  EXPECT_EQ(entries, 1u);  // only the blocker
}

}  // namespace
}  // namespace colonray
