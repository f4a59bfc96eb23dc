// End-to-end tests of the colonray executable: exit codes, messages, files written.
#include <sys/wait.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "src/io/image_io.h"
#include "tests/cli_runner.h"
#include "tests/temp_dir.h"

namespace colonray {
namespace {

namespace fs = std::filesystem;

using Result = CliResult;

// Runs `colonray <args>` in `dir` through the shell.
Result run(const std::string& args, const fs::path& dir = fs::temp_directory_path()) { return run_colonray(args, dir); }

constexpr const char* kSmallScene = R"(
[volume.phantom]
size = "small"
seed = 4

[camera]
position = [0.0, 0.0, -25.0]
look_at = [0.0, 0.0, 20.0]
width = 48
height = 32

[output]
image = "out/small.png"
aovs = ["depth", "normal"]
)";

bool contains(const std::string& text, const std::string& part) { return text.find(part) != std::string::npos; }

TEST(Cli, RenderWritesImageAndAovsAndATimingSummary) {
  TempDir dir;
  std::ofstream(dir.path() / "s.toml") << kSmallScene;
  const Result r = run("render s.toml", dir.path());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_TRUE(contains(r.output, "wrote out/small.png and out/small.exr (48 x 32, mesh path)")) << r.output;
  EXPECT_TRUE(contains(r.output, "timing summary")) << r.output;
  const Image png = read_image(dir.path() / "out/small.png");
  EXPECT_EQ(png.width, 48);
  EXPECT_EQ(png.height, 32);
  const Image exr = read_image(dir.path() / "out/small.exr");
  EXPECT_EQ(exr.channels, 4);  // depth, normal.x/y/z
}

TEST(Cli, OutputOptionAndOverridesWin) {
  TempDir dir;
  std::ofstream(dir.path() / "s.toml") << kSmallScene;
  const Result r = run("-q render s.toml -o x/y.png --set camera.width=20 --set output.aovs=[]", dir.path());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_FALSE(contains(r.output, "timing summary")) << "-q silences it";
  EXPECT_EQ(read_image(dir.path() / "x/y.png").width, 20);
  EXPECT_FALSE(fs::exists(dir.path() / "x/y.exr"));
}

TEST(Cli, BadSceneIsExitTwoWithFileLineAndNoOutput) {
  TempDir dir;
  std::ofstream(dir.path() / "bad.toml") << std::string(kSmallScene) + "\n[camera2]\n";
  Result r = run("render bad.toml", dir.path());
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_TRUE(contains(r.output, "bad.toml:16:2: unknown key camera2")) << r.output;
  EXPECT_FALSE(fs::exists(dir.path() / "out"));

  std::ofstream(dir.path() / "s.toml") << kSmallScene;
  r = run("render s.toml --set camera.fov=-3", dir.path());
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_TRUE(contains(r.output, "--set camera.fov=-3: camera.fov: expected a number in (0, 180), got -3")) << r.output;

  r = run("render missing.toml", dir.path());
  EXPECT_NE(r.exit_code, 0);
  EXPECT_TRUE(contains(r.output, "missing.toml")) << r.output;
}

TEST(Cli, UnwritableOutputFailsWithoutPartialFiles) {
  TempDir dir;
  std::ofstream(dir.path() / "s.toml") << kSmallScene;
  std::ofstream(dir.path() / "blocker") << "x";
  const Result r = run("render s.toml -o blocker/img.png", dir.path());
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_TRUE(contains(r.output, "blocker/img.png")) << r.output;
  std::size_t entries = 0;
  for ([[maybe_unused]] const auto& e : fs::directory_iterator(dir.path())) ++entries;
  EXPECT_EQ(entries, 2u);  // s.toml and blocker only
}

TEST(Cli, MeshExportsThePly) {
  TempDir dir;
  std::ofstream(dir.path() / "s.toml") << kSmallScene;
  const Result r = run("mesh s.toml -o colon.ply", dir.path());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_TRUE(contains(r.output, "wrote colon.ply (")) << r.output;
  std::ifstream ply(dir.path() / "colon.ply", std::ios::binary);
  std::string magic;
  std::getline(ply, magic);
  EXPECT_EQ(magic, "ply");
}

TEST(Cli, MeshExportsAttributesToVtpAndRefusesUnknownOnes) {
  TempDir dir;
  std::ofstream(dir.path() / "s.toml") << kSmallScene;
  Result r = run("mesh s.toml -o colon.vtp --attributes shape_index,curvedness", dir.path());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  std::ifstream vtp(dir.path() / "colon.vtp");
  const std::string text((std::istreambuf_iterator<char>(vtp)), std::istreambuf_iterator<char>());
  EXPECT_TRUE(contains(text, "Name=\"shape_index\"")) << text.substr(0, 2000);
  EXPECT_TRUE(contains(text, "Name=\"curvedness\""));
  EXPECT_TRUE(contains(text, "Name=\"SPACE\""));  // field data read by 3D Slicer
  r = run("mesh s.toml -o colon2.ply --attributes wall_colour", dir.path());
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_TRUE(contains(r.output, "wall_colour")) << r.output;
  EXPECT_FALSE(fs::exists(dir.path() / "colon2.ply"));
}

TEST(Cli, PhantomWritesVolumeAndTruthThatInfoDescribes) {
  TempDir dir;
  Result r = run("phantom --size small --seed 9 -o ph.nii.gz --truth truth.json", dir.path());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_TRUE(fs::exists(dir.path() / "ph.nii.gz"));
  EXPECT_TRUE(fs::exists(dir.path() / "truth.json"));
  r = run("info ph.nii.gz", dir.path());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_TRUE(contains(r.output, "dimensions: 128 x 128 x 110 voxels")) << r.output;
  EXPECT_TRUE(contains(r.output, "spacing:    0.7 x 0.7 x 1 mm")) << r.output;
  r = run("info nothing.nii", dir.path());
  EXPECT_NE(r.exit_code, 0);
  EXPECT_TRUE(contains(r.output, "nothing.nii")) << r.output;
}

TEST(Cli, UsageErrorsAreReported) {
  EXPECT_NE(run("").exit_code, 0);
  EXPECT_NE(run("frobnicate").exit_code, 0);
  const Result r = run("phantom --size huge -o x.nii");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_TRUE(contains(r.output, "huge")) << r.output;
  EXPECT_EQ(run("--version").exit_code, 0);
}

TEST(Cli, BuiltInDefaultSceneRenders) {
  TempDir dir;
  const Result r = run("render --set camera.width=64 --set camera.height=64", dir.path());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_TRUE(contains(r.output, "wrote out/default.png")) << r.output;
  const Image png = read_image(dir.path() / "out/default.png");
  // The camera looks at the colon wall: the centre pixel is lit wall, not background.
  EXPECT_GT(png.at(32, 32, 0), 0.2f);
}

// The small phantom along its centerline; no pose needed (the fly-through supplies it).
constexpr const char* kFlyScene = R"(
[volume.phantom]
size = "small"
seed = 4

[camera]
fov = 90
width = 24
height = 16
)";

