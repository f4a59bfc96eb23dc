// End-to-end tests of `colonray candidates` and `colonray evaluate`, and of the
// lesion scene keys through `colonray mesh` and `colonray render`.
#include <sys/wait.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

#include <gtest/gtest.h>
#include "tests/cli_runner.h"
#include <nlohmann/json.hpp>

#include "features/candidates.h"
#include "features/evaluation.h"
#include "meshing/mesh_export.h"
#include "src/io/image_io.h"
#include "src/core/errors.h"
#include "tests/temp_dir.h"
#include "src/io/candidates_json.h"
#include "src/io/evaluation_json.h"

namespace colonray {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

using Result = CliResult;

// Runs `colonray <args>` in `dir` through the shell.
Result run(const std::string& args, const fs::path& dir) { return run_colonray(args, dir); }

bool contains(const std::string& text, const std::string& part) { return text.find(part) != std::string::npos; }

json read_json(const fs::path& p) {
  std::ifstream in(p);
  return json::parse(in);
}

std::size_t entries(const fs::path& dir) {
  std::size_t n = 0;
  for ([[maybe_unused]] const auto& e : fs::directory_iterator(dir)) ++n;
  return n;
}

// One small phantom with its truth per test binary run (the phantom takes about a second).
class LesionCli : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new TempDir();
    const Result r = run("-q phantom --size small --seed 1 -o ph.nii.gz --truth truth.json", dir_->path());
    ASSERT_EQ(r.exit_code, 0) << r.output;
    std::ofstream(dir_->path() / "s.toml") << R"([volume]
path = "ph.nii.gz"
[camera]
position = [0.0, 0.0, -25.0]
look_at = [0.0, 0.0, 20.0]
width = 32
height = 24
[output]
image = "out/x.png"
)";
  }
  static void TearDownTestSuite() {
    delete dir_;
    dir_ = nullptr;
  }
  static const fs::path& dir() { return dir_->path(); }
  static TempDir* dir_;
};
TempDir* LesionCli::dir_ = nullptr;

TEST_F(LesionCli, CandidatesOfAVolumeFileFindTheContrastCoveredFlatLesion) {
  const Result r = run("candidates ph.nii.gz -o c.json", dir());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_TRUE(contains(r.output, "wrote c.json (")) << r.output;
  EXPECT_TRUE(contains(r.output, "timing summary")) << r.output;
  EXPECT_TRUE(contains(r.output, "contrast clusters")) << r.output;
  const json doc = read_json(dir() / "c.json");
  ASSERT_TRUE(doc.contains("candidates"));
  ASSERT_FALSE(doc["candidates"].empty());
  for (const json& c : doc["candidates"]) {
    for (const char* key : {"kind", "center", "size_voxels", "size_mm3", "peak_hu", "score"}) {
      EXPECT_TRUE(c.contains(key)) << key << " in " << c.dump();
    }
    EXPECT_EQ(c["center"].size(), 3u);
    EXPECT_GT(c["size_mm3"].get<double>(), 0.0);
    EXPECT_GT(c["peak_hu"].get<double>(), 100.0) << "clusters are over 100 HU";
  }
  // Every contrast-covered flat lesion of the truth lies within 10 mm of a candidate of
  // each kind.
  const std::vector<Candidate> candidates = read_candidates_json(dir() / "c.json");
  const EvaluationTruth truth = read_evaluation_truth_json(dir() / "truth.json");
  const EvaluationResult e = evaluate(candidates, truth, 10.0);
  for (const CandidateKind kind : kCandidateKinds) {
    const DetectorEvaluation& d = e.detector(kind);
    ASSERT_GT(d.contrast_flat.lesions, 0u);
    EXPECT_EQ(d.contrast_flat.found, d.contrast_flat.lesions) << candidate_kind_name(kind);
  }
}

TEST_F(LesionCli, KindFilterAndSceneInputWithOverrides) {
  Result r = run("-q candidates s.toml -o e.json --kind contrast-elevated --set lesions.min_score=0.5", dir());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_FALSE(contains(r.output, "timing summary")) << "-q silences it";
  const json elevated = read_json(dir() / "e.json");  // named: a range-for would not keep a temporary alive
  for (const json& c : elevated["candidates"]) EXPECT_EQ(c["kind"], "contrast-elevated");
  // A size window nothing fits: no cluster, no candidate, still a valid file.
  r = run("-q candidates s.toml -o none.json --set lesions.cluster_min_volume=1e6 --set lesions.cluster_max_volume=2e6 --set lesions.cluster_ceiling=3e6",
          dir());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_TRUE(read_json(dir() / "none.json")["candidates"].empty());
}

TEST_F(LesionCli, EvaluatePrintsTheTableAndWritesJson) {
  ASSERT_EQ(run("-q candidates ph.nii.gz -o all.json", dir()).exit_code, 0);
  Result r = run("evaluate all.json truth.json --json ev.json", dir());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_TRUE(contains(r.output, "| contrast-cluster |")) << r.output;
  EXPECT_TRUE(contains(r.output, "| contrast-elevated |")) << r.output;
  EXPECT_TRUE(contains(r.output, "match radius 10 mm")) << r.output;
  const json ev = read_json(dir() / "ev.json");
  EXPECT_EQ(ev["match_radius_mm"], 10.0);
  ASSERT_EQ(ev["detectors"].size(), 2u);
  for (const json& d : ev["detectors"]) {
    EXPECT_EQ(d["sensitivity"]["contrast_flat"]["sensitivity"], 1.0) << d.dump();
  }
  // One kind only, another radius.
  r = run("-q evaluate all.json truth.json --kind contrast-cluster --match-radius 4 --json ev4.json", dir());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_FALSE(contains(r.output, "| contrast-elevated |")) << r.output;
  const json ev4 = read_json(dir() / "ev4.json");
  EXPECT_EQ(ev4["match_radius_mm"], 4.0);
  ASSERT_EQ(ev4["detectors"].size(), 1u);
  EXPECT_EQ(ev4["detectors"][0]["kind"], "contrast-cluster");
}

