// Experiments against converged references on analytic fixtures.
//
// The AO fixture: a point on the inside of a sphere of radius R, rays uniform over the
// inner hemisphere. A ray at angle θ to the normal meets the sphere again after the
// chord 2R·cos θ, so it escapes a maximum distance D iff cos θ < D / (2R); cos θ is
// uniform in [0, 1] under uniform solid angle, so the converged AO factor is D / (2R)
// at every pixel, and random sampling with N rays has the per-pixel standard deviation
// √(p(1 − p) / N) exactly.
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <memory>
#include <sstream>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "render/camera.h"
#include "src/core/errors.h"
#include "src/pipeline/compare.h"
#include "src/pipeline/experiment.h"
#include "src/pipeline/pipeline.h"
#include "tests/ball_scene.h"
#include "tests/csv_rows.h"
#include "tests/temp_dir.h"

namespace colonray {
namespace {

namespace fs = std::filesystem;

constexpr double kAoDistance = 12.0;                          // mm: D = R, so AO = 1/2
constexpr double kAoTruth = kAoDistance / (2.0 * kRadius);

struct AoBall {
  TempDir dir;
  fs::path volume = write_ball(dir.path());
  std::string text = ball_scene(volume) + "[ao]\nenabled = true\nmax_distance = " + std::to_string(kAoDistance) +
                     "\nunit = \"mm\"\n";
  Timings timings;
  CompareSession session{[this](const std::vector<std::string>& sets) {
                           return parse_scene(text, "ao_ball.toml", dir.path(), sets);
                         },
                         timings};
  ExperimentOptions options(std::vector<std::string> sweeps) {
    ExperimentOptions o;
    for (const std::string& s : sweeps) o.sweeps.push_back(parse_sweep(s));
    o.reference = RenderPath::kMesh;  // the AO tests measure sampling, not geometry
    o.convergence.ao_standard_error = 0.002;
    o.convergence.ao_pass_samples = 256;  // enough here: visibility depends on u1 alone
    return o;
  }
};

TEST(Experiment, ParetoFrontOfAHandMadeTable) {
  // (time, error): 0, 1, 3 and 5 are non-dominated; 2 is beaten by 1, 4 by 3, 6 ties 5 on
  // time with a larger error; 7 is not finite.
  const std::vector<glm::dvec2> p = {{1.0, 0.50}, {2.0, 0.20}, {2.5, 0.30}, {4.0, 0.05},
                                     {5.0, 0.06}, {8.0, 0.01}, {8.0, 0.02}, {0.5, std::nan("")}};
  const std::vector<bool> front = pareto_front(p);
  EXPECT_EQ(front, (std::vector<bool>{true, true, false, true, false, true, false, false}));
  EXPECT_EQ(pareto_front({{1.0, 1.0}, {1.0, 1.0}}), (std::vector<bool>{true, true})) << "equal points both stay";
}

TEST(Experiment, LogLogSlopeOfAPowerLaw) {
  std::vector<glm::dvec2> p;
  for (double n : {4.0, 16.0, 64.0, 256.0}) p.emplace_back(n, 0.3 * std::pow(n, -0.5));
  EXPECT_NEAR(log_log_slope(p), -0.5, 1e-12);
  EXPECT_TRUE(std::isnan(log_log_slope({{4.0, 0.1}})));
  EXPECT_TRUE(std::isnan(log_log_slope({{4.0, 0.1}, {4.0, 0.2}})));
}

TEST(Experiment, PrimaryChannelFollowsTheSweptTechnique) {
  EXPECT_EQ(primary_channel({parse_sweep("ao.samples=4,8")}), "ao");
  EXPECT_EQ(primary_channel({parse_sweep("render.path=mesh,implicit"), parse_sweep("ao.samples=4")}), "ao");
  EXPECT_EQ(primary_channel({parse_sweep("shadows.distance_ahead=10,20")}), "shadow");
  EXPECT_EQ(primary_channel({parse_sweep("surface.step=1,2")}), "depth");
  EXPECT_EQ(primary_channel({parse_sweep("implicit.mode=exact,isvr")}), "depth");
  EXPECT_EQ(primary_channel({parse_sweep("lighting.model=point,tube")}), "image");
}

TEST(Experiment, ConvergedAoReferenceMeetsItsBoundAndTheAnalyticFactor) {
  AoBall f;
  const ExperimentResult x = run_experiment(f.session, f.options({"ao.samples=4"}));
  ASSERT_EQ(x.references.size(), 1u);
  const Reference& r = x.references[0];
  EXPECT_EQ(r.technique, "ao progressive");
  EXPECT_TRUE(r.bound_met) << "rms standard error " << r.se_rms;
  EXPECT_LE(r.se_rms, 0.002);
  EXPECT_LE(r.se_rms, r.se_p99);
  EXPECT_GE(r.passes, 2);
  // Every hit pixel has two streams of at least the first pass, none beyond the cap.
  EXPECT_GE(r.samples_per_pixel_min, 2 * 256);
  EXPECT_LE(r.samples_per_pixel_max, 16384);
  EXPECT_GE(r.samples_per_pixel, r.samples_per_pixel_min);
  EXPECT_LE(r.samples_per_pixel, r.samples_per_pixel_max);
  EXPECT_NEAR(r.ao_mean, kAoTruth, 0.01) << "D / (2R) on the inside of a sphere";
  // The candidate's bias against the reference is the candidate's own mean error, and
  // the reference itself sits on D / (2R) (the AO channel of the reference is gone with
  // its film; the row's bias at 4 random samples is within 3 σ/√pixels of 0).
  const ExperimentRow& row = x.rows[0];
  const ChannelError& ao = row.errors.at("ao");
  const double pixel_sd = std::sqrt(kAoTruth * (1.0 - kAoTruth) / 4.0);
  EXPECT_NEAR(ao.rmse, pixel_sd, 0.1 * pixel_sd) << "random sampling with 4 rays";
  EXPECT_NEAR(ao.bias, 0.0, 3.0 * pixel_sd / std::sqrt(double(ao.count)) + 0.01);
}

// The reference's stated standard error is its real error: on the small phantom (AO
// that varies from pixel to pixel and over the hemisphere) a reference to a loose bound
// differs from one to a tight bound on other seeds by the RMS of both stated standard
// errors, and by no more than
// both bounds; its streams are extended where the AO is noisy, not everywhere.
TEST(Experiment, ConvergedAoReferenceErrorIsItsStatedStandardError) {
  Timings timings;
  CompareSession session(
      [](const std::vector<std::string>& sets) {
        std::vector<std::string> all = {"volume.phantom.size=\"small\"", "camera.width=48", "camera.height=40",
                                        "ao.enabled=true"};
        all.insert(all.end(), sets.begin(), sets.end());
        return default_scene(all);
      },
      timings);
  ConvergenceOptions loose;
  loose.ao_standard_error = 0.004;
  loose.ao_pass_samples = 64;
  ConvergenceOptions tight = loose;
  tight.ao_standard_error = 0.001;
  const Reference a = converged_reference(session, {}, RenderPath::kMesh, loose);
  tight.ao_seed_base += 1000;  // streams independent of the loose reference's
  const Reference b = converged_reference(session, {}, RenderPath::kMesh, tight);
  for (const Reference* r : {&a, &b}) {
    EXPECT_TRUE(r->bound_met) << r->se_rms;
    EXPECT_EQ(r->technique, "ao progressive");
  }
  EXPECT_LE(a.se_rms, 0.004);
  EXPECT_LE(b.se_rms, 0.001);
  EXPECT_GT(a.samples_per_pixel_max, a.samples_per_pixel_min) << "streams extended where they are noisy";
  EXPECT_GE(a.samples_per_pixel_min, 2 * 64);
  const std::vector<float>& ao_a = a.film->channel(a.film->find_channel("ao")).data;
  const std::vector<float>& ao_b = b.film->channel(b.film->find_channel("ao")).data;
  const std::vector<float>& depth = a.film->channel(a.film->find_channel("depth")).data;
  double d2 = 0.0;
  std::size_t n = 0;
  for (std::size_t i = 0; i < ao_a.size(); ++i) {
    if (!std::isfinite(depth[i])) continue;
    d2 += (double(ao_a[i]) - ao_b[i]) * (double(ao_a[i]) - ao_b[i]);
    ++n;
  }
  ASSERT_GT(n, 1000u);
  const double measured = std::sqrt(d2 / double(n));
  const double stated = std::sqrt(a.se_rms * a.se_rms + b.se_rms * b.se_rms);
  EXPECT_NEAR(measured, stated, 0.25 * stated) << "RMS difference of the two references against their stated errors";
  EXPECT_LE(measured, std::hypot(0.004, 0.001));
}

// The ao RMSE of a row has the reference's own noise removed: measured against a loose
// reference it agrees with the same row against a reference four times tighter, where
// the raw RMSE against the loose one reads high by that noise.
TEST(Experiment, AoRmseWithTheReferenceNoiseRemovedAgreesWithATighterReference) {
  Timings timings;
  CompareSession session(
      [](const std::vector<std::string>& sets) {
        std::vector<std::string> all = {"volume.phantom.size=\"small\"", "camera.width=48", "camera.height=40",
                                        "ao.enabled=true", "ao.sequence=sobol"};
        all.insert(all.end(), sets.begin(), sets.end());
        return default_scene(all);
      },
      timings);
  ExperimentOptions o;
  o.sweeps = {parse_sweep("ao.samples=64,256")};
  o.reference = RenderPath::kMesh;
  o.convergence.ao_standard_error = 0.004;
  const ExperimentResult loose = run_experiment(session, o);
  o.convergence.ao_standard_error = 0.001;
  const ExperimentResult tight = run_experiment(session, o);
  for (std::size_t i = 0; i < 2; ++i) {
    const ChannelError& a = loose.rows[i].errors.at("ao");
    const ChannelError& b = tight.rows[i].errors.at("ao");
    EXPECT_NEAR(a.reference_variance, loose.references[0].se_rms * loose.references[0].se_rms,
                0.3 * a.reference_variance);
    EXPECT_NEAR(a.rmse * a.rmse, a.rmse_raw * a.rmse_raw - a.reference_variance, 1e-12);
    EXPECT_NEAR(a.rmse, b.rmse, 0.06 * b.rmse) << loose.rows[i].values[0].second << " samples: corrected, loose "
                                               << a.rmse << " (raw " << a.rmse_raw << ") against tight " << b.rmse;
    EXPECT_GT(a.rmse_raw - b.rmse, 2.0 * std::abs(a.rmse - b.rmse)) << "the raw error reads high by the noise";
  }
}

TEST(Experiment, AoErrorShrinksWithSamplesWithTheMonteCarloSlopeAndQmcSteeper) {
  AoBall f;
  ExperimentOptions o = f.options({"ao.sequence=random,sobol", "ao.samples=4,16,64"});
  o.target_error = 0.03;
  const ExperimentResult x = run_experiment(f.session, o);
  ASSERT_EQ(x.rows.size(), 6u);
  EXPECT_EQ(x.channel, "ao");
  EXPECT_EQ(x.rows[0].values, (std::vector<std::pair<std::string, std::string>>{{"ao.sequence", "random"},
                                                                                {"ao.samples", "4"}}));
  EXPECT_EQ(x.rows[5].values[1].second, "64");
  ASSERT_EQ(x.references.size(), 1u) << "samples and sequence do not reach the reference";
  for (std::size_t i = 0; i < 6; i += 3) {
    EXPECT_GT(x.rows[i].errors.at("ao").rmse, x.rows[i + 1].errors.at("ao").rmse);
    EXPECT_GT(x.rows[i + 1].errors.at("ao").rmse, x.rows[i + 2].errors.at("ao").rmse);
  }
  ASSERT_EQ(x.slopes.size(), 2u);
  const SlopeFit& random = x.slopes[0].group[0].second == "random" ? x.slopes[0] : x.slopes[1];
  const SlopeFit& sobol = x.slopes[0].group[0].second == "random" ? x.slopes[1] : x.slopes[0];
  EXPECT_NEAR(random.slope, -0.5, 0.08);
  // On this fixture visibility depends on u1 alone (cos θ = 1 − u1) and the band edge
  // u1 = 1/2 falls on the van der Corput strata: Sobol' is nearly exact from 4 samples,
  // its error is the mesh's normals and the reference's own noise (RMS standard error
  // <= 0.002), so its slope flattens; it stays far below random sampling.
  for (std::size_t i = 0; i < 3; ++i) {
    EXPECT_LT(x.rows[3 + i].errors.at("ao").rmse, 0.25 * x.rows[i].errors.at("ao").rmse) << x.rows[i].values[1].second;
  }
  EXPECT_LT(sobol.slope, -0.3);
  // The fastest mesh row under 0.03: random needs 0.5/√N <= 0.03, N >= 278 (none of
  // these), so it is a Sobol' row.
  ASSERT_TRUE(x.fastest.count("mesh"));
  EXPECT_EQ(x.rows[x.fastest.at("mesh")].values[0].second, "sobol");
  for (const ExperimentRow& row : x.rows) {
    EXPECT_GT(row.candidate.render_seconds, 0.0);
    EXPECT_GE(row.candidate.render_cpu_seconds, 0.0);
  }
}

TEST(Experiment, SeedsSeparateNoiseFromBias) {
  AoBall f;
  ExperimentOptions o = f.options({"ao.samples=16"});
  o.seeds = 4;
  const ExperimentResult x = run_experiment(f.session, o);
  ASSERT_TRUE(x.rows[0].noise);
  const NoiseStats& n = *x.rows[0].noise;
  const double variance = kAoTruth * (1.0 - kAoTruth) / 16.0;
  EXPECT_NEAR(n.variance, variance, 0.15 * variance);
  EXPECT_LT(n.bias_rmse, 0.02) << "random sampling is unbiased";
  EXPECT_NEAR(n.rmse_of_mean, std::sqrt(variance / 4.0), 0.25 * std::sqrt(variance / 4.0));
}

TEST(Experiment, SecondRunReadsTheReferenceFromTheDiskCache) {
  AoBall f;
  ExperimentOptions o = f.options({"ao.samples=8"});
  o.cache_dir = f.dir.path() / "cache";
  o.scene_identity = f.text;
  const ExperimentResult first = run_experiment(f.session, o);
  EXPECT_EQ(first.cache_misses, 1u);
  EXPECT_EQ(first.cache_hits, 0u);
  EXPECT_FALSE(first.references[0].from_disk);
  const ExperimentResult second = run_experiment(f.session, o);
  EXPECT_EQ(second.cache_hits, 1u);
  EXPECT_TRUE(second.references[0].from_disk);
  EXPECT_EQ(second.references[0].passes, first.references[0].passes);
  EXPECT_DOUBLE_EQ(second.rows[0].errors.at("ao").rmse, first.rows[0].errors.at("ao").rmse)
      << "the same candidate against the same reference";
  // Anything that defines the reference changes the key: another distance misses.
  o.sweeps = {parse_sweep("ao.max_distance=6")};
  const ExperimentResult other = run_experiment(f.session, o);
  EXPECT_EQ(other.cache_hits, 0u);
  EXPECT_EQ(other.cache_misses, 1u);
  std::size_t files = 0;
  for (const auto& e : fs::directory_iterator(o.cache_dir)) files += e.path().extension() == ".ref";
  EXPECT_EQ(files, 2u);
  // A damaged entry is a miss, not an error.
  for (const auto& e : fs::directory_iterator(o.cache_dir)) std::ofstream(e.path()) << "colonray-reference 1\n{";
  EXPECT_EQ(run_experiment(f.session, o).cache_misses, 1u);
}

TEST(Experiment, MetricsJsonSweepObjectAndCsvFollowTheDocumentedSchema) {
  AoBall f;
  ExperimentOptions o = f.options({"ao.samples=4,16"});
  o.seeds = 2;
  o.target_error = 0.2;  // 4 random rays err by 0.25, 16 by 0.125: only the second row qualifies
  const CompareResult plain = f.session.compare();
  const ExperimentResult x = run_experiment(f.session, o);
  const nlohmann::json j = nlohmann::json::parse(compare_metrics_json(plain, &x));
  ASSERT_TRUE(j.contains("sweep"));
  const nlohmann::json& s = j["sweep"];
  EXPECT_EQ(s["keys"], nlohmann::json::array({"ao.samples"}));
  EXPECT_EQ(s["channel"], "ao");
  EXPECT_EQ(s["reference"]["kind"], "converged");
  EXPECT_EQ(s["reference"]["path"], "mesh");
  EXPECT_DOUBLE_EQ(s["reference"]["ao_standard_error"].get<double>(), 0.002);
  for (const char* k : {"technique", "passes", "samples_per_pixel", "se_p99", "se_rms", "bound_met", "render_s",
                        "cpu_s", "from_disk"}) {
    EXPECT_TRUE(s["reference"]["renders"][0].contains(k)) << k;
  }
  ASSERT_EQ(s["rows"].size(), 2u);
  for (const nlohmann::json& row : s["rows"]) {
    EXPECT_EQ(row["values"]["ao.samples"].get<std::string>().empty(), false);
    for (const char* k : {"render_s", "cpu_s", "build_s", "total_s", "pareto", "candidate", "path"}) {
      EXPECT_TRUE(row.contains(k)) << k;
    }
    for (const char* ch : {"ao", "image", "depth", "normal"}) {
      for (const char* k : {"rmse", "bias", "p99"}) EXPECT_TRUE(row["errors"][ch][k].is_number()) << ch << "." << k;
    }
    EXPECT_TRUE(row["errors"]["image"].contains("ssim"));
    EXPECT_TRUE(row["noise"]["variance"].is_number());
    EXPECT_TRUE(row["stages"]["bvh_build"].contains("reused"));
    EXPECT_TRUE(row["truth"].is_null()) << "no phantom, no analytic truth";
  }
  EXPECT_TRUE(s["rows"][1]["stages"]["bvh_build"]["reused"].get<bool>()) << "the second row reuses the BVH";
  EXPECT_EQ(s["slopes"].size(), 1u);
  EXPECT_EQ(s["fastest"]["mesh"]["row"], 1);
  // sweep.csv: the same rows flat, every line with the header's field count.
  std::istringstream csv(experiment_csv(x));
  std::string header;
  EXPECT_EQ(csv_rows_like_header(csv, header), 2);
  EXPECT_EQ(header.rfind("ao.samples,candidate,path,", 0), 0u) << header;
}

TEST(Experiment, BadOptionsFailBeforeRendering) {
  AoBall f;
  ExperimentOptions o = f.options({"ao.samples=4"});
  o.seeds = 0;
  EXPECT_THROW(run_experiment(f.session, o), InvalidInput);
  o = f.options({"ao.samples=4", "ao.samples=8"});
  EXPECT_THROW(run_experiment(f.session, o), InvalidInput);
  o = f.options({"ao.samples=4,0"});
  EXPECT_THROW(run_experiment(f.session, o), SceneError);
  o = f.options({"ao.samples=4"});
  o.target_error = -1.0;
  EXPECT_THROW(run_experiment(f.session, o), InvalidInput);
  EXPECT_EQ(f.session.cache().runs().size(), 0u) << "nothing was computed";
}

TEST(Experiment, ProbeStepsConvergeAgainstAFineStepReference) {
  // Threshold projection on the ball: 40 HU lies (40 + 650) / 175 = 3.94 mm behind the
  // wall everywhere, so a coarse step errs by up to a step and the colour with it.
  TempDir dir;
  const fs::path volume = write_ball(dir.path());
  const std::string text = ball_scene(volume) +
                           "[shading]\nmodel = \"threshold_projection\"\n[threshold_projection]\nthreshold = 40.0\n"
                           "max_depth = 6.0\n";
  Timings timings;
  CompareSession session([&](const std::vector<std::string>& sets) { return parse_scene(text, "tp.toml", dir.path(), sets); },
                         timings);
  ExperimentOptions o;
  o.sweeps = {parse_sweep("threshold_projection.step=1.3,0.1")};
  o.reference = RenderPath::kMesh;
  const ExperimentResult x = run_experiment(session, o);
  ASSERT_EQ(x.references.size(), 1u) << "the step does not reach the reference";
  EXPECT_EQ(x.references[0].technique, "fine step");
  EXPECT_EQ(x.channel, "image");
  ASSERT_TRUE(x.rows[0].errors.count("behind_wall"));
  EXPECT_GT(x.rows[0].errors.at("behind_wall").rmse, 2.0 * x.rows[1].errors.at("behind_wall").rmse);
  EXPECT_GT(x.rows[0].errors.at("behind_wall").rmse, 0.0);
  EXPECT_EQ(x.rows[0].errors.at("depth").max, 0.0) << "same mesh, same hits";
}

// The shadow fixture: the air ball with a solid ball of radius r floating in it, and a
// point light off the camera. Seen from the centre every ray that misses the occluder
// meets the wall at depth R exactly, at X; X is in shadow iff the segment from X to
// the light passes within r of the occluder's centre. Pixels within half a voxel of that
// boundary, and pixels that see the occluder itself, are not judged.
// Placed so that a quarter of the judged pixels are in shadow and the occluder stays
// (nearly) out of the view.
const glm::dvec3 kOccluder = kCentre + glm::dvec3(4.9, -5.0, -0.4);
constexpr double kOccluderRadius = 2.5;
const glm::dvec3 kLight = kCentre + glm::dvec3(-2.0, -8.0, 0.0);

std::filesystem::path write_ball_with_occluder(const fs::path& dir) {
  VolumeGeometry g;
  g.dims = {33, 33, 33};
  g.spacing = glm::dvec3(kSpacing);
  g.origin = glm::dvec3(-16.0 * kSpacing);
  Volume v(g, 0.0f);
  for (int k = 0; k < g.dims.z; ++k)
    for (int j = 0; j < g.dims.y; ++j)
      for (int i = 0; i < g.dims.x; ++i) {
        const glm::dvec3 p = g.world_from_voxel(glm::dvec3(i, j, k));
        const double wall = -650.0 + 175.0 * (glm::length(p - kCentre) - kRadius);
        const double occluder = -650.0 + 175.0 * (kOccluderRadius - glm::length(p - kOccluder));
        v.at(i, j, k) = static_cast<float>(std::clamp(std::max(wall, occluder), -1000.0, 300.0));
      }
  const fs::path file = dir / "occluded_ball.nrrd";
  write_volume(v, file);
  return file;
}

double segment_distance(const glm::dvec3& a, const glm::dvec3& b, const glm::dvec3& p) {
  const glm::dvec3 ab = b - a;
  const double t = std::clamp(glm::dot(p - a, ab) / glm::dot(ab, ab), 0.0, 1.0);
  return glm::length(a + t * ab - p);
}

// -1: not judged; 0: in shadow; 1: lit.
int analytic_shadow(const Ray& ray) {
  const glm::dvec3 w = glm::normalize(ray.direction);
  const glm::dvec3 oc = ray.origin - kOccluder;
  const double b = glm::dot(oc, w);
  const double c = glm::dot(oc, oc) - (kOccluderRadius + 1.0) * (kOccluderRadius + 1.0);
  if (b * b - c >= 0.0 && -b + std::sqrt(b * b - c) > 0.0) return -1;  // sees (or grazes) the occluder
  const glm::dvec3 x = ray.origin + kRadius * w;
  const double d = segment_distance(x, kLight, kOccluder);
  if (std::abs(d - kOccluderRadius) < 0.5 * kSpacing) return -1;
  return d > kOccluderRadius ? 1 : 0;
}

TEST(Experiment, ShadowChannelMatchesTheAnalyticShadowOfAFloatingBall) {
  TempDir dir;
  const fs::path volume = write_ball_with_occluder(dir.path());
  std::ostringstream light;
  light << "[lighting]\nmodel = \"point\"\nposition = [" << kLight.x << ", " << kLight.y << ", " << kLight.z
        << "]\n[shadows]\nlight = \"model\"\n";
  const std::string text = ball_scene(volume) + light.str();
  Timings timings;
  CompareSession session(
      [&](const std::vector<std::string>& sets) { return parse_scene(text, "shadow.toml", dir.path(), sets); },
      timings);
  const Scene scene = session.load({});
  StageCache cache;
  Timings camera_timings;
  Pipeline pipeline(scene, cache, camera_timings);
  const std::unique_ptr<Camera> camera = pipeline.make_camera();
  for (RenderPath path : {RenderPath::kMesh, RenderPath::kImplicit}) {
    const PathRun run = session.run(scene, path);
    const int channel = run.film.find_channel("shadow");
    ASSERT_GE(channel, 0) << run.label;
    const std::vector<float>& shadow = run.film.channel(channel).data;
    std::size_t judged = 0, agree = 0, shadowed = 0;
    for (int y = 0; y < camera->height(); ++y)
      for (int x = 0; x < camera->width(); ++x) {
        Ray ray;
        ASSERT_TRUE(camera->generate_ray(x + 0.5, y + 0.5, ray));
        const int truth = analytic_shadow(ray);
        if (truth < 0) continue;
        ++judged;
        shadowed += truth == 0;
        agree += (shadow[run.film.pixel_index(x, y)] > 0.5f) == (truth == 1);
      }
    EXPECT_GT(judged, camera->width() * camera->height() / 2u) << run.label;
    EXPECT_GT(shadowed, judged / 20) << "the occluder casts a visible shadow";
    EXPECT_LT(shadowed, judged / 2);
    EXPECT_GE(static_cast<double>(agree), 0.99 * static_cast<double>(judged))
        << run.label << ": " << agree << " of " << judged << " pixels (" << shadowed << " in shadow)";
  }
  // The experiment measures the shadow channel of each path against the reference's
  // (implicit exact): both paths see the same shadow up to the boundary pixels.
  ExperimentOptions o;
  o.sweeps = {parse_sweep("render.path=mesh,implicit")};
  const ExperimentResult x = run_experiment(session, o);
  ASSERT_EQ(x.rows.size(), 2u);
  for (const ExperimentRow& row : x.rows) {
    ASSERT_TRUE(row.errors.count("shadow")) << row.candidate.label;
    const ChannelError& e = row.errors.at("shadow");
    EXPECT_GT(e.count, 500u);
    EXPECT_LE(e.rmse * e.rmse, 0.03) << row.candidate.label << ": the fraction of pixels whose shadow differs";
    EXPECT_TRUE(std::isfinite(e.bias));
  }
  // Shadows through the same geometry: a swept shadow key is judged on this channel.
  EXPECT_EQ(primary_channel({parse_sweep("shadows.light=model")}), "shadow");
}

TEST(Experiment, PhantomHitsAgainstTheAnalyticSurface) {
  // The small phantom, a small frame: both paths' hits lie within a fraction of a voxel
  // of the noise-free field's iso-surface, the reference (implicit exact) too.
  Timings timings;
  CompareSession session(
      [](const std::vector<std::string>& sets) {
        std::vector<std::string> all = {"volume.phantom.size=\"small\"", "camera.width=48", "camera.height=40"};
        all.insert(all.end(), sets.begin(), sets.end());
        return default_scene(all);
      },
      timings);
  const Scene scene = session.load({});
  ASSERT_TRUE(scene.volume.phantom);
  ExperimentOptions o;
  o.sweeps = {parse_sweep("render.path=mesh,implicit")};
  const ExperimentResult x = run_experiment(session, o);
  ASSERT_EQ(x.rows.size(), 2u);
  EXPECT_EQ(x.rows[1].candidate.path, RenderPath::kImplicit);
  for (const ExperimentRow& row : x.rows) {
    ASSERT_TRUE(row.truth.available) << row.candidate.label;
    EXPECT_GT(row.truth.mm.count, 100u);
    EXPECT_LT(row.truth.vox.rms, 0.5) << row.candidate.label;
    EXPECT_GT(row.truth.mm.rms, 0.0) << "20 HU noise moves the sampled surface";
  }
  ASSERT_TRUE(x.references[0].truth.available);
  EXPECT_LT(x.references[0].truth.vox.rms, 0.5);
  EXPECT_EQ(x.rows[1].errors.at("depth").max, 0.0) << "implicit exact against itself";
}

// The probe fixture: the ball with a wall of known thickness. s = r − R is the depth
// behind the iso-surface along −N (radial from the camera at the centre):
//   s < s_fat: −650 + 175·s HU, clamped to [−1000, 300] (air, then the wall);
//   s ≥ s_fat: 300 − 100·(s − s_fat) HU down to −250 (fat).
// Every threshold below lies at least 1.9 mm (more than a voxel diagonal) from a kink of
// that profile, so the trilinear interpolation of the 1 mm grid is linear along the
// probe there. Threshold projection at −300 HU finds s = 350 / 175 = 2 mm; the
// wall-thickness probe at −30 HU leaves the wall at s_fat + 3.3 mm; transparency with one
// range [−400, −100) HU of opacity o per mm (and max_depth short of the fat) sees a slab
// from s_in = 250 / 175 to s_out = 550 / 175, whose opacity-weighted mean depth is
// s_in + (1/σ − (L + 1/σ)·e^(−σL)) / (1 − e^(−σL)), σ = −ln(1 − o), L = s_out − s_in.
constexpr double kFatDepth = 6.0;  // s_fat, mm

std::filesystem::path write_walled_ball(const fs::path& dir) {
  VolumeGeometry g;
  g.dims = {57, 57, 57};
  g.spacing = glm::dvec3(kSpacing);
  g.origin = glm::dvec3(-28.0 * kSpacing);
  Volume v(g, 0.0f);
  for (int k = 0; k < g.dims.z; ++k)
    for (int j = 0; j < g.dims.y; ++j)
      for (int i = 0; i < g.dims.x; ++i) {
        const double s = glm::length(g.world_from_voxel(glm::dvec3(i, j, k)) - kCentre) - kRadius;
        const double hu = s < kFatDepth ? std::clamp(-650.0 + 175.0 * s, -1000.0, 300.0)
                                        : std::max(-250.0, 300.0 - 100.0 * (s - kFatDepth));
        v.at(i, j, k) = static_cast<float>(hu);
      }
  const fs::path file = dir / "walled_ball.nrrd";
  write_volume(v, file);
  return file;
}

double slab_mean_depth(double s_in, double s_out, double opacity_per_mm) {
  const double sigma = -std::log(1.0 - opacity_per_mm), l = s_out - s_in, e = std::exp(-sigma * l);
  return s_in + (1.0 / sigma - (l + 1.0 / sigma) * e) / (1.0 - e);
}

struct ProbeCase {
  std::string name;
  std::string scene;  // the [shading] and probe sections
  double depth_mm;    // the analytic probed depth
};

std::vector<ProbeCase> probe_cases() {
  return {
      {"threshold projection", "[shading]\nmodel = \"threshold_projection\"\n[threshold_projection]\nthreshold = -300.0\n"
                               "max_depth = 8.0\nstep = 0.05\n",
       350.0 / 175.0},
      {"wall thickness", "[shading]\nmodel = \"wall_thickness\"\n[wall_thickness]\nthreshold = -30.0\nmax_depth = 12.0\n"
                         "step = 0.05\n",
       kFatDepth + 3.3},
      {"transparency", "[shading]\nmodel = \"transparency\"\n[transparency]\nstep = 0.02\nmax_depth = 8.0\n"
                       "termination = 1.0\ntransfer = [{ hu = [-400.0, -100.0], color = [1.0, 0.5, 0.5], opacity = 0.5 }]\n",
       slab_mean_depth(250.0 / 175.0, 550.0 / 175.0, 0.5)},
  };
}

TEST(Experiment, ProbedDepthOfBehindTheWallModelsIsTheAnalyticDepthOnBothPaths) {
  // Tolerance 0.05 mm: the trilinear interpolation of the radial field on a 1 mm grid and
  // its kinks at the plateau (a few hundredths of a mm), and the hit's own distance from
  // the analytic iso-surface.
  TempDir dir;
  const fs::path volume = write_walled_ball(dir.path());
  for (const ProbeCase& c : probe_cases()) {
    const std::string text = ball_scene(volume) + c.scene;
    Timings timings;
    CompareSession session(
        [&](const std::vector<std::string>& sets) { return parse_scene(text, "probe.toml", dir.path(), sets); },
        timings);
    for (RenderPath path : {RenderPath::kMesh, RenderPath::kImplicit}) {
      const PathRun run = session.run(session.load({}), path);
      const int channel = run.film.find_channel("probe_depth");
      ASSERT_GE(channel, 0) << c.name;
      std::size_t found = 0;
      double worst = 0.0;
      for (float d : run.film.channel(channel).data) {
        if (!std::isfinite(d)) continue;
        ++found;
        worst = std::max(worst, std::abs(double(d) - c.depth_mm));
      }
      EXPECT_EQ(found, run.film.pixel_count()) << c.name << ", " << run.label << ": every pixel sees the wall";
      EXPECT_LT(worst, 0.05) << c.name << ", " << run.label << ": analytic depth " << c.depth_mm << " mm";
    }
    // The experiment's probe_depth channel: a coarse step against the fine-step reference.
    ExperimentOptions o;
    o.sweeps = {parse_sweep("render.path=mesh,implicit")};
    const ExperimentResult x = run_experiment(session, o);
    ASSERT_EQ(x.rows.size(), 2u);
    for (const ExperimentRow& row : x.rows) {
      ASSERT_TRUE(row.errors.count("probe_depth")) << c.name << ", " << row.candidate.label;
      const ChannelError& e = row.errors.at("probe_depth");
      EXPECT_EQ(e.count, 40u * 32u) << c.name;
      EXPECT_EQ(e.only_candidate + e.only_reference, 0u) << c.name;
      EXPECT_LT(e.max, 0.1) << c.name << ", " << row.candidate.label << ": both near the analytic depth";
    }
  }
}

TEST(Experiment, ProbedDepthErrorFollowsTheProbeStep) {
  // Threshold projection on the walled ball: the crossing is interpolated between the
  // two samples that bracket it, exact on a linear profile, so what a 1.3 mm step leaves
  // is the bend of the trilinear field across its bracket (thousandths of a mm) and a
  // 0.1 mm step about a hundred times less; the channel measures both.
  TempDir dir;
  const fs::path volume = write_walled_ball(dir.path());
  const std::string text = ball_scene(volume) + probe_cases()[0].scene;
  Timings timings;
  CompareSession session(
      [&](const std::vector<std::string>& sets) { return parse_scene(text, "probe.toml", dir.path(), sets); },
      timings);
  ExperimentOptions o;
  o.sweeps = {parse_sweep("threshold_projection.step=1.3,0.1")};
  o.reference = RenderPath::kMesh;
  const ExperimentResult x = run_experiment(session, o);
  ASSERT_EQ(x.rows.size(), 2u);
  const ChannelError& coarse = x.rows[0].errors.at("probe_depth");
  const ChannelError& fine = x.rows[1].errors.at("probe_depth");
  EXPECT_LT(fine.rmse, 0.001);
  EXPECT_GT(coarse.rmse, 10.0 * fine.rmse);
  EXPECT_LT(coarse.max, 0.05) << "the linear interpolation between the bracketing samples";
  const nlohmann::json j = experiment_json(x);
  EXPECT_TRUE(j["rows"][0]["errors"].contains("probe_depth"));
  EXPECT_NE(experiment_csv(x).find("probe_depth_rmse"), std::string::npos);
}

}  // namespace
}  // namespace colonray