TEST(Cli, CenterlineWritesPointsWithRadiiInsideTheLumen) {
  TempDir dir;
  std::ofstream(dir.path() / "s.toml") << kFlyScene;
  const Result r = run("centerline s.toml -o cl/path.json", dir.path());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  std::ifstream in(dir.path() / "cl/path.json");
  const nlohmann::json json = nlohmann::json::parse(in);
  const nlohmann::json& points = json.at("points");
  ASSERT_GT(points.size(), 20u) << "the small phantom's colon is tens of mm long at 1 mm steps";
  std::vector<double> radii;
  for (const nlohmann::json& p : points) {
    EXPECT_EQ(p.at("position").size(), 3u);
    radii.push_back(p.at("radius").get<double>());
    EXPECT_GT(radii.back(), 0.0);  // strictly inside the lumen, also near the blind ends
  }
  // The radius is the clearance to the nearest wall, folds and polyps included, so it
  // lies below the tube radius of the truth but not far below it (folds rise 3-8 mm).
  ASSERT_EQ(run("-q phantom --size small --seed 4 -o v.nii.gz --truth t.json", dir.path()).exit_code, 0);
  std::ifstream truth_in(dir.path() / "t.json");
  const nlohmann::json truth = nlohmann::json::parse(truth_in);
  std::vector<double> truth_radii;
  for (const nlohmann::json& p : truth.at("centerline")) {
    truth_radii.push_back(p.at("radius").get<double>());
  }
  const auto median = [](std::vector<double> v) {
    std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2), v.end());
    return v[v.size() / 2];
  };
  EXPECT_LT(median(radii), median(truth_radii));
  EXPECT_GT(median(radii), median(truth_radii) - 8.0);
}

