// colonray compare and sweeps on an analytic scene: an air ball in tissue seen from its
// centre (every ray hits at depth R), written to a volume file the scene reads.
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <regex>
#include <set>
#include <sstream>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "src/core/errors.h"
#include "src/io/volume_io.h"
#include "src/pipeline/compare.h"
#include "src/pipeline/experiment.h"
#include "src/pipeline/pipeline.h"
#include "tests/ball_scene.h"
#include "tests/csv_rows.h"
#include "tests/temp_dir.h"

namespace colonray {
namespace {

namespace fs = std::filesystem;

struct BallFixture {
  TempDir dir;
  fs::path volume = write_ball(dir.path());
  std::string text = ball_scene(volume);
  Timings timings;
  CompareSession session{[this](const std::vector<std::string>& sets) {
                           return parse_scene(text, "ball.toml", dir.path(), sets);
                         },
                         timings};
};

// A sweep of one key as an experiment without the disk cache.
ExperimentResult sweep(CompareSession& session, const std::string& argument) {
  ExperimentOptions o;
  o.sweeps = {parse_sweep(argument)};
  return run_experiment(session, o);
}

bool finite(const ErrorStats& s) { return std::isfinite(s.rms) && std::isfinite(s.p99) && std::isfinite(s.max); }

// The marching-cubes bound for this ball: a triangle spans at most a cell diagonal
// (√3 h) and its plane lies within (√3 h)²/(8R) = 0.031 mm of a sphere of radius R it
// is inscribed in; the edge vertices sit on the trilinear surface to the accuracy of
// linear interpolation of |p − c| along an edge, h²/(8R) = 0.010 mm. Rays from the centre
// meet the wall head-on, so depth errors equal surface distances: 0.05 mm = 0.05 voxel.
constexpr double kMarchingCubesBoundVox = 0.05;

TEST(Compare, AnalyticBallGivesFiniteMetricsWithinTheMarchingCubesBound) {
  BallFixture f;
  const CompareResult r = f.session.compare();
  const GeometryErrorMetrics& g = r.metrics.geometry;
  EXPECT_EQ(g.pixels, 40u * 32u);
  EXPECT_EQ(g.both_hit, g.pixels) << "every ray from the centre hits the wall on both paths";
  EXPECT_EQ(g.mismatch_fraction, 0.0);
  EXPECT_DOUBLE_EQ(r.metrics.voxel_mm, kSpacing);
  ASSERT_TRUE(finite(g.depth_mm) && finite(g.depth_vox) && finite(g.normal_deg));
  EXPECT_LT(g.depth_vox.max, kMarchingCubesBoundVox);
  // The depth RMS recomputed here from the two films (rms <= max, asserted before, holds
  // by construction): a plausible bug is a metric over the wrong pixels or in the wrong unit.
  {
    const Film& a = r.mesh.film;
    const Film& b = r.implicit.film;
    const std::vector<float>& da = a.channel(a.find_channel("depth")).data;
    const std::vector<float>& db = b.channel(b.find_channel("depth")).data;
    ASSERT_EQ(da.size(), db.size());
    double sum = 0.0, worst = 0.0;
    for (std::size_t p = 0; p < da.size(); ++p) {
      const double d = std::abs(static_cast<double>(da[p]) - static_cast<double>(db[p]));
      sum += d * d;
      worst = std::max(worst, d);
    }
    EXPECT_NEAR(g.depth_mm.rms, std::sqrt(sum / static_cast<double>(da.size())), 1e-6);
    EXPECT_NEAR(g.depth_mm.max, worst, 1e-6);
    EXPECT_GT(g.depth_mm.rms, 0.0) << "marching cubes is not the trilinear surface: the depths differ";
  }
  EXPECT_NEAR(g.depth_mm.rms, g.depth_vox.rms * kSpacing, 1e-12);
  // Both normals are the interpolated volume gradient (barycentric over vertex
  // gradients on the mesh, trilinear on the implicit path): a few degrees at most.
  EXPECT_LT(g.normal_deg.max, 3.0);
  // The implicit exact depth is R within the trilinear interpolation of |p − c|.
  const Film& im = r.implicit.film;
  const std::vector<float>& depth = im.channel(im.find_channel("depth")).data;
  for (float d : depth) ASSERT_NEAR(d, kRadius, 0.03);
  // PSNR: with depth errors under 0.05 voxel and normals within 3°, the ViewForum
  // shading differs by well under one 8-bit level on average; 40 dB is an RMSE of 1 % of
  // the display range (2.6 levels), a margin above that.
  EXPECT_GT(r.metrics.image.psnr_db, 40.0);
  EXPECT_GT(r.metrics.image.ssim, 0.98);
  EXPECT_TRUE(std::isfinite(r.metrics.image.rmse));
  // Every stage each path needs was timed.
  for (std::string_view s : {stage::kVolume, stage::kMarchingCubes, stage::kBvh}) {
    EXPECT_GT(r.mesh.stage_seconds(s), 0.0) << s;
  }
  EXPECT_EQ(r.mesh.stage_seconds(stage::kMeshBuild), 0.0) << "a plain render builds no OpenMesh surface";
  EXPECT_GT(r.implicit.stage_seconds(stage::kBricks), 0.0);
  EXPECT_GT(r.implicit.stage_seconds(stage::kVolume), 0.0) << "the volume's cost, also when it came from the cache";
  EXPECT_GT(r.mesh.render_seconds, 0.0);
  EXPECT_NEAR(r.mesh.trace_seconds + r.mesh.shade_seconds, r.mesh.render_seconds, 1e-12);
  EXPECT_EQ(r.mesh.stats.rays, g.pixels);
}

// Looks up a dotted path ("paths.mesh.render_s") in a JSON object.
const nlohmann::json* find_path(const nlohmann::json& j, const std::string& dotted) {
  const nlohmann::json* node = &j;
  std::size_t start = 0;
  while (true) {
    const std::size_t dot = dotted.find('.', start);
    const std::string part = dotted.substr(start, dot == std::string::npos ? std::string::npos : dot - start);
    if (!node->is_object() || !node->contains(part)) return nullptr;
    node = &(*node)[part];
    if (dot == std::string::npos) return node;
    start = dot + 1;
  }
}

// The keys docs/compare.md documents for metrics.json: rows "| `key` | ..." of its
// metrics.json table; PATH stands for mesh and implicit.
std::vector<std::string> documented_metrics_keys() {
  std::ifstream in(fs::path(COLONRAY_SOURCE_DIR) / "docs" / "compare.md");
  EXPECT_TRUE(in) << "docs/compare.md is missing";
  std::vector<std::string> keys;
  std::string line;
  bool in_table = false;
  const std::regex row(R"(^\| `([a-z0-9_.A-Z]+)` \|)");
  while (std::getline(in, line)) {
    if (line.starts_with("## ")) in_table = line.find("metrics.json") != std::string::npos;
    std::smatch m;
    if (!in_table || !std::regex_search(line, m, row)) continue;
    const std::string key = m[1];
    if (const auto p = key.find("PATH"); p != std::string::npos) {
      for (const char* path : {"mesh", "implicit"}) keys.push_back(key.substr(0, p) + path + key.substr(p + 4));
    } else {
      keys.push_back(key);
    }
  }
  return keys;
}

TEST(Compare, MetricsJsonHasEveryDocumentedKey) {
  BallFixture f;
  const CompareResult r = f.session.compare();
  const nlohmann::json j = nlohmann::json::parse(compare_metrics_json(r));
  const std::vector<std::string> keys = documented_metrics_keys();
  EXPECT_GT(keys.size(), 30u) << "the metrics.json table of docs/compare.md was not found";
  for (const std::string& key : keys) {
    const nlohmann::json* node = find_path(j, key);
    ASSERT_NE(node, nullptr) << "metrics.json lacks the documented key " << key;
    EXPECT_FALSE(node->is_null()) << key;
  }
  EXPECT_EQ(j["hits"]["both"].get<std::size_t>(), r.metrics.geometry.both_hit);
  EXPECT_DOUBLE_EQ(j["depth_error_vox"]["p99"].get<double>(), r.metrics.geometry.depth_vox.p99);
  EXPECT_EQ(j["paths"]["mesh"]["rays"].get<std::size_t>(), 40u * 32u);
}

TEST(Compare, SurfaceStepSweepErrorGrowsAndStagesAreReused) {
  BallFixture f;
  const CompareResult base = f.session.compare();
  const ExperimentResult s = sweep(f.session, "surface.step=1,2,4");
  ASSERT_EQ(s.rows.size(), 3u);
  EXPECT_EQ(s.channel, "depth");
  ASSERT_EQ(s.references.size(), 1u) << "surface.step cannot change the exact reference";
  for (std::size_t i = 0; i < s.rows.size(); ++i) {
    const ExperimentRow& row = s.rows[i];
    EXPECT_EQ(row.candidate.path, RenderPath::kMesh);
    EXPECT_EQ(row.reference_reused, i > 0) << row.values[0].second;
    EXPECT_EQ(row.reference, 0u);
    EXPECT_TRUE(finite(row.metrics.geometry.depth_vox)) << row.values[0].second;
  }
  const double e1 = s.rows[0].metrics.geometry.depth_vox.rms, e4 = s.rows[2].metrics.geometry.depth_vox.rms;
  EXPECT_DOUBLE_EQ(e1, base.metrics.geometry.depth_vox.rms) << "step 1 is the scene's own mesh";
  EXPECT_LT(e1, e4) << "step 1 must be more accurate than step 4";
  EXPECT_LT(e1, s.rows[1].metrics.geometry.depth_vox.rms);
  EXPECT_NEAR(s.rows[0].errors.at("depth").rmse, base.metrics.geometry.depth_mm.rms, 1e-9);
  // The cache: one volume, one set of bricks, marching cubes once a step.
  const StageCache& c = f.session.cache();
  EXPECT_EQ(c.computed(stage::kVolume), 1);
  EXPECT_EQ(c.computed(stage::kBricks), 1);
  EXPECT_EQ(c.computed(stage::kMarchingCubes), 3);
  EXPECT_EQ(c.computed(stage::kBvh), 3);
  // Each row still reports what its stages cost, cached or not.
  EXPECT_GT(s.rows[0].candidate.stage_seconds(stage::kMarchingCubes), 0.0);
  EXPECT_GT(s.rows[0].candidate.stage_seconds(stage::kVolume), 0.0);
}

TEST(Compare, DecimationSweepRebuildsOnlyTheDecimatedMeshAndItsBvh) {
  BallFixture f;
  (void)f.session.compare();
  const ExperimentResult s = sweep(f.session, "surface.decimate=1,0.5,0.2");
  ASSERT_EQ(s.rows.size(), 3u);
  const StageCache& c = f.session.cache();
  EXPECT_EQ(c.computed(stage::kMarchingCubes), 1);
  EXPECT_EQ(c.computed(stage::kMeshBuild), 1);
  EXPECT_EQ(c.computed(stage::kDecimate), 2);
  EXPECT_EQ(c.computed(stage::kBvh), 3);
  EXPECT_GT(s.rows[2].candidate.stage_seconds(stage::kDecimate), 0.0);
  EXPECT_EQ(s.rows[0].candidate.stage_seconds(stage::kDecimate), 0.0);
  for (const ExperimentRow& row : s.rows) {
    EXPECT_EQ(row.metrics.geometry.mismatch_fraction, 0.0) << row.values[0].second;
    EXPECT_TRUE(finite(row.metrics.geometry.depth_vox)) << row.values[0].second;
  }
  EXPECT_LT(s.rows[0].metrics.geometry.depth_vox.rms, s.rows[2].metrics.geometry.depth_vox.rms);
}

TEST(Compare, ImplicitModeSweepVariesTheImplicitCandidateOnly) {
  BallFixture f;
  (void)f.session.compare();
  const int bvh_before = f.session.cache().computed(stage::kBvh);
  const ExperimentResult s = sweep(f.session, "implicit.mode=exact,isvr,midpoint");
  ASSERT_EQ(s.rows.size(), 3u);
  EXPECT_EQ(s.rows[0].candidate.path, RenderPath::kImplicit);
  EXPECT_EQ(f.session.cache().computed(stage::kBvh), bvh_before) << "the mesh path is unchanged";
  EXPECT_EQ(s.rows[0].candidate.label, "implicit exact");
  EXPECT_EQ(s.rows[2].candidate.label, "implicit midpoint");
  EXPECT_EQ(s.rows[0].metrics.geometry.depth_vox.max, 0.0) << "exact against exact";
  EXPECT_GT(s.rows[2].metrics.geometry.depth_vox.rms, s.rows[1].metrics.geometry.depth_vox.rms)
      << "the midpoint estimate is coarser than ISVR's Regula Falsi";
  EXPECT_EQ(s.references.size(), 1u);
  for (std::size_t i = 1; i < s.rows.size(); ++i) EXPECT_TRUE(s.rows[i].reference_reused);
}

TEST(Compare, ImageSizeSweepRendersTheReferenceAtEachSize) {
  BallFixture f;
  (void)f.session.compare();
  const ExperimentResult s = sweep(f.session, "camera.width=40,24");
  ASSERT_EQ(s.rows.size(), 2u);
  EXPECT_FALSE(s.rows[1].reference_reused) << "a different set of overrides, rendered once";
  EXPECT_NE(s.rows[0].reference, s.rows[1].reference);
  EXPECT_EQ(s.rows[1].metrics.geometry.pixels, 24u * 32u);
  EXPECT_EQ(f.session.cache().computed(stage::kBvh), 1) << "the image size does not touch the mesh";
}

TEST(Compare, ParseSweepAcceptsListsAndRejectsBadSyntax) {
  const SweepSpec s = parse_sweep("surface.step=1, 2,4");
  EXPECT_EQ(s.key, "surface.step");
  EXPECT_EQ(s.values, (std::vector<std::string>{"1", "2", "4"}));
  EXPECT_EQ(parse_sweep("implicit.mode=isvr").values.size(), 1u);
  // Commas inside TOML arrays and strings do not split values.
  EXPECT_EQ(parse_sweep("camera.position=[0, 0, -25],[1.5,0,-25]").values,
            (std::vector<std::string>{"[0, 0, -25]", "[1.5,0,-25]"}));
  EXPECT_EQ(parse_sweep("output.image=\"a,b.png\",c.png").values, (std::vector<std::string>{"\"a,b.png\"", "c.png"}));
  for (const char* bad : {"surface.step", "=1,2", "step=1,2", "surface.step=", "surface.step=1,,2",
                          "surface.step=1,", ".step=1", "surface.=1", "camera.position=[0,0,1"}) {
    EXPECT_THROW(parse_sweep(bad), InvalidInput) << bad;
  }
}

TEST(Compare, UnknownKeysAndBadValuesFailBeforeRendering) {
  BallFixture f;
  EXPECT_THROW(f.session.validate(parse_sweep("surface.nope=1,2")), SceneError);
  EXPECT_THROW(f.session.validate(parse_sweep("surface.step=1,0")), SceneError);
  EXPECT_THROW(f.session.validate(parse_sweep("implicit.mode=exact,newton")), SceneError);
  EXPECT_THROW(sweep(f.session, "surface.decimate=0.5,1.5"), SceneError);
  EXPECT_EQ(f.session.cache().runs().size(), 0u) << "nothing was computed";
}

TEST(Compare, ReportIsSelfContainedWithEmbeddedImages) {
  BallFixture f;
  const CompareResult r = f.session.compare();
  const ExperimentResult s = sweep(f.session, "surface.step=1,2");
  const fs::path out = f.dir.path() / "report";
  write_compare_report(out, r, &s);
  for (const char* name : {"report.html", "metrics.json", "sweep.csv", "sweep.png", "mesh.png", "implicit.png",
                           "difference.png"}) {
    EXPECT_TRUE(fs::is_regular_file(out / name)) << name;
  }
  for (const auto& e : fs::directory_iterator(out)) {
    EXPECT_EQ(e.path().filename().string().find(".partial"), std::string::npos) << e.path();
  }
  std::ifstream in(out / "report.html");
  std::stringstream html;
  html << in.rdbuf();
  const std::string text = html.str();
  std::size_t images = 0;
  for (std::size_t p = text.find("src=\"data:image/png;base64,"); p != std::string::npos;
       p = text.find("src=\"data:image/png;base64,", p + 1)) {
    ++images;
  }
  EXPECT_EQ(images, 4u) << "mesh, implicit, difference and sweep plot";
  const std::regex external(R"(src="(?!data:))");
  EXPECT_FALSE(std::regex_search(text, external)) << "every image is embedded";
  EXPECT_NE(text.find("<table>"), std::string::npos);
  EXPECT_NE(text.find("linear-gradient"), std::string::npos) << "the heat map legend";
  // sweep.csv: a header and one line a value, each with the header's field count.
  std::ifstream csv(out / "sweep.csv");
  std::string header;
  EXPECT_EQ(csv_rows_like_header(csv, header), 2);
  EXPECT_NE(header.find("depth_rmse"), std::string::npos);
  EXPECT_NE(header.find("marching_cubes_s"), std::string::npos);
}

TEST(Compare, SurfaceKnobsParseWithTheirRangesAndNameTheirPlace) {
  const std::string base = "[volume.phantom]\nsize = \"small\"\n[surface]\n";
  const Scene ok = parse_scene(base + "step = 3\ndecimate = 0.25\n", "knobs.toml", ".");
  EXPECT_EQ(ok.surface.step, 3);
  EXPECT_DOUBLE_EQ(ok.surface.decimate, 0.25);
  const Scene defaults = parse_scene(base, "knobs.toml", ".");
  EXPECT_EQ(defaults.surface.step, 1);
  EXPECT_DOUBLE_EQ(defaults.surface.decimate, 1.0);
  for (const char* bad : {"step = 0\n", "step = 1.5\n", "decimate = 0.0\n", "decimate = 1.01\n"}) {
    try {
      (void)parse_scene(base + bad, "knobs.toml", ".");
      ADD_FAILURE() << bad << " was accepted";
    } catch (const SceneError& e) {
      const std::string message = e.what();
      EXPECT_NE(message.find("knobs.toml:4:"), std::string::npos) << message;
      EXPECT_NE(message.find("surface."), std::string::npos) << message;
    }
  }
}

}  // namespace
}  // namespace colonray
