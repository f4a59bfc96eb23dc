// Results do not depend on --threads (docs/cli.md), checked through the command line:
// the same command at 1 and at 2 threads writes byte-identical files. --threads runs the
// command in a task arena of exactly that many slots, so two threads really run even on
// a one-core machine. A plausible bug this catches: a random stream or an accumulation
// order tied to the worker (per-thread RNG, a parallel reduce of floats in scheduling
// order, a vertex order that depends on which thread finished first).
#include <filesystem>
#include <fstream>
#include <iterator>
#include <regex>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "src/io/image_io.h"
#include "tests/cli_runner.h"
#include "tests/temp_dir.h"

namespace colonray {
namespace {

namespace fs = std::filesystem;

constexpr const char* kScene = R"(
[volume.phantom]
size = "small"
seed = 3

[camera]
position = [0.0, 0.0, -25.0]
look_at = [0.0, 0.0, 20.0]
width = 40
height = 32

[shadows]
light = "model"

[ao]
enabled = true
samples = 8
max_distance = 10.0
unit = "mm"
sequence = "random"

[output]
image = "out/s.png"
aovs = ["depth", "normal", "ao"]
)";

std::string bytes(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  EXPECT_TRUE(in) << p;
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

// Runs `args` at --threads 1 and --threads 2, each in a fresh folder with the scene, and
// byte-compares the listed outputs.
void expect_same_at_one_and_two_threads(const std::string& args, const std::vector<std::string>& outputs) {
  TempDir one, two;
  for (const fs::path& dir : {one.path(), two.path()}) std::ofstream(dir / "s.toml") << kScene;
  const CliResult r1 = run_colonray("-q --threads 1 " + args, one.path());
  const CliResult r2 = run_colonray("-q --threads 2 " + args, two.path());
  ASSERT_EQ(r1.exit_code, 0) << args << "\n" << r1.output;
  ASSERT_EQ(r2.exit_code, 0) << args << "\n" << r2.output;
  for (const std::string& name : outputs) {
    if (fs::path(name).extension() == ".exr") {
      // OpenEXR headers carry the write time: compare every channel of every pixel exactly.
      const Image a = read_image(one.path() / name), b = read_image(two.path() / name);
      EXPECT_EQ(a.channel_names, b.channel_names) << name;
      ASSERT_EQ(a.pixels.size(), b.pixels.size()) << name;
      std::size_t differ = 0;
      for (std::size_t i = 0; i < a.pixels.size(); ++i) {
        // NaN never appears (depth is +inf on a miss), so == is exact equality here.
        if (!(a.pixels[i] == b.pixels[i])) ++differ;
      }
      EXPECT_EQ(differ, 0u) << "colonray " << args << ": " << name << " differs between 1 and 2 threads";
      continue;
    }
    const std::string a = bytes(one.path() / name), b = bytes(two.path() / name);
    EXPECT_FALSE(a.empty()) << name;
    EXPECT_TRUE(a == b) << "colonray " << args << ": " << name << " differs between 1 and 2 threads ("
                        << a.size() << " vs " << b.size() << " bytes)";
  }
}

TEST(CliThreads, RenderWithShadowsAndAoIsByteIdentical) {
  expect_same_at_one_and_two_threads("render s.toml", {"out/s.png", "out/s.exr"});
}

TEST(CliThreads, ImplicitRenderIsByteIdentical) {
  expect_same_at_one_and_two_threads("render s.toml --path implicit -o out/i.png", {"out/i.png", "out/i.exr"});
}

TEST(CliThreads, CandidatesAreByteIdentical) {
  expect_same_at_one_and_two_threads("candidates s.toml -o c.json", {"c.json"});
}

TEST(CliThreads, MeshWithBakedAoAndCurvatureIsByteIdentical) {
  expect_same_at_one_and_two_threads("mesh s.toml -o m.ply --attributes ao,shape_index,curvedness", {"m.ply"});
}

// The worker threads a command ran with, from its timing summary's total line
// ("total  0.412 s  (2 threads, 0.23 CPU-s)"); -1 when the line is missing.
int threads_in_summary(const std::string& output) {
  std::smatch m;
  if (!std::regex_search(output, m, std::regex(R"(\n  total +[0-9.]+ s  \((\d+) threads?, [0-9.]+ CPU-s\)\n)"))) return -1;
  return std::stoi(m[1]);
}

// The scene's render.threads sets the worker count of the commands that run a scene, and
// --threads wins over it. A plausible bug: the key parsed and documented but never
// applied (the command runs on every hardware thread whatever the scene says).
TEST(CliThreads, SceneRenderThreadsBoundsTheCommandAndTheOptionWins) {
  TempDir dir;
  std::ofstream(dir.path() / "s.toml") << kScene;
  for (const std::string command : {"render s.toml -o one.png", "candidates s.toml -o c.json",
                                    "centerline s.toml -o line.json"}) {
    const CliResult scene_one = run_colonray(command + " --set render.threads=1", dir.path());
    ASSERT_EQ(scene_one.exit_code, 0) << command << "\n" << scene_one.output;
    EXPECT_EQ(threads_in_summary(scene_one.output), 1) << command << "\n" << scene_one.output;
    const CliResult scene_three = run_colonray(command + " --set render.threads=3", dir.path());
    ASSERT_EQ(scene_three.exit_code, 0) << command << "\n" << scene_three.output;
    EXPECT_EQ(threads_in_summary(scene_three.output), 3) << "an arena of exactly 3 slots, even on 2 cores\n"
                                                          << scene_three.output;
    const CliResult option = run_colonray("--threads 2 " + command + " --set render.threads=1", dir.path());
    ASSERT_EQ(option.exit_code, 0) << command << "\n" << option.output;
    EXPECT_EQ(threads_in_summary(option.output), 2) << "--threads wins\n" << option.output;
  }
}

}  // namespace
}  // namespace colonray