TEST(Cli, FlythroughWritesNumberedFramesAndSideBySideDoublesTheWidth) {
  TempDir dir;
  std::ofstream(dir.path() / "s.toml") << kFlyScene;
  Result r = run("flythrough s.toml -o f --frames 3 --no-video", dir.path());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_TRUE(contains(r.output, "wrote 3 frames to f")) << r.output;
  // Mesh and BVH are built once for the whole fly-through, not per frame.
  EXPECT_TRUE(contains(r.output, "1 run, 2 reused")) << r.output;
  for (int i = 0; i < 3; ++i) {
    const Image frame = read_image(dir.path() / ("f/frame_0000" + std::to_string(i) + ".png"));
    EXPECT_EQ(frame.width, 24);
    EXPECT_EQ(frame.height, 16);
  }
  EXPECT_FALSE(fs::exists(dir.path() / "f/frame_00003.png"));
  r = run("flythrough s.toml -o g --frames 2 --no-video --side-by-side s.toml", dir.path());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const Image pair = read_image(dir.path() / "g/frame_00000.png");
  EXPECT_EQ(pair.width, 48);
  // Both halves render the same scene: identical pixels.
  for (int y = 0; y < pair.height; ++y) {
    for (int x = 0; x < 24; ++x) EXPECT_EQ(pair.at(x, y, 1), pair.at(x + 24, y, 1));
  }
}

// The timing summary's stage lines: "  <stage>  <seconds> s  (<runs> runs, <reused> reused)",
// the parenthesis absent for one run that nothing reused.
struct StageLine {
  int runs = 1;
  int reused = 0;
};
std::map<std::string, StageLine> stage_lines(const std::string& output) {
  std::map<std::string, StageLine> stages;
  std::istringstream in(output.substr(output.find("timing summary:")));
  std::string line;
  std::getline(in, line);
  const std::regex pattern(R"(^  (\S.*\S)\s+[0-9.]+ s(?:  \((\d+) runs?(?:, (\d+) reused)?\))?$)");
  while (std::getline(in, line)) {
    std::smatch m;
    if (!std::regex_match(line, m, pattern)) continue;
    StageLine s;
    if (m[2].matched) s.runs = std::stoi(m[2]);
    if (m[3].matched) s.reused = std::stoi(m[3]);
    stages[m[1]] = s;
  }
  return stages;
}

// The promises of docs/cli.md for flythrough: --step spaces the frames by arc length, the
// volume, mesh and BVH are built once for all frames (read from the stage lines, not a
// substring anywhere), and the MP4 holds every frame. A plausible bug: a Pipeline per frame,
// which rebuilds the BVH every frame and still writes the right images.
TEST(Cli, FlythroughStepBuildsEveryStageOnceAndWritesTheVideo) {
  TempDir dir;
  std::ofstream(dir.path() / "s.toml") << kFlyScene;
  const Result r = run("flythrough s.toml -o f --step 20", dir.path());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  std::smatch m;
  ASSERT_TRUE(std::regex_search(r.output, m, std::regex(R"(wrote (\d+) frames to f \(([0-9.]+) mm of centerline\))")))
      << r.output;
  const int frames = std::stoi(m[1]);
  const double length = std::stod(m[2]);
  EXPECT_EQ(frames, static_cast<int>(std::floor(length / 20.0 + 1e-9)) + 1) << "one frame every 20 mm from 0";
  EXPECT_GE(frames, 3);
  for (int i = 0; i < frames; ++i) EXPECT_TRUE(fs::exists(dir.path() / ("f/frame_0000" + std::to_string(i) + ".png")));
  const auto stages = stage_lines(r.output);
  for (const char* stage : {"volume", "marching cubes", "bvh build", "centerline"}) {
    ASSERT_TRUE(stages.count(stage)) << stage << " missing from\n" << r.output;
    EXPECT_EQ(stages.at(stage).runs, 1) << stage << " was built more than once\n" << r.output;
  }
  EXPECT_FALSE(stages.count("mesh build")) << "plain frames need no OpenMesh surface\n" << r.output;
  EXPECT_EQ(stages.at("bvh build").reused, frames - 1) << r.output;
  ASSERT_TRUE(stages.count("trace + shade"));
  EXPECT_EQ(stages.at("trace + shade").runs, frames);
  // The MP4 (ffmpeg is a declared dependency): every frame, at the frame size.
  ASSERT_TRUE(fs::exists(dir.path() / "f/flythrough.mp4")) << r.output;
  const std::string probe = "ffprobe -v error -count_frames -select_streams v:0 -show_entries "
                            "stream=nb_read_frames,width,height -of csv=p=0 '" +
                            (dir.path() / "f/flythrough.mp4").string() + "'";
  FILE* pipe = ::popen(probe.c_str(), "r");
  ASSERT_NE(pipe, nullptr);
  std::array<char, 256> buffer{};
  std::string info;
  while (std::fgets(buffer.data(), static_cast<int>(buffer.size()), pipe)) info += buffer.data();
  ASSERT_EQ(::pclose(pipe), 0) << probe;
  EXPECT_EQ(info, "24,16," + std::to_string(frames) + "\n") << probe;
}

