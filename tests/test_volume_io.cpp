#include "src/io/volume_io.h"

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <string>
#include <vector>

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

// --- Medical formats (ITK): every bad-input case of docs/volume-input.md ---

bool contains(const std::string& text, const std::string& part) { return text.find(part) != std::string::npos; }

// 16 x 12 x 10 float32 voxels, -1000 to about 1000 HU: 7680 bytes of samples.
Volume block_volume() {
  VolumeGeometry g;
  g.dims = {16, 12, 10};
  g.spacing = {0.7, 0.8, 1.25};
  g.origin = {5.0, -7.5, 30.0};
  Volume v(g, 0.0f);
  for (std::size_t n = 0; n < v.size(); ++n) v.samples()[n] = -1000.0f + static_cast<float>(n % 2000);
  return v;
}

std::string read_text(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

void write_text(const fs::path& p, const std::string& text) { std::ofstream(p, std::ios::binary) << text; }

// A MetaImage header written by hand, followed by `data_bytes` zero bytes.
void write_mha(const fs::path& p, const std::string& fields, std::size_t data_bytes) {
  write_text(p, "ObjectType = Image\n" + fields + "ElementDataFile = LOCAL\n" + std::string(data_bytes, '\0'));
}

TEST(VolumeIoFormats, TruncatedFilesAreRefusedBeforeReading) {
  TempDir dir;
  const Volume v = block_volume();
  struct Case {
    const char* file;
    bool compress;
    const char* cut;  // the file to cut short
  } cases[] = {{"t.nii", false, "t.nii"},     {"t.nii.gz", false, "t.nii.gz"}, {"t.mha", false, "t.mha"},
               {"z.mha", true, "z.mha"},      {"t.mhd", false, "t.raw"},       {"t.nrrd", false, "t.nrrd"},
               {"z.nrrd", true, "z.nrrd"},    {"d.nhdr", false, "d.raw"},      {"g.nhdr", true, "g.raw.gz"}};
  for (const Case& c : cases) {
    VolumeWriteOptions o;
    o.compress = c.compress;
    write_volume(v, dir.path() / c.file, o);
    ASSERT_NO_THROW(read_volume(dir.path() / c.file)) << c.file;
    const fs::path cut = dir.path() / c.cut;
    fs::resize_file(cut, fs::file_size(cut) * 2 / 3);
    const std::string msg = error_of(dir.path() / c.file);
    EXPECT_TRUE(contains(msg, c.file) && contains(msg, "truncated")) << c.file << ": " << msg;
    if (std::string(c.cut) != c.file) {
      EXPECT_TRUE(contains(msg, c.cut)) << "names the data file: " << msg;
    }
    EXPECT_THROW(read_volume(dir.path() / c.file), IoError) << c.file;
  }
}

TEST(VolumeIoFormats, HeadersClaimingMoreThanTheFileOrMemoryAreRefused) {
  TempDir dir;
  // 1200^3 int16 (3.2 GiB) claimed by a 110 KB file: refused without allocating, by
  // the file size check (the limit is raised so that a small machine's memory limit
  // does not answer first).
  VolumeReadOptions roomy;
  roomy.max_bytes = std::uint64_t{1} << 40;
  write_mha(dir.path() / "big.mha", "NDims = 3\nDimSize = 1200 1200 1200\nElementType = MET_SHORT\n", 110000);
  std::string msg = error_of(dir.path() / "big.mha", roomy);
  EXPECT_TRUE(contains(msg, "truncated") && contains(msg, "1200 x 1200 x 1200 int16")) << msg;
  // 100000^3 voxels: more than any memory.
  write_mha(dir.path() / "huge.mha", "NDims = 3\nDimSize = 100000 100000 100000\nElementType = MET_SHORT\n", 100);
  msg = error_of(dir.path() / "huge.mha");
  EXPECT_TRUE(contains(msg, "MiB") && contains(msg, "limit")) << msg;
  // Within the file but over an explicit limit.
  write_mha(dir.path() / "mid.mha", "NDims = 3\nDimSize = 64 64 64\nElementType = MET_SHORT\n", 64 * 64 * 64 * 2);
  VolumeReadOptions o;
  o.max_bytes = 1 << 20;
  msg = error_of(dir.path() / "mid.mha", o);
  EXPECT_TRUE(contains(msg, "MiB") && contains(msg, "limit of 1 MiB")) << msg;
  EXPECT_NO_THROW(read_volume(dir.path() / "mid.mha"));
  // A NIfTI header patched to claim 1200^3 voxels.
  write_volume(block_volume(), dir.path() / "n.nii");
  std::string nii = read_text(dir.path() / "n.nii");
  for (int i = 1; i <= 3; ++i) {
    const std::int16_t d = 1200;
    std::memcpy(nii.data() + 40 + 2 * i, &d, 2);
  }
  write_text(dir.path() / "n.nii", nii);
  msg = error_of(dir.path() / "n.nii", roomy);
  EXPECT_TRUE(contains(msg, "truncated") && contains(msg, "1200 x 1200 x 1200 float32")) << msg;
}

TEST(VolumeIoFormats, ZeroNegativeOrNonFiniteSpacingIsRefused) {
  TempDir dir;
  for (const char* spacing : {"0 0.8 1.25", "0.7 -0.8 1.25", "0.7 0.8 nan", "inf 1 1"}) {
    write_mha(dir.path() / "s.mha", concat("NDims = 3\nDimSize = 2 2 2\nElementSpacing = ", spacing,
                                           "\nElementType = MET_UCHAR\n"), 8);
    const std::string msg = error_of(dir.path() / "s.mha");
    EXPECT_TRUE(contains(msg, "s.mha") && contains(msg, "spacing")) << spacing << ": " << msg;
    EXPECT_THROW(read_volume(dir.path() / "s.mha"), InvalidInput) << spacing;
  }
  // niftilib would silently turn a zero or NaN pixdim into 1 mm.
  write_volume(block_volume(), dir.path() / "p.nii");
  const std::string good = read_text(dir.path() / "p.nii");
  for (float bad : {0.0f, -0.7f, std::numeric_limits<float>::quiet_NaN(), std::numeric_limits<float>::infinity()}) {
    std::string nii = good;
    std::memcpy(nii.data() + 80, &bad, 4);  // pixdim[1]
    write_text(dir.path() / "p.nii", nii);
    const std::string msg = error_of(dir.path() / "p.nii");
    EXPECT_TRUE(contains(msg, "pixdim[1]") && contains(msg, "x spacing")) << bad << ": " << msg;
    EXPECT_THROW(read_volume(dir.path() / "p.nii"), InvalidInput) << bad;
  }
  // A NRRD space direction of length zero.
  write_volume(block_volume(), dir.path() / "z.nhdr");
  std::string nhdr = read_text(dir.path() / "z.nhdr");
  const std::size_t at = nhdr.find("space directions: (");
  ASSERT_NE(at, std::string::npos) << nhdr;
  const std::size_t close = nhdr.find(')', at);
  nhdr.replace(at, close + 1 - at, "space directions: (0,0,0)");
  write_text(dir.path() / "z.nhdr", nhdr);
  const std::string msg = error_of(dir.path() / "z.nhdr");
  EXPECT_TRUE(contains(msg, "z.nhdr") && (contains(msg, "spacing") || contains(msg, "direction"))) << msg;
  EXPECT_THROW(read_volume(dir.path() / "z.nhdr"), InvalidInput);
}

TEST(VolumeIoFormats, NonFiniteVoxelsNeedAReplacementInEveryFormat) {
  TempDir dir;
  Volume v = block_volume();
  v.samples()[17] = std::numeric_limits<float>::quiet_NaN();
  v.samples()[99] = -std::numeric_limits<float>::infinity();
  for (const char* file : {"n.nii.gz", "n.nrrd", "n.mha"}) {
    write_volume(v, dir.path() / file);
    const std::string msg = error_of(dir.path() / file);
    EXPECT_TRUE(contains(msg, "2 voxels are NaN or infinite (first at sample 17)")) << file << ": " << msg;
    VolumeReadOptions o;
    o.replace_non_finite = -1024.0f;
    const Volume back = read_volume(dir.path() / file, o);
    EXPECT_EQ(back.samples()[17], -1024.0f) << file;
    EXPECT_EQ(back.samples()[99], -1024.0f) << file;
    EXPECT_EQ(back.samples()[18], v.samples()[18]) << file;
  }
  // Integer formats cannot hold them: refused before anything is written.
  EXPECT_THROW(write_volume(v, dir.path() / "i.nii", {SampleType::kInt16}), InvalidInput);
  EXPECT_FALSE(fs::exists(dir.path() / "i.nii"));
}

TEST(VolumeIoFormats, FourDimensionalAndMultiComponentImagesAreRefused) {
  TempDir dir;
  write_mha(dir.path() / "t.mha", "NDims = 4\nDimSize = 4 3 2 5\nElementType = MET_SHORT\n", 4 * 3 * 2 * 5 * 2);
  std::string msg = error_of(dir.path() / "t.mha");
  EXPECT_TRUE(contains(msg, "4-D image (4 x 3 x 2 x 5)")) << msg;
  EXPECT_THROW(read_volume(dir.path() / "t.mha"), InvalidInput);
  // A 4-D image with one time point is a 3-D volume.
  write_mha(dir.path() / "one.mha", "NDims = 4\nDimSize = 4 3 2 1\nElementType = MET_SHORT\n", 4 * 3 * 2 * 2);
  EXPECT_EQ(read_volume(dir.path() / "one.mha").dims(), glm::ivec3(4, 3, 2));
  write_mha(dir.path() / "rgb.mha", "NDims = 3\nDimSize = 4 3 2\nElementNumberOfChannels = 3\nElementType = MET_UCHAR\n",
            4 * 3 * 2 * 3);
  msg = error_of(dir.path() / "rgb.mha");
  EXPECT_TRUE(contains(msg, "3 components per voxel")) << msg;
  EXPECT_THROW(read_volume(dir.path() / "rgb.mha"), InvalidInput);
  write_text(dir.path() / "t.nrrd", std::string("NRRD0004\ntype: short\ndimension: 4\nsizes: 4 3 2 5\n"
                                                "endian: little\nencoding: raw\n\n") + std::string(240, '\0'));
  msg = error_of(dir.path() / "t.nrrd");
  EXPECT_TRUE(contains(msg, "4-D image")) << msg;
  // NIfTI with dim[0] = 4 and two time points.
  write_volume(block_volume(), dir.path() / "t.nii");
  std::string nii = read_text(dir.path() / "t.nii");
  const std::int16_t four = 4;
  const std::int16_t two = 2;
  std::memcpy(nii.data() + 40, &four, 2);
  std::memcpy(nii.data() + 48, &two, 2);
  write_text(dir.path() / "t.nii", nii + std::string(block_volume().size() * 4, '\0'));
  msg = error_of(dir.path() / "t.nii");
  EXPECT_TRUE(contains(msg, "4-D image (16 x 12 x 10 x 2)")) << msg;
}

TEST(VolumeIoFormats, WrongContentAndUnknownExtensionsAreNamed) {
  TempDir dir;
  write_text(dir.path() / "x.nii", std::string(400, 'x'));
  std::string msg = error_of(dir.path() / "x.nii");
  EXPECT_TRUE(contains(msg, "x.nii") && contains(msg, "not a NIfTI file")) << msg;
  write_text(dir.path() / "short.nii.gz", "\x1f\x8b");
  msg = error_of(dir.path() / "short.nii.gz");
  EXPECT_TRUE(contains(msg, "short.nii.gz")) << msg;
  EXPECT_THROW(read_volume(dir.path() / "short.nii.gz"), IoError);
  write_text(dir.path() / "x.nrrd", "P5 not a nrrd\n");
  EXPECT_TRUE(contains(error_of(dir.path() / "x.nrrd"), "not a NRRD file"));
  write_text(dir.path() / "x.mha", "ObjectType = Image\nNDims = 3\n");
  EXPECT_TRUE(contains(error_of(dir.path() / "x.mha"), "no ElementDataFile"));
  write_text(dir.path() / "v.vtk", "x");
  msg = error_of(dir.path() / "v.vtk");
  EXPECT_TRUE(contains(msg, "unknown volume format '.vtk'") && contains(msg, ".nii.gz")) << msg;
  EXPECT_THROW(read_volume(dir.path() / "v.vtk"), InvalidInput);
  EXPECT_THROW(write_volume(block_volume(), dir.path() / "v.vtk"), InvalidInput);
  EXPECT_THROW(write_volume(block_volume(), dir.path() / "v.dcm"), InvalidInput);
}

TEST(VolumeIoFormats, DataSplitOverSeveralFilesIsRefused) {
  TempDir dir;
  write_text(dir.path() / "l.nhdr", "NRRD0004\ntype: float\ndimension: 3\nsizes: 2 2 2\nencoding: raw\ndata file: LIST\na.raw\n");
  std::string msg = error_of(dir.path() / "l.nhdr");
  EXPECT_TRUE(contains(msg, "l.nhdr") && contains(msg, "split over several files")) << msg;
  EXPECT_THROW(read_volume(dir.path() / "l.nhdr"), InvalidInput);
  write_text(dir.path() / "l.mhd", "ObjectType = Image\nNDims = 3\nDimSize = 2 2 2\nElementType = MET_UCHAR\n"
                                   "ElementDataFile = slice%03d.raw 1 2 1\n");
  msg = error_of(dir.path() / "l.mhd");
  EXPECT_TRUE(contains(msg, "l.mhd") && contains(msg, "split over several files")) << msg;
  EXPECT_THROW(read_volume(dir.path() / "l.mhd"), InvalidInput);
}

TEST(VolumeIoFormats, NrrdWithoutSpacingWarns) {
  TempDir dir;
  write_text(dir.path() / "n.nrrd", std::string("NRRD0004\ntype: uchar\ndimension: 3\nsizes: 2 2 2\nencoding: raw\n\n") +
                                        std::string(8, '\x05'));
  VolumeReadOptions o;
  std::vector<std::string> warnings;
  o.warn = [&](const std::string& w) { warnings.push_back(w); };
  const Volume v = read_volume(dir.path() / "n.nrrd", o);
  EXPECT_EQ(v.geometry().spacing, glm::dvec3(1.0));
  EXPECT_EQ(v.samples()[7], 5.0f);
  ASSERT_EQ(warnings.size(), 1u);
  EXPECT_TRUE(contains(warnings[0], "no spacings")) << warnings[0];
}

TEST(VolumeIoFormats, FailedWritesLeaveNothingBehind) {
  TempDir dir;
  // The target name is taken by a folder: ITK writes, the final rename fails.
  fs::create_directory(dir.path() / "v.mha");
  fs::create_directory(dir.path() / "v.nhdr");
  EXPECT_THROW(write_volume(block_volume(), dir.path() / "v.mha"), IoError);
  EXPECT_THROW(write_volume(block_volume(), dir.path() / "v.nhdr"), IoError);
  std::vector<std::string> names;
  for (const auto& e : fs::directory_iterator(dir.path())) names.push_back(e.path().filename().string());
  std::sort(names.begin(), names.end());
  // Neither the data file v.raw nor a temporary folder is left; the folders are untouched.
  EXPECT_EQ(names, (std::vector<std::string>{"v.mha", "v.nhdr"}));
  EXPECT_TRUE(fs::is_empty(dir.path() / "v.mha"));
}

// Every prefix of a valid file either fails with a colonray error or, where only a
// trailer is missing, reads back the very same samples: never a crash, never zeros.
TEST(VolumeIoFormats, EveryPrefixOfAFileFailsCleanlyOrReadsIdentically) {
  TempDir dir;
  VolumeGeometry g;
  g.dims = {6, 5, 4};
  g.spacing = {0.7, 0.8, 1.25};
  Volume v(g, 0.0f);
  for (std::size_t n = 0; n < v.size(); ++n) v.samples()[n] = 100.0f + static_cast<float>(n);
  struct Case {
    const char* file;
    bool compress;
  } cases[] = {{"p.nii", false}, {"p.nii.gz", false}, {"p.mha", false},
               {"q.mha", true},  {"p.nrrd", false},   {"q.nrrd", true}};
  for (const Case& c : cases) {
    VolumeWriteOptions o;
    o.compress = c.compress;
    write_volume(v, dir.path() / c.file, o);
    const std::string whole = read_text(dir.path() / c.file);
    const fs::path cut = dir.path() / (std::string("cut-") + c.file);
    std::size_t identical = 0;
    for (std::size_t keep = 0; keep < whole.size(); ++keep) {
      // A new file each time: truncating an existing one makes ext4 flush it on close.
      fs::remove(cut);
      write_text(cut, whole.substr(0, keep));
      try {
        const Volume back = read_volume(cut);
        ASSERT_EQ(back.dims(), v.dims()) << c.file << " cut to " << keep << " of " << whole.size();
        for (std::size_t n = 0; n < v.size(); ++n) {
          ASSERT_EQ(back.samples()[n], v.samples()[n]) << c.file << " cut to " << keep << " bytes, sample " << n;
        }
        ++identical;
      } catch (const Error&) {
        // refused: fine
      }
    }
    // Only the end of a compressed stream (the last bits of the final block and the
    // gzip CRC and length or the zlib Adler checksum) may be missing from a file that
    // still reads; an uncompressed file must be whole.
    EXPECT_LE(identical, c.compress || std::string(c.file).ends_with(".gz") ? 16u : 0u) << c.file;
  }
}

}  // namespace
}  // namespace colonray