TEST_F(LesionCli, BadInputNamesTheFileAndFieldAndWritesNothing) {
  TempDir bad;
  const fs::path c = dir() / "all2.json";
  ASSERT_EQ(run("-q candidates ph.nii.gz -o all2.json", dir()).exit_code, 0);
  fs::copy_file(c, bad.path() / "good.json");
  fs::copy_file(dir() / "truth.json", bad.path() / "truth.json");
  fs::copy_file(dir() / "ph.nii.gz", bad.path() / "ph.nii.gz");
  // Missing input.
  Result r = run("candidates missing.nii.gz -o out.json", bad.path());
  EXPECT_NE(r.exit_code, 0);
  EXPECT_TRUE(contains(r.output, "missing.nii.gz")) << r.output;
  // Unknown kind, bad radius.
  r = run("candidates ph.nii.gz -o out.json --kind polyp", bad.path());
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_TRUE(contains(r.output, "--kind polyp")) << r.output;
  r = run("evaluate good.json truth.json --match-radius -1", bad.path());
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_TRUE(contains(r.output, "--match-radius")) << r.output;
  // A bad [lesions] value names the override.
  r = run("candidates ph.nii.gz -o out.json --set lesions.filter_size=4", bad.path());
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_TRUE(contains(r.output, "lesions.filter_size")) << r.output;
  // Not JSON, wrong fields.
  std::ofstream(bad.path() / "broken.json") << "{\"candidates\": [";
  r = run("evaluate broken.json truth.json", bad.path());
  EXPECT_NE(r.exit_code, 0);
  EXPECT_TRUE(contains(r.output, "broken.json")) << r.output;
  json doc = read_json(bad.path() / "good.json");
  doc["candidates"][0].erase("center");
  std::ofstream(bad.path() / "nocenter.json") << doc.dump();
  r = run("evaluate nocenter.json truth.json", bad.path());
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_TRUE(contains(r.output, "nocenter.json")) << r.output;
  EXPECT_TRUE(contains(r.output, "candidates[0].center")) << r.output;
  json truth = read_json(bad.path() / "truth.json");
  truth["lesions"][0]["center"] = "here";
  std::ofstream(bad.path() / "badtruth.json") << truth.dump();
  r = run("evaluate good.json badtruth.json --json never.json", bad.path());
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_TRUE(contains(r.output, "badtruth.json")) << r.output;
  EXPECT_TRUE(contains(r.output, "lesions[0].center")) << r.output;
  r = run("evaluate good.json missing_truth.json", bad.path());
  EXPECT_NE(r.exit_code, 0);
  EXPECT_TRUE(contains(r.output, "missing_truth.json")) << r.output;
  EXPECT_FALSE(fs::exists(bad.path() / "out.json"));
  EXPECT_FALSE(fs::exists(bad.path() / "never.json"));
  // Only the inputs made here remain: no partial output, no temporary file.
  EXPECT_EQ(entries(bad.path()), 6u);
}

TEST_F(LesionCli, MeshExportsDisplacementAndContrastOfTheDilatedSurface) {
  Result r = run("-q mesh s.toml -o d.vtp --attributes displacement,contrast,contrast_peak_hu "
                 "--set surface.source=dilated_clusters",
                 dir());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  std::ifstream vtp(dir() / "d.vtp");
  const std::string text((std::istreambuf_iterator<char>(vtp)), std::istreambuf_iterator<char>());
  for (const char* name : {"displacement", "contrast", "contrast_peak_hu"}) {
    EXPECT_TRUE(contains(text, concat("Name=\"", name, "\""))) << name;
  }
  r = run("-q mesh s.toml -o d.ply --attributes displacement --quality displacement --set surface.source=dilated_lesions",
          dir());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const SurfaceMesh mesh = read_mesh(dir() / "d.ply");
  EXPECT_GT(mesh.n_vertices(), 1000u);
  // wall_thickness: the shader's probe per vertex; the phantom's wall is 3 mm (plus its
  // blurred edges, minus where folds and lesions thicken it or the probe runs along them).
  r = run("-q mesh s.toml -o t.vtp --attributes wall_thickness", dir());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  std::ifstream t(dir() / "t.vtp");
  const std::string thickness((std::istreambuf_iterator<char>(t)), std::istreambuf_iterator<char>());
  EXPECT_TRUE(contains(thickness, "Name=\"wall_thickness\"")) << "exported";
}

TEST_F(LesionCli, RenderWithDilationColouringOnBothPaths) {
  for (const char* path : {"mesh", "implicit"}) {
    const Result r = run(concat("-q render s.toml -o out/", path, ".png --path ", path,
                                " --set shading.model=dilation --set surface.source=dilated_lesions"),
                         dir());
    ASSERT_EQ(r.exit_code, 0) << r.output;
    EXPECT_TRUE(fs::exists(dir() / concat("out/", path, ".png")));
    EXPECT_TRUE(contains(r.output, concat("legend out/", path, ".legend.png: displacement (mm), ticks 0 mm"))) << r.output;
    const Image legend = read_image(dir() / concat("out/", path, ".legend.png"));
    EXPECT_EQ(legend.width, 512 + 2 * 32);
    EXPECT_EQ(legend.height, 28 + 42 + 24);
  }
  const Result r = run("render s.toml --set shading.model=viewforum --set shading.dilation_max=3", dir());
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_TRUE(contains(r.output, "shading.dilation_max")) << r.output;
}

}  // namespace
}  // namespace colonray