TEST(Cli, FlythroughRefusesTheFlattenedWallNamingTheKey) {
  TempDir dir;
  std::ofstream(dir.path() / "s.toml") << kFlyScene;
  const Result r = run("flythrough s.toml -o f --frames 2 --no-video --set camera.type='flattened_wall'", dir.path());
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_TRUE(contains(r.output, "camera.type")) << r.output;
  EXPECT_FALSE(fs::exists(dir.path() / "f/frame_00000.png"));
}

TEST(Cli, FlattenedWallAndUnfoldedCubeRender) {
  TempDir dir;
  std::ofstream(dir.path() / "s.toml") << kFlyScene;
  Result r = run("render s.toml -o wall.png --set camera.type='flattened_wall' --set camera.columns=90", dir.path());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const Image wall = read_image(dir.path() / "wall.png");
  // The scene default scales the grid to square pixels of wall (about as many pixels as
  // the 90-column grid has nodes); straight, unscaled rays keep one column per angle.
  EXPECT_GT(wall.width, 20);
  EXPECT_GT(wall.height, 20) << "the small phantom's centerline, one row per mm";
  r = run("render s.toml -o straight.png --set camera.type='flattened_wall' --set camera.columns=90 "
          "--set camera.rays='straight' --set camera.area_scaling=false",
          dir.path());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_EQ(read_image(dir.path() / "straight.png").width, 90);
  r = run("render s.toml -o cube.png --set camera.type='unfolded_cube' --set camera.face_size=8 "
          "--set camera.position=[0,0,-25] --set camera.look_at=[0,0,20]",
          dir.path());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const Image cube = read_image(dir.path() / "cube.png");
  EXPECT_EQ(cube.width, 32);
  EXPECT_EQ(cube.height, 24);
  // Both cameras work on the implicit path too, and see the same wall.
  r = run("render s.toml -o wall_implicit.png --path implicit --set camera.type='flattened_wall' "
          "--set camera.columns=90",
          dir.path());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const Image wall_implicit = read_image(dir.path() / "wall_implicit.png");
  ASSERT_EQ(wall_implicit.width, wall.width);
  ASSERT_EQ(wall_implicit.height, wall.height);
  double difference = 0.0;
  for (int y = 0; y < wall.height; ++y) {
    for (int x = 0; x < wall.width; ++x) difference += std::abs(wall.at(x, y, 1) - wall_implicit.at(x, y, 1));
  }
  EXPECT_LT(difference / (wall.width * wall.height), 0.03) << "mean |green difference| of the two paths";
}

