// Volume geometry against files made outside colonray.
//
// The round-trip tests (test_volume_formats.cpp, test_dicom.cpp) write with colonray's own
// writers and read back, so an error made the same way in both directions — an RAS/LPS sign,
// the PixelSpacing row/column order, InstanceNumber instead of position order — cancels
// out. Here every file is built by hand (NIfTI byte by byte, NRRD as text) or by pydicom,
// and the LPS world position and the HU value of landmark voxels are checked against
// numbers computed by hand from the format's own definition.
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <numbers>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "src/io/volume_io.h"
#include "tests/temp_dir.h"

namespace colonray {
namespace {

// Stored value of voxel (i, j, k) in the NIfTI and NRRD fixtures (4 x 3 x 2 voxels).
std::int16_t raw_value(int i, int j, int k) { return static_cast<std::int16_t>(100 * k + 10 * j + i); }

std::vector<std::int16_t> raw_samples() {
  std::vector<std::int16_t> s;
  for (int k = 0; k < 2; ++k)
    for (int j = 0; j < 3; ++j)
      for (int i = 0; i < 4; ++i) s.push_back(raw_value(i, j, k));
  return s;
}

// A NIfTI-1 header written field by field at the offsets of nifti1.h.
class Nifti1Header {
 public:
  Nifti1Header() : bytes_(352, 0) {
    put<std::int32_t>(0, 348);  // sizeof_hdr
    const std::int16_t dim[8] = {3, 4, 3, 2, 1, 1, 1, 1};
    for (int d = 0; d < 8; ++d) put<std::int16_t>(40 + 2 * d, dim[d]);
    put<std::int16_t>(70, 4);    // datatype: DT_SIGNED_SHORT
    put<std::int16_t>(72, 16);   // bitpix
    put<float>(108, 352.0f);     // vox_offset: header + 4-byte extension flag
    put<float>(112, 2.0f);       // scl_slope
    put<float>(116, -1000.0f);   // scl_inter
    bytes_[123] = 2;             // xyzt_units: NIFTI_UNITS_MM
    std::memcpy(&bytes_[344], "n+1", 4);
  }
  template <typename T>
  void put(std::size_t offset, T value) {
    std::memcpy(&bytes_[offset], &value, sizeof(T));
  }
  void pixdim(float qfac, float x, float y, float z) {
    const float p[4] = {qfac, x, y, z};
    for (int d = 0; d < 4; ++d) put<float>(76 + 4 * d, p[d]);
  }
  void write(const std::filesystem::path& path) const {
    std::ofstream out(path, std::ios::binary);
    out.write(reinterpret_cast<const char*>(bytes_.data()), static_cast<std::streamsize>(bytes_.size()));
    const std::vector<std::int16_t> s = raw_samples();
    out.write(reinterpret_cast<const char*>(s.data()), static_cast<std::streamsize>(s.size() * sizeof(std::int16_t)));
  }

 private:
  std::vector<unsigned char> bytes_;
};

void expect_world(const Volume& v, const glm::dvec3& index, const glm::dvec3& lps, double tol = 1e-4) {
  const glm::dvec3 w = v.geometry().world_from_voxel(index);
  for (int a = 0; a < 3; ++a)
    EXPECT_NEAR(w[a], lps[a], tol) << "axis " << a << " of voxel (" << index.x << ", " << index.y << ", "
                                   << index.z << ")";
}

VolumeReadOptions quiet() {
  VolumeReadOptions o;
  o.warn = {};
  return o;
}

// sform only (sform_code 1, qform_code 0). The index axes are permuted against RAS:
//   x_RAS = -0.6 j + 10,  y_RAS = 0.8 i - 20,  z_RAS = 1.5 k + 30.
// Voxel (3, 2, 1): RAS (8.8, -17.6, 31.5), so LPS (-8.8, 17.6, 31.5).
// A reader that forgot the RAS -> LPS flip would give (8.8, -17.6, 31.5); one that read
// the matrix transposed would put voxel (1, 0, 0) at y_RAS = -20 instead of -19.2.
TEST(ExternalGeometry, NiftiSformBuiltByteByByte) {
  TempDir dir;
  Nifti1Header h;
  h.pixdim(1.0f, 0.8f, 0.6f, 1.5f);
  h.put<std::int16_t>(254, 1);  // sform_code: NIFTI_XFORM_SCANNER_ANAT
  const float srow[3][4] = {{0.0f, -0.6f, 0.0f, 10.0f}, {0.8f, 0.0f, 0.0f, -20.0f}, {0.0f, 0.0f, 1.5f, 30.0f}};
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 4; ++c) h.put<float>(280 + 16 * r + 4 * c, srow[r][c]);
  const auto path = dir.path() / "sform.nii";
  h.write(path);

