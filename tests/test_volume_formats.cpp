// One volume through every format: geometry, samples and extracted surfaces must come
// back at the same world positions (surfaces within 1e-3 mm).
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <limits>
#include <numbers>
#include <string>

#include <glm/glm.hpp>
#include <gtest/gtest.h>

#include "meshing/marching_cubes.h"
#include "src/core/errors.h"
#include "src/io/volume_io.h"
#include "tests/temp_dir.h"

namespace colonray {
namespace {

namespace fs = std::filesystem;

// Rotation by `degrees` about `axis` (Rodrigues): every entry non-zero, some negative.
glm::dmat3 rotation(glm::dvec3 axis, double degrees) {
  axis = glm::normalize(axis);
  const double t = degrees * std::numbers::pi / 180.0;
  const double c = std::cos(t);
  const double s = std::sin(t);
  glm::dmat3 r;
  for (int col = 0; col < 3; ++col) {
    for (int row = 0; row < 3; ++row) {
      const double cross = (row == col) ? 0.0
                           : (row == (col + 1) % 3) ? axis[(col + 2) % 3]
                                                    : -axis[(col + 1) % 3];
      r[col][row] = (row == col ? c : 0.0) + s * cross + (1.0 - c) * axis[row] * axis[col];
    }
  }
  return r;
}

VolumeGeometry fixture_geometry() {
  VolumeGeometry g;
  g.dims = {28, 24, 18};
  g.spacing = {0.7, 0.8, 1.25};
  g.origin = {-31.7, 12.9, -402.35};
  g.direction = rotation({1.0, 2.0, 3.0}, 30.0);
  return g;
}

// An off-centre sphere of radius 6 mm (iso -650 HU on its surface), tissue inside.
Volume sphere_volume(const VolumeGeometry& g) {
  Volume v(g, 0.0f);
  const glm::dvec3 centre = g.world_from_voxel({11.3, 9.6, 7.2});
  for (int k = 0; k < g.dims.z; ++k) {
    for (int j = 0; j < g.dims.y; ++j) {
      for (int i = 0; i < g.dims.x; ++i) {
        const double d = glm::length(g.world_from_voxel({i, j, k}) - centre);
        v.at(i, j, k) = static_cast<float>(-650.0 + 120.0 * (6.0 - d));
      }
    }
  }
  return v;
}

struct Case {
  std::string file;
  double geometry_tolerance;  // mm, and for direction entries
};

std::string show(const glm::dvec3& v) { return concat("(", v.x, ", ", v.y, ", ", v.z, ")"); }

void expect_geometry_near(const VolumeGeometry& a, const VolumeGeometry& b, double tol, const std::string& what) {
  EXPECT_EQ(a.dims, b.dims) << what;
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(a.spacing[i], b.spacing[i], tol) << what << " spacing " << show(a.spacing) << " vs " << show(b.spacing);
    EXPECT_NEAR(a.origin[i], b.origin[i], tol) << what << " origin " << show(a.origin) << " vs " << show(b.origin);
    for (int j = 0; j < 3; ++j) {
      EXPECT_NEAR(a.direction[i][j], b.direction[i][j], tol) << what << " direction column " << i << " row " << j;
    }
  }
}

// Largest distance between vertices of two surfaces with the same vertex order.
double max_vertex_distance(const IsoSurface& a, const IsoSurface& b) {
  if (a.vertex_count() != b.vertex_count()) return std::numeric_limits<double>::infinity();
  double worst = 0.0;
  for (std::size_t n = 0; n < a.vertex_count(); ++n) worst = std::max(worst, glm::length(a.positions[n] - b.positions[n]));
  return worst;
}

class VolumeFormats : public ::testing::TestWithParam<Case> {};

TEST_P(VolumeFormats, Float32RoundTripKeepsGeometrySamplesAndSurface) {
  const Case& c = GetParam();
  TempDir dir;
  const Volume original = sphere_volume(fixture_geometry());
  const fs::path path = dir.path() / c.file;
  write_volume(original, path);
  const Volume back = read_volume(path);

  expect_geometry_near(original.geometry(), back.geometry(), c.geometry_tolerance, c.file);
  ASSERT_EQ(original.size(), back.size()) << c.file;
  for (std::size_t n = 0; n < original.size(); ++n) {
    ASSERT_EQ(original.samples()[n], back.samples()[n]) << c.file << " sample " << n;  // float32: bit-exact
  }
  // What a format round trip must keep: the surfaces land at the same world positions.
  const IsoSurface s0 = marching_cubes(original, {});
  const IsoSurface s1 = marching_cubes(back, {});
  ASSERT_GT(s0.vertex_count(), 500u);
  EXPECT_LT(max_vertex_distance(s0, s1), 1e-3) << c.file << ": " << s0.vertex_count() << " vs " << s1.vertex_count()
                                                << " vertices";
  // A landmark: the sphere centre's world position from the read-back geometry.
  const glm::dvec3 centre0 = original.geometry().world_from_voxel({11.3, 9.6, 7.2});
  const glm::dvec3 centre1 = back.geometry().world_from_voxel({11.3, 9.6, 7.2});
  EXPECT_LT(glm::length(centre0 - centre1), 1e-3) << c.file << " " << show(centre0) << " vs " << show(centre1);
}

TEST_P(VolumeFormats, Int16IsRoundedAndClamped) {
  const Case& c = GetParam();
  TempDir dir;
  VolumeGeometry g = fixture_geometry();
  g.dims = {4, 2, 2};
  Volume v(g, 0.0f);
  const float values[] = {-1000.4f, 40.6f, 1e6f, -1e6f, -0.5f, 0.49f, 2.5f, -650.0f};
  for (std::size_t n = 0; n < v.size(); ++n) v.samples()[n] = values[n % 8];
  const fs::path path = dir.path() / c.file;
  write_volume(v, path, {SampleType::kInt16});
  const VolumeInfo info = read_volume_info(path);
  EXPECT_EQ(info.component_type, "int16") << c.file;
  const Volume back = read_volume(path);
  for (std::size_t n = 0; n < v.size(); ++n) {
    const double expected = std::clamp(std::round(static_cast<double>(values[n % 8])), -32768.0, 32767.0);
    EXPECT_EQ(back.samples()[n], static_cast<float>(expected)) << c.file << " sample " << n << " written "
                                                              << values[n % 8];
  }
  EXPECT_EQ(info.min_value, -32768.0f);
  EXPECT_EQ(info.max_value, 32767.0f);
}

INSTANTIATE_TEST_SUITE_P(AllFormats, VolumeFormats,
                         ::testing::Values(Case{"v.json", 0.0}, Case{"v.mha", 1e-9}, Case{"v.mhd", 1e-9},
                                           Case{"v.nrrd", 1e-9}, Case{"v.nhdr", 1e-9},
                                           // NIfTI keeps origin, spacing and quaternion as float32.
                                           Case{"v.nii", 1e-5}, Case{"v.nii.gz", 1e-5}),
                         [](const ::testing::TestParamInfo<Case>& param) {
                           std::string name = param.param.file.substr(2);
                           std::replace(name.begin(), name.end(), '.', '_');
                           return name;
                         });

TEST(VolumeFormats, CompressedNrrdAndMetaImageRoundTrip) {
  TempDir dir;
  const Volume original = sphere_volume(fixture_geometry());
  for (const char* file : {"c.nrrd", "c.nhdr", "c.mha", "c.mhd"}) {
    const fs::path path = dir.path() / file;
    VolumeWriteOptions options;
    options.compress = true;
    write_volume(original, path, options);
    const Volume back = read_volume(path);
    expect_geometry_near(original.geometry(), back.geometry(), 1e-9, file);
    for (std::size_t n = 0; n < original.size(); ++n) ASSERT_EQ(original.samples()[n], back.samples()[n]) << file << " " << n;
  }
  // The detached data files really are compressed (the sphere compresses well).
  EXPECT_TRUE(fs::exists(dir.path() / "c.zraw"));
  EXPECT_TRUE(fs::exists(dir.path() / "c.raw.gz"));
  EXPECT_LT(fs::file_size(dir.path() / "c.zraw"), original.size() * sizeof(float));
}

// Axes flipped in the affine: a direction matrix with negative entries (a reflection
// and a permutation). The landmark voxel must stay at its world position.
TEST(VolumeFormats, NiftiWithFlippedAxesKeepsTheLandmarkInPlace) {
  TempDir dir;
  VolumeGeometry g;
  g.dims = {12, 10, 8};
  g.spacing = {0.7, 0.8, 1.25};
  g.origin = {40.0, -25.5, 80.25};
  // x index runs to -y (anterior), y index to -x (right), z index to -z (inferior).
  g.direction = glm::dmat3(glm::dvec3(0, -1, 0), glm::dvec3(-1, 0, 0), glm::dvec3(0, 0, -1));
  Volume v(g, -1000.0f);
  const glm::ivec3 landmark(3, 7, 5);
  v.at(landmark.x, landmark.y, landmark.z) = 2000.0f;
  v.at(0, 0, 0) = 500.0f;  // and the origin voxel
  const glm::dvec3 landmark_world = g.world_from_voxel(glm::dvec3(landmark));
  for (const char* file : {"flip.nii", "flip.nii.gz"}) {
    const fs::path path = dir.path() / file;
    write_volume(v, path);
    const Volume back = read_volume(path);
    const VolumeGeometry& b = back.geometry();
    // Find the landmark in the read-back grid by value, wherever ITK put it.
    const auto it = std::max_element(back.samples().begin(), back.samples().end());
    const std::size_t n = static_cast<std::size_t>(it - back.samples().begin());
    const glm::ivec3 found(static_cast<int>(n % static_cast<std::size_t>(b.dims.x)),
                           static_cast<int>((n / static_cast<std::size_t>(b.dims.x)) % static_cast<std::size_t>(b.dims.y)),
                           static_cast<int>(n / (static_cast<std::size_t>(b.dims.x) * static_cast<std::size_t>(b.dims.y))));
    const glm::dvec3 found_world = b.world_from_voxel(glm::dvec3(found));
    EXPECT_LT(glm::length(found_world - landmark_world), 1e-4)
        << file << ": landmark written at " << show(landmark_world) << ", read at " << show(found_world);
    EXPECT_EQ(found, landmark) << file << ": ITK keeps the voxel order";
    EXPECT_LT(glm::length(b.world_from_voxel({0, 0, 0}) - g.origin), 1e-4) << file;
    EXPECT_EQ(back.at(0, 0, 0), 500.0f) << file;
    for (int c = 0; c < 3; ++c) {
      for (int r = 0; r < 3; ++r) EXPECT_NEAR(b.direction[c][r], g.direction[c][r], 1e-6) << file << " " << c << "," << r;
    }
  }
}

TEST(VolumeFormats, NiftiRefusesADirectionItCannotStore) {
  TempDir dir;
  VolumeGeometry g = fixture_geometry();
  g.dims = {4, 4, 4};
  g.direction[2] = glm::normalize(glm::dvec3(0.3, 0.0, 1.0));  // sheared z axis
  const Volume v(g, 0.0f);
  try {
    write_volume(v, dir.path() / "s.nii");
    FAIL() << "a sheared direction matrix was written to NIfTI";
  } catch (const InvalidInput& e) {
    EXPECT_NE(std::string(e.what()).find("orthonormal"), std::string::npos) << e.what();
  }
  EXPECT_TRUE(fs::is_empty(dir.path()));
  // NRRD and MetaImage keep any direction matrix.
  for (const char* file : {"s.nrrd", "s.mha"}) {
    write_volume(v, dir.path() / file);
    expect_geometry_near(v.geometry(), read_volume(dir.path() / file).geometry(), 1e-9, file);
  }
}

TEST(VolumeFormats, InfoDescribesEachFormat) {
  TempDir dir;
  const Volume original = sphere_volume(fixture_geometry());
  const auto [lo, hi] = original.value_range();
  const struct {
    const char* file;
    VolumeFormat format;
  } cases[] = {{"i.nii.gz", VolumeFormat::kNifti}, {"i.nrrd", VolumeFormat::kNrrd},
               {"i.mhd", VolumeFormat::kMetaImage}, {"i.json", VolumeFormat::kRaw}};
  for (const auto& c : cases) {
    write_volume(original, dir.path() / c.file);
    const VolumeInfo info = read_volume_info(dir.path() / c.file);
    EXPECT_EQ(info.format, c.format) << c.file;
    EXPECT_TRUE(info.has_volume) << c.file;
    EXPECT_EQ(info.component_type, "float32") << c.file;
    EXPECT_EQ(info.geometry.dims, original.dims()) << c.file;
    EXPECT_EQ(info.min_value, lo) << c.file;
    EXPECT_EQ(info.max_value, hi) << c.file;
    EXPECT_TRUE(info.series.empty()) << c.file;
  }
  EXPECT_EQ(to_string(VolumeFormat::kMetaImage), "MetaImage");
  EXPECT_EQ(volume_format_of("a/b.NII.GZ"), VolumeFormat::kNifti);
  EXPECT_EQ(volume_format_of(dir.path()), VolumeFormat::kDicom);
  EXPECT_THROW(volume_format_of("a/b.vtk"), InvalidInput);
}

// Writing over an existing detached-header volume leaves a consistent pair, and no
// temporary folder survives.
TEST(VolumeFormats, OverwritingDetachedFormatsStaysConsistent) {
  TempDir dir;
  VolumeGeometry small = fixture_geometry();
  small.dims = {5, 4, 3};
  Volume a(small, 1.0f);
  Volume b = sphere_volume(fixture_geometry());
  for (const char* file : {"o.mhd", "o.nhdr"}) {
    write_volume(a, dir.path() / file);
    write_volume(b, dir.path() / file);
    const Volume back = read_volume(dir.path() / file);
    EXPECT_EQ(back.dims(), b.dims()) << file;
    EXPECT_EQ(back.samples()[100], b.samples()[100]) << file;
  }
  for (const auto& entry : fs::directory_iterator(dir.path())) {
    EXPECT_EQ(entry.path().filename().string().find(".partial-"), std::string::npos) << entry.path();
  }
}

}  // namespace
}  // namespace colonray