TEST(Cli, LegendIsWrittenForCurvatureAndRefusedForViewForumBeforeRendering) {
  TempDir dir;
  std::ofstream(dir.path() / "s.toml") << kSmallScene;
  // Beside the image by default, or where output.legend says.
  Result r = run("render s.toml -o c.png --set output.aovs=[] --set shading.model='curvature' "
                 "--set shading.coloring='curvedness'",
                 dir.path());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_TRUE(contains(r.output, "legend c.legend.png: curvedness (1/mm), ticks 0.00 0.05")) << r.output;
  r = run("render s.toml -o c.png --set output.aovs=[] --set shading.model='curvature' "
          "--set shading.coloring='curvedness' --set output.legend='legends/c.png'",
          dir.path());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const Image legend = read_image(dir.path() / "legends/c.png");
  EXPECT_EQ(legend.width, 512 + 2 * 32);
  // The left end of the bar is the map's lightest colour (flat wall), the right end dark.
  const int bar_y = legend.height / 2;
  EXPECT_GT(legend.at(32 + 2, bar_y, 0), legend.at(legend.width - 32 - 3, bar_y, 0));
  r = run("render s.toml -o v.png --set output.legend='v_legend.png'", dir.path());
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_TRUE(contains(r.output, "output.legend")) << r.output;
  EXPECT_FALSE(fs::exists(dir.path() / "v.png")) << "refused before rendering";
  EXPECT_FALSE(fs::exists(dir.path() / "v_legend.png"));
  // ViewForum colours by no value: no legend beside its image.
  ASSERT_EQ(run("render s.toml -o w.png --set output.aovs=[]", dir.path()).exit_code, 0);
  EXPECT_FALSE(fs::exists(dir.path() / "w.legend.png"));
}

// --- colonray compare ---

TEST(Cli, CompareWritesTheReportAndPrintsTheTables) {
  TempDir dir;
  std::ofstream(dir.path() / "s.toml") << kSmallScene;
  const Result r = run("compare s.toml --report rep --sweep surface.step=1,2 --no-cache -q", dir.path());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  for (const char* part : {"hit mismatch", "depth error, voxels", "normal error, degrees", "PSNR", "marching cubes",
                           "min/max bricks", "bvh build", "experiment surface.step"}) {
    EXPECT_TRUE(contains(r.output, part)) << part << " missing in:\n" << r.output;
  }
  for (const char* name : {"report.html", "metrics.json", "sweep.csv", "sweep.png", "mesh.png", "implicit.png",
                           "difference.png"}) {
    EXPECT_TRUE(fs::is_regular_file(dir.path() / "rep" / name)) << name;
  }
  std::ifstream html(dir.path() / "rep" / "report.html");
  const std::string text((std::istreambuf_iterator<char>(html)), std::istreambuf_iterator<char>());
  EXPECT_TRUE(contains(text, "src=\"data:image/png;base64,")) << "images are embedded";
  std::ifstream json(dir.path() / "rep" / "metrics.json");
  const std::string metrics((std::istreambuf_iterator<char>(json)), std::istreambuf_iterator<char>());
  EXPECT_TRUE(contains(metrics, "\"depth_error_vox\"")) << metrics;
  // Without --report nothing is written.
  const Result p = run("compare s.toml -q", dir.path());
  ASSERT_EQ(p.exit_code, 0) << p.output;
  EXPECT_TRUE(contains(p.output, "depth error, mm")) << p.output;
}

TEST(Cli, CompareBadSweepIsExitTwoAndLeavesNoReport) {
  TempDir dir;
  std::ofstream(dir.path() / "s.toml") << kSmallScene;
  struct Case {
    const char* sweep;
    const char* message;  // part of the error message
  };
  for (const Case& c : {Case{"surface.step", "--sweep surface.step"}, Case{"step=1,2", "section.key"},
                        Case{"surface.step=1,,2", "empty"}, Case{"surface.nope=1,2", "nope"},
                        Case{"surface.step=1,0", "surface.step"}, Case{"implicit.mode=exact,newton", "newton"},
                        Case{"surface.step=1 --sweep surface.step=2", "swept twice"},
                        Case{"surface.step=1 --reference exact", "--reference exact"},
                        Case{"surface.step=1 --seeds 0", "--seeds 0"},
                        Case{"surface.step=1 --target-error 0", "--target-error 0"},
                        Case{"surface.step=1 --reference-ao-se 0", "--reference-ao-se"}}) {
    const Result r = run(std::string("compare s.toml --report rep --sweep ") + c.sweep, dir.path());
    EXPECT_EQ(r.exit_code, 2) << c.sweep << ": " << r.output;
    EXPECT_TRUE(contains(r.output, c.message)) << c.sweep << ": " << r.output;
    EXPECT_FALSE(fs::exists(dir.path() / "rep")) << c.sweep << " left a report folder";
  }
}

}  // namespace
}  // namespace colonray