  const Volume v = read_volume(path, quiet());
  ASSERT_EQ(v.dims(), glm::ivec3(4, 3, 2));
  EXPECT_NEAR(v.geometry().spacing.x, 0.8, 1e-6);
  EXPECT_NEAR(v.geometry().spacing.y, 0.6, 1e-6);
  EXPECT_NEAR(v.geometry().spacing.z, 1.5, 1e-6);
  expect_world(v, {0, 0, 0}, {-10.0, 20.0, 30.0});
  expect_world(v, {1, 0, 0}, {-10.0, 19.2, 30.0});
  expect_world(v, {0, 1, 0}, {-9.4, 20.0, 30.0});
  expect_world(v, {3, 2, 1}, {-8.8, 17.6, 31.5});
  // HU = scl_slope * stored + scl_inter, x fastest in storage.
  EXPECT_FLOAT_EQ(v.at(3, 2, 1), 2.0f * raw_value(3, 2, 1) - 1000.0f);
  EXPECT_FLOAT_EQ(v.at(1, 2, 0), 2.0f * raw_value(1, 2, 0) - 1000.0f);
}

// qform only (qform_code 1, sform_code 0): quaternion (b, c, d) = (0, 0, sin 45°), a
// rotation by +90° about z: R = [[0, -1, 0], [1, 0, 0], [0, 0, 1]]; qfac = -1 flips k.
//   RAS = R · (0.8 i, 0.6 j, -1.5 k) + (5, 6, 7)
// Voxel (3, 2, 1): R · (2.4, 1.2, -1.5) = (-1.2, 2.4, -1.5); RAS (3.8, 8.4, 5.5);
// LPS (-3.8, -8.4, 5.5). A reader ignoring qfac would give z = 8.5.
TEST(ExternalGeometry, NiftiQformWithNegativeQfacBuiltByteByByte) {
  TempDir dir;
  Nifti1Header h;
  h.pixdim(-1.0f, 0.8f, 0.6f, 1.5f);
  h.put<std::int16_t>(252, 1);  // qform_code
  h.put<float>(256, 0.0f);
  h.put<float>(260, 0.0f);
  h.put<float>(264, 0.70710678f);
  h.put<float>(268, 5.0f);
  h.put<float>(272, 6.0f);
  h.put<float>(276, 7.0f);
  const auto path = dir.path() / "qform.nii";
  h.write(path);

  const Volume v = read_volume(path, quiet());
  ASSERT_EQ(v.dims(), glm::ivec3(4, 3, 2));
  expect_world(v, {0, 0, 0}, {-5.0, -6.0, 7.0});
  expect_world(v, {1, 0, 0}, {-5.0, -6.8, 7.0});
  expect_world(v, {0, 1, 0}, {-4.4, -6.0, 7.0});
  expect_world(v, {3, 2, 1}, {-3.8, -8.4, 5.5});
  EXPECT_FLOAT_EQ(v.at(3, 2, 1), 2.0f * raw_value(3, 2, 1) - 1000.0f);
}

// NRRD in RAS space with the same permuted axes as the sform case: LPS must come out
// identical to it. A reader that took `space directions` as LPS would give x and y signs
// flipped.
TEST(ExternalGeometry, NrrdInRasSpaceWrittenByHand) {
  TempDir dir;
  const auto path = dir.path() / "ras.nrrd";
  {
    std::ofstream out(path, std::ios::binary);
    out << "NRRD0004\n"
           "type: short\n"
           "dimension: 3\n"
           "space: right-anterior-superior\n"
           "sizes: 4 3 2\n"
           "space directions: (0,0.8,0) (-0.6,0,0) (0,0,1.5)\n"
           "kinds: domain domain domain\n"
           "endian: little\n"
           "encoding: raw\n"
           "space origin: (10,-20,30)\n"
           "\n";
    const std::vector<std::int16_t> s = raw_samples();
    out.write(reinterpret_cast<const char*>(s.data()), static_cast<std::streamsize>(s.size() * sizeof(std::int16_t)));
  }
  const Volume v = read_volume(path, quiet());
  ASSERT_EQ(v.dims(), glm::ivec3(4, 3, 2));
  EXPECT_NEAR(v.geometry().spacing.x, 0.8, 1e-9);
  EXPECT_NEAR(v.geometry().spacing.y, 0.6, 1e-9);
  expect_world(v, {0, 0, 0}, {-10.0, 20.0, 30.0}, 1e-9);
  expect_world(v, {1, 0, 0}, {-10.0, 19.2, 30.0}, 1e-9);
  expect_world(v, {3, 2, 1}, {-8.8, 17.6, 31.5}, 1e-9);
  EXPECT_FLOAT_EQ(v.at(3, 2, 1), static_cast<float>(raw_value(3, 2, 1)));
}

// A 3-slice oblique CT series written by pydicom (tests/fixtures/make_dicom_series.py has
// the geometry). Hand-computed, with r = (cos 30°, sin 30°, 0), c = (0, 0, -1),
// n = (-0.5, cos 30°, 0), P0 = (-100, 50, 20):
//   voxel (i, j, k) = P0 + 2 k n + 0.9 i r + 0.5 j c.
// Voxel (2, 1, 1) = (-100 - 1 + 1.8 cos 30°, 50 + 2 cos 30° + 0.9, 20 - 0.5)
//                 = (-99.44115, 52.63205, 19.5).
// Swapping the PixelSpacing order puts voxel (1, 0, 0) 0.5 mm from the origin instead of
// 0.9; sorting by InstanceNumber (3, 1, 2) instead of position changes the value at k.
TEST(ExternalGeometry, ObliqueDicomSeriesWrittenByPydicom) {
  TempDir dir;
  const std::string script = std::string(COLONRAY_SOURCE_DIR) + "/tests/fixtures/make_dicom_series.py";
  const std::string command =
      "/usr/bin/python3 '" + script + "' '" + (dir.path() / "series").string() + "' 2>&1";
  const int status = std::system(command.c_str());
  ASSERT_EQ(status, 0) << command << " failed (python3-pydicom is a declared dependency, see "
                       << "scripts/lib/common.sh)";

  const Volume v = read_volume(dir.path() / "series", quiet());
  ASSERT_EQ(v.dims(), glm::ivec3(4, 3, 3));
  EXPECT_NEAR(v.geometry().spacing.x, 0.9, 1e-6) << "column spacing is PixelSpacing[1]";
  EXPECT_NEAR(v.geometry().spacing.y, 0.5, 1e-6) << "row spacing is PixelSpacing[0]";
  EXPECT_NEAR(v.geometry().spacing.z, 2.0, 1e-6);
  const double c30 = std::cos(std::numbers::pi / 6.0);
  expect_world(v, {0, 0, 0}, {-100.0, 50.0, 20.0});
  expect_world(v, {1, 0, 0}, {-100.0 + 0.9 * c30, 50.0 + 0.45, 20.0});
  expect_world(v, {0, 1, 0}, {-100.0, 50.0, 19.5});
  expect_world(v, {0, 0, 2}, {-102.0, 50.0 + 4.0 * c30, 20.0});
  expect_world(v, {2, 1, 1}, {-99.44115427, 52.63205081, 19.5});
  // HU = 2 · (100 s + 10 j + i) - 1024 with s the slice in position order.
  for (int k = 0; k < 3; ++k)
    EXPECT_FLOAT_EQ(v.at(2, 1, k), 2.0f * static_cast<float>(100 * k + 10 + 2) - 1024.0f) << "slice " << k;
}

}  // namespace
}  // namespace colonray
