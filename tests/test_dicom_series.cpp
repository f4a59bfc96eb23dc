// DICOM series: written by write_dicom_series, read back through read_volume.
#include "src/io/dicom_series.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <string>
#include <vector>

#include <glm/glm.hpp>
#include <gtest/gtest.h>

#include "meshing/marching_cubes.h"
#include "src/core/errors.h"
#include "src/io/volume_io.h"
#include "tests/temp_dir.h"

namespace colonray {
namespace {

namespace fs = std::filesystem;

std::string show(const glm::dvec3& v) { return concat("(", v.x, ", ", v.y, ", ", v.z, ")"); }

// An orthonormal, right-handed frame with mixed signs (a rotation about (1, -2, 2)).
glm::dmat3 oblique_frame() {
  const glm::dvec3 x = glm::normalize(glm::dvec3(0.9, 0.3, -0.2));
  const glm::dvec3 y = glm::normalize(glm::cross(glm::dvec3(0.1, -0.2, 1.0), x));
  return glm::dmat3(x, y, glm::cross(x, y));
}

VolumeGeometry fixture_geometry(glm::ivec3 dims = {20, 16, 12}) {
  VolumeGeometry g;
  g.dims = dims;
  g.spacing = {0.7, 0.8, 1.25};
  g.origin = {-120.5, 33.25, -610.0};
  g.direction = oblique_frame();
  return g;
}

// An off-centre sphere (iso -650 on a 4 mm radius), clamped to [-1000, 300] HU.
Volume sphere_volume(const VolumeGeometry& g) {
  Volume v(g, 0.0f);
  const glm::dvec3 centre = g.world_from_voxel({8.4, 6.9, 5.3});
  for (int k = 0; k < g.dims.z; ++k) {
    for (int j = 0; j < g.dims.y; ++j) {
      for (int i = 0; i < g.dims.x; ++i) {
        const double d = glm::length(g.world_from_voxel({i, j, k}) - centre);
        v.at(i, j, k) = static_cast<float>(std::clamp(-650.0 + 300.0 * (4.0 - d), -1000.0, 300.0));
      }
    }
  }
  return v;
}

// A field linear in world space: linear interpolation between slices reproduces it.
Volume linear_volume(const VolumeGeometry& g) {
  Volume v(g, 0.0f);
  for (int k = 0; k < g.dims.z; ++k) {
    for (int j = 0; j < g.dims.y; ++j) {
      for (int i = 0; i < g.dims.x; ++i) {
        const glm::dvec3 w = g.world_from_voxel({i, j, k});
        v.at(i, j, k) = static_cast<float>(-300.0 + 20.0 * (w.z + 610.0) + 3.0 * (w.x + 120.0));
      }
    }
  }
  return v;
}

// What the int16 series stores for `v` and reads back, in HU.
float quantized(float v, double slope, double intercept) {
  const double stored = std::clamp(std::round((v - intercept) / slope), -32768.0, 32767.0);
  return static_cast<float>(stored * slope + intercept);
}

std::string error_of(const fs::path& p, const VolumeReadOptions& o = {}) {
  try {
    read_volume(p, o);
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

bool contains(const std::string& text, const std::string& part) { return text.find(part) != std::string::npos; }

double max_nearest_distance(const IsoSurface& a, const IsoSurface& b) {
  double worst = 0.0;
  for (const glm::dvec3& p : a.positions) {
    double best = std::numeric_limits<double>::infinity();
    for (const glm::dvec3& q : b.positions) best = std::min(best, glm::length(p - q));
    worst = std::max(worst, best);
  }
  return worst;
}

// Every sample of `back` equals the sample of `expected` at the same world position.
void expect_same_world_samples(const Volume& expected, const Volume& back, float tolerance) {
  const VolumeGeometry& g = back.geometry();
  for (int k = 0; k < g.dims.z; ++k) {
    for (int j = 0; j < g.dims.y; ++j) {
      for (int i = 0; i < g.dims.x; ++i) {
        const glm::dvec3 w = g.world_from_voxel({i, j, k});
        const glm::dvec3 idx = expected.geometry().voxel_from_world(w);
        const glm::dvec3 rounded = glm::round(idx);
        ASSERT_LT(glm::length(idx - rounded), 1e-6) << "voxel " << i << "," << j << "," << k << " lands at index "
                                                    << show(idx) << " of the written volume";
        ASSERT_NEAR(back.at(i, j, k),
                    expected.at(static_cast<int>(rounded.x), static_cast<int>(rounded.y), static_cast<int>(rounded.z)),
                    tolerance)
            << "voxel " << i << "," << j << "," << k;
      }
    }
  }
}

TEST(Dicom, ShuffledFilesAreSortedByPositionNotByNameOrThickness) {
  TempDir dir;
  const Volume v = sphere_volume(fixture_geometry());
  DicomWriteOptions o;
  o.shuffle_file_names = true;
  o.shuffle_seed = 7;
  o.slice_thickness = 3.0;  // must not be taken as the slice spacing
  write_dicom_series(v, dir.path(), o);
  std::size_t files = 0;
  for ([[maybe_unused]] const auto& e : fs::directory_iterator(dir.path())) ++files;
  EXPECT_EQ(files, 12u);

  const Volume back = read_volume(dir.path());
  const VolumeGeometry& a = v.geometry();
  const VolumeGeometry& b = back.geometry();
  EXPECT_EQ(b.dims, a.dims);
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(b.spacing[i], a.spacing[i], 1e-6) << show(b.spacing);
    EXPECT_NEAR(b.origin[i], a.origin[i], 1e-6) << show(b.origin) << " vs " << show(a.origin);
    for (int j = 0; j < 3; ++j) EXPECT_NEAR(b.direction[i][j], a.direction[i][j], 1e-6) << i << "," << j;
  }
  for (std::size_t n = 0; n < v.size(); ++n) {
    ASSERT_EQ(back.samples()[n], quantized(v.samples()[n], 1.0, 0.0)) << "sample " << n;
  }
  // The surfaces of the written (quantized) volume and the read-back one coincide.
  Volume q = v;
  for (float& s : q.samples()) s = quantized(s, 1.0, 0.0);
  const IsoSurface s0 = marching_cubes(q, {});
  const IsoSurface s1 = marching_cubes(back, {});
  ASSERT_EQ(s0.vertex_count(), s1.vertex_count());
  ASSERT_GT(s0.vertex_count(), 100u);
  double worst = 0.0;
  for (std::size_t n = 0; n < s0.vertex_count(); ++n) worst = std::max(worst, glm::length(s0.positions[n] - s1.positions[n]));
  EXPECT_LT(worst, 1e-3);
}

TEST(Dicom, DecreasingPositionsAreFlippedSoZFollowsTheNormal) {
  TempDir dir;
  VolumeGeometry g = fixture_geometry();
  g.direction[2] = -g.direction[2];  // z index runs against x × y: positions decrease
  const Volume v = sphere_volume(g);
  write_dicom_series(v, dir.path());
  const Volume back = read_volume(dir.path());
  const VolumeGeometry& b = back.geometry();
  const glm::dvec3 normal = glm::cross(g.direction[0], g.direction[1]);
  EXPECT_LT(glm::length(b.direction[2] - normal), 1e-6) << show(b.direction[2]);
  // Index 0 of the read-back volume is the written volume's last slice.
  EXPECT_LT(glm::length(b.origin - g.world_from_voxel({0, 0, g.dims.z - 1})), 1e-6) << show(b.origin);
  for (int k = 0; k < g.dims.z; ++k) {
    ASSERT_EQ(back.at(5, 6, k), quantized(v.at(5, 6, g.dims.z - 1 - k), 1.0, 0.0)) << "slice " << k;
  }
  expect_same_world_samples(v, back, 0.5f);
  Volume q = v;
  for (float& s : q.samples()) s = quantized(s, 1.0, 0.0);
  const IsoSurface s0 = marching_cubes(q, {});
  const IsoSurface s1 = marching_cubes(back, {});
  ASSERT_EQ(s0.vertex_count(), s1.vertex_count());
  EXPECT_LT(max_nearest_distance(s0, s1), 1e-3);
  EXPECT_LT(max_nearest_distance(s1, s0), 1e-3);
}

TEST(Dicom, RescaleSlopeAndInterceptGiveHu) {
  TempDir dir;
  const Volume v = sphere_volume(fixture_geometry());
  DicomWriteOptions o;
  o.rescale_slope = 0.5;
  o.rescale_intercept = -1024.0;
  o.description = "half HU steps";
  write_dicom_series(v, dir.path(), o);
  const VolumeInfo info = read_volume_info(dir.path());
  EXPECT_EQ(info.format, VolumeFormat::kDicom);
  EXPECT_TRUE(info.has_volume);
  EXPECT_EQ(info.component_type, "int16");
  ASSERT_EQ(info.series.size(), 1u);
  EXPECT_EQ(info.series[0].description, "half HU steps");
  EXPECT_EQ(info.series[0].modality, "CT");
  EXPECT_EQ(info.series[0].files, 12u);
  EXPECT_EQ(info.series_uid, info.series[0].uid);
  EXPECT_EQ(info.min_value, -1000.0f);
  EXPECT_EQ(info.max_value, 300.0f);
  const Volume back = read_volume(dir.path());
  std::size_t half_steps = 0;
  for (std::size_t n = 0; n < v.size(); ++n) {
    const float expected = quantized(v.samples()[n], 0.5, -1024.0);
    ASSERT_EQ(back.samples()[n], expected) << "sample " << n << " written " << v.samples()[n];
    if (expected != std::round(expected)) ++half_steps;
  }
  EXPECT_GT(half_steps, 0u);  // the slope really is applied, not just 1
}

TEST(Dicom, OneFileNamesItsSeries) {
  TempDir dir;
  const Volume v = sphere_volume(fixture_geometry());
  write_dicom_series(v, dir.path());
  const Volume back = read_volume(dir.path() / "slice0003.dcm");
  EXPECT_EQ(back.dims(), v.dims());
}

TEST(Dicom, TwoSeriesInOneFolderAreListedAndNeverMixed) {
  TempDir dir;
  const Volume a = sphere_volume(fixture_geometry());
  Volume b = linear_volume(fixture_geometry({20, 16, 7}));
  DicomWriteOptions oa;
  oa.series_uid = "1.2.826.0.1.3680043.2.1143.1";
  oa.description = "sphere";
  DicomWriteOptions ob;
  ob.series_uid = "1.2.826.0.1.3680043.2.1143.2";
  ob.description = "ramp";
  ob.file_prefix = "ramp";
  write_dicom_series(a, dir.path(), oa);
  write_dicom_series(b, dir.path(), ob);

  const std::string msg = error_of(dir.path());
  EXPECT_TRUE(contains(msg, "2 DICOM series")) << msg;
  EXPECT_TRUE(contains(msg, oa.series_uid) && contains(msg, ob.series_uid)) << msg;
  EXPECT_TRUE(contains(msg, "\"sphere\"") && contains(msg, "\"ramp\"")) << msg;
  EXPECT_TRUE(contains(msg, "12 files") && contains(msg, "7 files") && contains(msg, "CT")) << msg;
  EXPECT_THROW(read_volume(dir.path()), InvalidInput);

  VolumeReadOptions pick;
  pick.series_uid = ob.series_uid;
  const Volume back = read_volume(dir.path(), pick);
  EXPECT_EQ(back.dims(), b.dims());
  pick.series_uid = "1.2.3";
  EXPECT_TRUE(contains(error_of(dir.path(), pick), "has no series 1.2.3")) << error_of(dir.path(), pick);

  const VolumeInfo info = read_volume_info(dir.path());  // lists, does not fail
  EXPECT_FALSE(info.has_volume);
  ASSERT_EQ(info.series.size(), 2u);
  EXPECT_EQ(info.series[0].uid, oa.series_uid);
  EXPECT_EQ(info.series[0].files, 12u);
  EXPECT_EQ(info.series[1].description, "ramp");
  EXPECT_EQ(info.series[1].files, 7u);
  EXPECT_EQ(list_dicom_series(dir.path()).size(), 2u);
}

TEST(Dicom, MissingSliceIsAnErrorNamingThePositionsOrIsResampled) {
  TempDir dir;
  const Volume v = linear_volume(fixture_geometry());
  DicomWriteOptions o;
  o.rescale_slope = 0.05;
  o.rescale_intercept = -1024.0;
  write_dicom_series(v, dir.path(), o);
  fs::remove(dir.path() / "slice0005.dcm");
  const std::string msg = error_of(dir.path());
  EXPECT_TRUE(contains(msg, "not evenly spaced")) << msg;
  EXPECT_TRUE(contains(msg, "gap 2.5 mm")) << msg;
  EXPECT_TRUE(contains(msg, "slice0004.dcm") && contains(msg, "slice0006.dcm")) << msg;
  EXPECT_THROW(read_volume(dir.path()), InvalidInput);

  VolumeReadOptions r;
  r.resample_uneven_slices = true;
  std::vector<std::string> warnings;
  r.warn = [&](const std::string& w) { warnings.push_back(w); };
  const Volume back = read_volume(dir.path(), r);
  ASSERT_EQ(warnings.size(), 1u);
  EXPECT_TRUE(contains(warnings[0], "resampled")) << warnings[0];
  EXPECT_EQ(back.dims(), v.dims());
  EXPECT_NEAR(back.geometry().spacing.z, 1.25, 1e-9);
  // The field is linear, so the interpolated slice 5 matches the written one.
  expect_same_world_samples(v, back, 0.06f);
}

TEST(Dicom, MovedSliceIsAnErrorOrIsResampled) {
  TempDir dir;
  TempDir other;
  const VolumeGeometry g = fixture_geometry();
  const Volume v = linear_volume(g);
  DicomWriteOptions o;
  o.series_uid = "1.2.826.0.1.3680043.2.1143.77";
  o.rescale_slope = 0.05;
  o.rescale_intercept = -1024.0;
  write_dicom_series(v, dir.path(), o);
  // The same series 0.4 mm further along the normal; its slice 7 replaces ours.
  VolumeGeometry shifted = g;
  shifted.origin += 0.4 * g.direction[2];
  write_dicom_series(linear_volume(shifted), other.path(), o);
  fs::copy_file(other.path() / "slice0007.dcm", dir.path() / "slice0007.dcm", fs::copy_options::overwrite_existing);

  const std::string msg = error_of(dir.path());
  EXPECT_TRUE(contains(msg, "not evenly spaced")) << msg;
  EXPECT_TRUE(contains(msg, "gap 1.65 mm") && contains(msg, "gap 0.85 mm")) << msg;
  EXPECT_TRUE(contains(msg, "slice0007.dcm")) << msg;

  VolumeReadOptions r;
  r.resample_uneven_slices = true;
  int warnings = 0;
  r.warn = [&](const std::string&) { ++warnings; };
  const Volume back = read_volume(dir.path(), r);
  EXPECT_EQ(warnings, 1);
  EXPECT_EQ(back.dims(), v.dims());
  expect_same_world_samples(v, back, 0.06f);
}

TEST(Dicom, SidewaysOffsetSliceIsRefused) {
  TempDir dir;
  TempDir other;
  const VolumeGeometry g = fixture_geometry();
  DicomWriteOptions o;
  o.series_uid = "1.2.826.0.1.3680043.2.1143.78";
  write_dicom_series(sphere_volume(g), dir.path(), o);
  VolumeGeometry tilted = g;
  tilted.origin += 2.0 * g.direction[0];
  write_dicom_series(sphere_volume(tilted), other.path(), o);
  fs::copy_file(other.path() / "slice0009.dcm", dir.path() / "slice0009.dcm", fs::copy_options::overwrite_existing);
  const std::string msg = error_of(dir.path());
  EXPECT_TRUE(contains(msg, "sideways") && contains(msg, "slice0009.dcm")) << msg;
}

TEST(Dicom, NonCtModalityWarnsAndStillReads) {
  TempDir dir;
  const Volume v = sphere_volume(fixture_geometry());
  DicomWriteOptions o;
  o.modality = "MR";
  write_dicom_series(v, dir.path(), o);
  VolumeReadOptions r;
  std::vector<std::string> warnings;
  r.warn = [&](const std::string& w) { warnings.push_back(w); };
  const Volume back = read_volume(dir.path(), r);
  EXPECT_EQ(back.dims(), v.dims());
  ASSERT_EQ(warnings.size(), 1u);
  EXPECT_TRUE(contains(warnings[0], "modality MR")) << warnings[0];
  EXPECT_EQ(list_dicom_series(dir.path())[0].modality, "MR");
}

TEST(Dicom, TruncatedSliceIsAnIoErrorNamingTheFile) {
  TempDir dir;
  const Volume v = sphere_volume(fixture_geometry());
  write_dicom_series(v, dir.path());
  const fs::path slice = dir.path() / "slice0004.dcm";
  const std::uintmax_t size = fs::file_size(slice);
  // Cut inside the pixel data: GDCM alone would read zeros.
  fs::resize_file(slice, size - 100);
  std::string msg = error_of(dir.path());
  EXPECT_TRUE(contains(msg, "slice0004.dcm") && contains(msg, "truncated")) << msg;
  EXPECT_THROW(read_volume(dir.path()), IoError);
  // Cut inside the header: GDCM alone would abort the process.
  for (std::uintmax_t keep : {std::uintmax_t{600}, std::uintmax_t{500}, std::uintmax_t{140}}) {
    fs::resize_file(slice, keep);
    msg = error_of(dir.path());
    EXPECT_TRUE(contains(msg, "slice0004.dcm") && contains(msg, "truncated")) << "kept " << keep << " bytes: " << msg;
  }
}

TEST(Dicom, FoldersWithoutImagesAreRefused) {
  TempDir dir;
  std::string msg = error_of(dir.path());
  EXPECT_TRUE(contains(msg, "no DICOM images")) << msg;
  std::ofstream(dir.path() / "notes.txt") << "not an image";
  std::ofstream(dir.path() / "short.dcm") << "DICM";
  fs::create_directory(dir.path() / "nested");
  msg = error_of(dir.path());
  EXPECT_TRUE(contains(msg, "no DICOM images") && contains(msg, "2 files") && contains(msg, "subfolders")) << msg;
  EXPECT_THROW(read_volume(dir.path()), IoError);
  msg = error_of(dir.path() / "short.dcm");
  EXPECT_TRUE(contains(msg, "not a DICOM file")) << msg;
}

TEST(Dicom, WriteRefusesWhatASeriesCannotHold) {
  TempDir dir;
  VolumeGeometry g = fixture_geometry({6, 5, 4});
  g.direction[2] = glm::normalize(g.direction[2] + 0.2 * g.direction[0]);  // sheared stack
  EXPECT_THROW(write_dicom_series(Volume(g, 0.0f), dir.path() / "a"), InvalidInput);
  Volume nan_volume(fixture_geometry({6, 5, 4}), 0.0f);
  nan_volume.at(1, 2, 3) = std::numeric_limits<float>::quiet_NaN();
  EXPECT_THROW(write_dicom_series(nan_volume, dir.path() / "b"), InvalidInput);
  DicomWriteOptions bad;
  bad.series_uid = "not-a-uid";
  EXPECT_THROW(write_dicom_series(Volume(fixture_geometry({6, 5, 4}), 0.0f), dir.path() / "c", bad), InvalidInput);
  EXPECT_TRUE(fs::is_empty(dir.path()));  // nothing partial, no temporary folders
  const fs::path blocker = dir.path() / "file";
  std::ofstream(blocker) << "x";
  EXPECT_THROW(write_dicom_series(Volume(fixture_geometry({6, 5, 4}), 0.0f), blocker), IoError);
  std::size_t entries = 0;
  for ([[maybe_unused]] const auto& e : fs::directory_iterator(dir.path())) ++entries;
  EXPECT_EQ(entries, 1u);
}

TEST(Dicom, UidsAreFreshAndValid) {
  const std::string a = new_dicom_uid();
  const std::string b = new_dicom_uid();
  EXPECT_NE(a, b);
  EXPECT_LE(a.size(), 64u);
  EXPECT_TRUE(std::all_of(a.begin(), a.end(), [](char c) { return std::isdigit(static_cast<unsigned char>(c)) || c == '.'; }))
      << a;
}

// Every prefix of a slice is refused with an IoError naming it: GDCM alone aborts the
// process on some of these and reads others as zeros.
TEST(Dicom, EveryPrefixOfASliceIsRefused) {
  TempDir dir;
  TempDir cut_dir;
  write_dicom_series(sphere_volume(fixture_geometry({5, 4, 1})), dir.path());
  const fs::path slice = dir.path() / "slice0000.dcm";
  std::ifstream in(slice, std::ios::binary);
  const std::string whole((std::istreambuf_iterator<char>(in)), {});
  ASSERT_GT(whole.size(), 300u);
  VolumeReadOptions quiet;
  quiet.warn = [](const std::string&) {};
  ASSERT_NO_THROW(read_volume(slice, quiet));
  const fs::path cut = cut_dir.path() / "slice0000.dcm";
  for (std::size_t keep = 132; keep < whole.size(); ++keep) {
    fs::remove(cut);  // a new file each time: truncating one makes ext4 flush it on close
    std::ofstream(cut, std::ios::binary) << whole.substr(0, keep);
    try {
      read_volume(cut_dir.path(), quiet);
      ADD_FAILURE() << "a slice cut to " << keep << " of " << whole.size() << " bytes was read";
    } catch (const IoError& e) {
      ASSERT_TRUE(contains(e.what(), "slice0000.dcm")) << keep << ": " << e.what();
    }
  }
}

}  // namespace
}  // namespace colonray
