// Writes the seed corpora of the fuzz targets with colonray's own writers:
//   fuzz_seeds OUT      → OUT/<target>/<name> for every target of fuzz_input.h
// scripts/fuzz adds the scene files, the third-party files (pydicom, nibabel) and the
// stored regression inputs beside these. Small on purpose: libFuzzer mutates small
// inputs faster, and every seed must load within the targets' memory limit.
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <string>

#include <glm/glm.hpp>

#include "features/candidates.h"
#include "meshing/marching_cubes.h"
#include "meshing/mesh_export.h"
#include "meshing/surface_mesh.h"
#include "src/core/image_view.h"
#include "src/io/image_io.h"
#include "features/centerline.h"
#include "src/core/errors.h"
#include "src/io/dicom_series.h"
#include "src/io/volume_io.h"
#include "src/phantom/phantom_truth.h"
#include "src/io/candidates_json.h"
#include "src/io/centerline_json.h"

namespace fs = std::filesystem;
using namespace colonray;

namespace {

// A 6 x 5 x 4 volume with an oblique frame and a gradient of values.
Volume seed_volume() {
  VolumeGeometry g;
  g.dims = {6, 5, 4};
  g.spacing = {0.7, 0.8, 1.25};
  g.origin = {-120.5, 33.25, -610.0};
  const glm::dvec3 x = glm::normalize(glm::dvec3(0.9, 0.3, -0.2));
  const glm::dvec3 y = glm::normalize(glm::cross(glm::dvec3(0.1, -0.2, 1.0), x));
  g.direction = glm::dmat3(x, y, glm::cross(x, y));
  Volume v(g, 0.0f);
  for (std::size_t n = 0; n < v.size(); ++n) v.samples()[n] = -1000.0f + 37.0f * static_cast<float>(n);
  return v;
}

void copy_named(const fs::path& from, const fs::path& to) {
  std::error_code ec;
  fs::create_directories(to.parent_path(), ec);
  fs::copy_file(from, to, fs::copy_options::overwrite_existing);
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::cerr << "usage: fuzz_seeds OUT_FOLDER\n";
    return 2;
  }
  const fs::path out = argv[1];
  try {
    const fs::path work = out / ".work";
    fs::remove_all(work);
    fs::create_directories(work);
    const Volume v = seed_volume();

    // Volumes in every sample type and encoding each format writes.
    int n = 0;
    for (const SampleType type : {SampleType::kInt16, SampleType::kUInt8, SampleType::kFloat32, SampleType::kFloat64}) {
      for (const bool compress : {false, true}) {
        VolumeWriteOptions o;
        o.type = type;
        o.compress = compress;
        const std::string stem = concat("v", n++, "_", to_string(type), compress ? "_z" : "");
        if (!compress) {
          write_volume(v, work / (stem + ".nii"), o);
          copy_named(work / (stem + ".nii"), out / "nifti" / (stem + ".nii"));
        }
        write_volume(v, work / (stem + ".nrrd"), o);
        copy_named(work / (stem + ".nrrd"), out / "nrrd" / (stem + ".nrrd"));
        write_volume(v, work / (stem + ".mha"), o);
        copy_named(work / (stem + ".mha"), out / "metaimage" / (stem + ".mha"));
      }
    }

    // Raw sidecars naming "volume.raw", each describing the 960 bytes of samples the raw
    // target provides under that name (volume_targets.cpp): 120 float64, 240 float32,
    // 480 int16 or 960 uint8 voxels.
    int width = 6;
    for (const SampleType type : {SampleType::kFloat64, SampleType::kFloat32, SampleType::kInt16, SampleType::kUInt8}) {
      VolumeGeometry g = v.geometry();
      g.dims.x = width;
      width *= 2;
      const fs::path folder = work / concat("raw_", to_string(type));
      fs::create_directories(folder);
      VolumeWriteOptions o;
      o.type = type;
      write_volume(Volume(g, 12.5f), folder / "volume.json", o);
      copy_named(folder / "volume.json", out / "raw" / concat(to_string(type), ".json"));
    }

    // DICOM slices (Explicit VR Little Endian, int16, rescaled).
    DicomWriteOptions d;
    d.rescale_slope = 0.5;
    d.rescale_intercept = -1024.0;
    write_dicom_series(v, work / "dicom", d);
    for (const fs::directory_entry& e : fs::directory_iterator(work / "dicom")) {
      copy_named(e.path(), out / "dicom" / e.path().filename());
    }

    // Candidates of both kinds, one without features.
    std::vector<Candidate> candidates(2);
    candidates[0].kind = CandidateKind::kContrastCluster;
    candidates[0].cluster = 3;
    candidates[0].center = {-10.5, 20.25, -300.0};
    candidates[0].voxels = 42;
    candidates[0].volume_mm3 = 29.4;
    candidates[0].peak_hu = 412.0;
    candidates[0].score = 0.75;
    candidates[1] = candidates[0];
    candidates[1].kind = CandidateKind::kContrastElevated;
    candidates[1].score = 0.5;
    write_candidates_json(candidates, out / "candidates" / "two.json");

    // A centerline of three points.
    Centerline c;
    for (int i = 0; i < 3; ++i) {
      CenterlineNode node;
      node.position = {1.0 * i, 2.0, -300.0 + 5.0 * i};
      node.radius_mm = 12.0 - i;
      node.arc_length_mm = std::sqrt(26.0) * i;
      c.points.push_back(node);
    }
    write_centerline_json(c, out / "centerline" / "three.json");

    // Ground truth as `colonray phantom --truth` writes it (the lesions and distractors
    // are what `evaluate` reads).
    PhantomTruth truth;
    truth.geometry = v.geometry();
    LesionTruth lesion;
    lesion.id = "hero";
    lesion.kind = LesionKind::kFlat;
    lesion.center = {-10.0, 20.0, -300.0};
    lesion.normal = {0.0, 1.0, 0.0};
    lesion.diameter_mm = 8.0;
    lesion.height_mm = 3.0;
    lesion.contrast = true;
    truth.lesions.push_back(lesion);
    DistractorTruth pool;
    pool.id = "pool0";
    pool.center = {5.0, 30.0, -320.0};
    truth.distractors.push_back(pool);
    fs::create_directories(out / "truth");
    std::ofstream(out / "truth" / "truth.json") << truth_to_json(truth).dump(2) << '\n';

    // Meshes as `colonray mesh` writes them: a small marching-cubes blob, ASCII and
    // binary, with a float and an int attribute.
    {
      VolumeGeometry g;
      g.dims = {5, 5, 5};
      g.spacing = {0.7, 0.7, 1.0};
      g.origin = {-12.0, 40.5, -300.25};
      Volume blob(g, -1000.0f);
      blob.at(2, 2, 2) = 0.0f;
      blob.at(2, 3, 2) = -300.0f;
      SurfaceMesh m = to_surface_mesh(marching_cubes(blob, MarchingCubesOptions{}));
      const auto ao = ensure_vertex_property<float>(m, vertex_property::kAmbientOcclusion);
      const auto contrast = ensure_vertex_property<int>(m, vertex_property::kContrast);
      for (const auto vh : m.vertices()) {
        m.property(ao, vh) = 0.25f * static_cast<float>(vh.idx() % 5);
        m.property(contrast, vh) = vh.idx() % 3;
      }
      MeshExportOptions o;
      o.attributes = {vertex_property::kAmbientOcclusion, vertex_property::kContrast};
      for (const bool ascii : {false, true}) {
        o.ascii = ascii;
        write_mesh(m, out / "mesh" / (ascii ? "blob_ascii.ply" : "blob_binary.ply"), o);
      }
      write_mesh(m, out / "mesh" / "blob_plain.ply");
    }

    // Images as `colonray render` writes them: the 8-bit sRGB PNG, the grey AO image, the
    // AOV EXR (float channels, zip), and the colour image as EXR.
    {
      const int w = 8, h = 6;
      std::vector<glm::vec3> rgb(static_cast<std::size_t>(w * h));
      std::vector<float> depth(rgb.size()), nx(rgb.size()), grey(rgb.size());
      for (std::size_t i = 0; i < rgb.size(); ++i) {
        const float t = static_cast<float>(i) / static_cast<float>(rgb.size());
        rgb[i] = {t, 1.0f - t, 0.5f * t};
        depth[i] = i % 7 == 0 ? INFINITY : 10.0f + 3.0f * t;
        nx[i] = 2.0f * t - 1.0f;
        grey[i] = t;
      }
      write_color_image(out / "png" / "color.png", w, h, rgb);
      write_gray_image(out / "png" / "ao.png", w, h, grey);
      write_color_image(out / "exr" / "color.exr", w, h, rgb);
      write_aov_exr(out / "exr" / "aovs.exr", ChannelsView{w, h, {{"depth", depth}, {"normal.x", nx}}});
    }

    fs::remove_all(work);
  } catch (const std::exception& e) {
    std::cerr << "fuzz_seeds: " << e.what() << '\n';
    return 1;
  }
  return 0;
}
