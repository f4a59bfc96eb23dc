// The command line's failure contract (docs/cli.md "Exit codes"), one table row per
// documented failure: the exact exit code (2 bad input, 1 runtime or I/O failure), a
// message naming the file, key or option, and the working folder left exactly as it was
// — no partial output, no temporary file, no folder created — also when the command
// fails after it has written its first output (an image written, then the EXR, the
// legend or the truth file blocked).
#include <cctype>
#include <filesystem>
#include <fstream>
#include <map>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "src/core/errors.h"
#include "tests/cli_runner.h"
#include "tests/temp_dir.h"

namespace colonray {
namespace {

namespace fs = std::filesystem;

constexpr const char* kScene = R"(
[volume.phantom]
size = "small"
seed = 4

[camera]
position = [0.0, 0.0, -25.0]
look_at = [0.0, 0.0, 20.0]
width = 24
height = 16

[output]
image = "out/s.png"
aovs = ["depth"]
)";

// Every entry below `dir` (relative path -> size, -1 for a folder), so a test can see that
// a failed command added, removed or changed nothing.
std::map<std::string, std::intmax_t> listing(const fs::path& dir) {
  std::map<std::string, std::intmax_t> out;
  for (const auto& e : fs::recursive_directory_iterator(dir)) {
    const std::string rel = fs::relative(e.path(), dir).string();
    out[rel] = e.is_directory() ? -1 : static_cast<std::intmax_t>(e.file_size());
  }
  return out;
}

std::string describe(const std::map<std::string, std::intmax_t>& l) {
  std::string s;
  for (const auto& [name, size] : l) s += "  " + name + (size < 0 ? "/" : " (" + std::to_string(size) + " B)") + "\n";
  return s;
}

struct Failure {
  const char* what;      // the documented failure
  const char* args;      // colonray arguments, run in the prepared folder
  int exit_code;         // 1 or 2, as docs/cli.md promises
  const char* mentions;  // the message names this (file, key or option)
};

// The folder every row starts from: a small scene, a file that blocks any path through
// it, a folder where the render's EXR (out/s.exr) would go, a broken JSON and a folder
// named like a report file.
void prepare(const fs::path& dir) {
  std::ofstream(dir / "s.toml") << kScene;
  std::ofstream(dir / "bad.toml") << kScene << "\n[camera2]\n";
  std::ofstream(dir / "curv.toml") << kScene << "[shading]\nmodel = \"curvature\"\n";
  std::ofstream(dir / "blocker") << "not a folder";
  std::ofstream(dir / "broken.json") << "{\"candidates\": [";
  std::ofstream(dir / "s2.toml") << std::string(kScene).replace(std::string(kScene).find("out/s.png"), 9, "o2/s.png");
  fs::create_directories(dir / "o2" / "s.exr");  // a folder where the EXR must go
}

#define COLONRAY_LONG_NAME                                                                                   \
  "llllllllllllllllllllllllllllllllllllllllllllllllllllllllllllllllllllllllllllllllllllllllllllllllllllllllllll" \
  "llllllllllllllllllllllllllllllllllllllllllllllllllllllllllllllllllllllllllllllllllllllllllllllllllllllllllll" \
  "llllllllllllllllllllllll"
constexpr const char* kLongLegend =
    "render curv.toml -o img/c.png --set 'output.legend=\"img/" COLONRAY_LONG_NAME ".png\"'";

const Failure kFailures[] = {
    // Bad input: exit 2. The usage errors are CLI11's, mapped onto 2 (a plausible bug:
    // CLI11's own codes, 105-109, leak out).
    {"no command", "", 2, "command"},
    {"unknown command", "frobnicate", 2, "frobnicate"},
    {"unknown option", "render s.toml --frobnicate", 2, "--frobnicate"},
    {"negative --threads", "--threads -1 render s.toml", 2, "--threads"},
    {"unknown scene key", "render bad.toml", 2, "unknown key camera2"},
    {"--set out of range", "render s.toml --set camera.fov=-3", 2, "camera.fov"},
    {"--set of an unknown key", "render s.toml --set camera.zoom=2", 2, "camera.zoom"},
    {"unknown --path", "render s.toml --path photon", 2, "photon"},
    {"unknown phantom size", "phantom --size huge -o x.nii", 2, "huge"},
    {"unknown volume extension", "phantom --size small -o x.vol", 2, "x.vol"},
    {"unknown mesh attribute", "mesh s.toml -o m.ply --attributes wall_colour", 2, "wall_colour"},
    {"unknown mesh format", "mesh s.toml -o m.xyz", 2, "m.xyz"},
    {"unknown candidate kind", "candidates s.toml -o c.json --kind polyp", 2, "--kind polyp"},
    {"malformed candidates JSON", "evaluate broken.json broken.json", 2, "broken.json"},
    {"bad match radius", "evaluate broken.json broken.json --match-radius -1", 2, "--match-radius"},
    {"bad sweep", "compare s.toml --sweep camera.fov=", 2, "camera.fov"},
    {"legend for a shading without a colour map", "render s.toml --set 'output.legend=\"l.png\"'", 2,
     "output.legend"},
    // Runtime or I/O failure: exit 1, and nothing written — also what was already
    // written before the failing file (a plausible bug: the PNG of a render whose EXR
    // could not be written stays behind).
    {"missing scene file", "render missing.toml", 1, "missing.toml"},
    {"missing volume file", "info missing.nii.gz", 1, "missing.nii.gz"},
    {"image under a file", "render s.toml -o blocker/i.png", 1, "blocker/i.png"},
    {"EXR after the image blocked", "render s2.toml", 1, "o2/s.exr"},
    {"legend under a file", "render curv.toml -o img/c.png --set 'output.legend=\"blocker/l.png\"'", 1,
     "blocker/l.png"},
    // The legend's name is legal but its temporary's is too long for the file system
    // (NAME_MAX 255): it fails while writing, after the image and the EXR were written.
    {"legend write fails after the image and EXR", kLongLegend, 1, "legend"},
    {"mesh under a file", "mesh s.toml -o blocker/m.ply", 1, "blocker/m.ply"},
    {"phantom truth blocked after the volume", "phantom --size small -o ph/p.nii.gz --truth blocker/t.json", 1,
     "blocker/t.json"},
    {"candidates under a file", "candidates s.toml -o blocker/c.json", 1, "blocker/c.json"},
    {"centerline under a file", "centerline s.toml -o blocker/c.json", 1, "blocker/c.json"},
    {"report under a file", "compare s.toml --report blocker/r", 1, "blocker/r"},
    {"fly-through under a file", "flythrough s.toml -o blocker/f --frames 2 --no-video", 1, "blocker/f"},
};

class CliContract : public testing::TestWithParam<Failure> {};

TEST_P(CliContract, ExactExitCodeMessageAndNothingWritten) {
  const Failure& f = GetParam();
  TempDir dir;
  prepare(dir.path());
  const auto before = listing(dir.path());
  const CliResult r = run_colonray(std::string("-q ") + f.args, dir.path());
  EXPECT_EQ(r.exit_code, f.exit_code) << f.what << ": colonray " << f.args << "\n" << r.output;
  EXPECT_NE(r.output.find(f.mentions), std::string::npos)
      << f.what << ": the message should name '" << f.mentions << "'\n" << r.output;
  const auto after = listing(dir.path());
  EXPECT_EQ(after, before) << f.what << ": colonray " << f.args << " changed the folder.\nbefore:\n"
                           << describe(before) << "after:\n" << describe(after) << r.output;
}

std::string row_name(const testing::TestParamInfo<Failure>& info) {
  std::string name;
  for (const char c : std::string(info.param.what)) name += std::isalnum(static_cast<unsigned char>(c)) ? c : '_';
  return name;
}

INSTANTIATE_TEST_SUITE_P(DocumentedFailures, CliContract, testing::ValuesIn(kFailures), row_name);

// Exit code 3 belongs to bugs, which no input can trigger on purpose: the mapping main()
// applies to whatever ends a command is checked here. A plausible bug: InternalError
// derives from std::logic_error, not from colonray's Error, and a catch ordered by base
// class turns it into 1.
TEST(CliExitReport, EveryExceptionKindMapsToItsDocumentedCode) {
  EXPECT_EQ(exit_report(InvalidInput("x")).code, 2);
  EXPECT_EQ(exit_report(SceneError("s.toml:1:1: y")).code, 2);
  EXPECT_EQ(exit_report(IoError("f.png: cannot write")).code, 1);
  EXPECT_EQ(exit_report(std::bad_alloc()).code, 1);
  EXPECT_EQ(exit_report(std::runtime_error("z")).code, 1);
  const ExitReport bug = exit_report(InternalError("invariant"));
  EXPECT_EQ(bug.code, 3);
  EXPECT_EQ(bug.message, "colonray: internal error (please report): invariant");
  EXPECT_EQ(exit_report(std::bad_alloc()).message, "colonray: error: out of memory");
  EXPECT_EQ(exit_report(IoError("f.png: cannot write")).message, "colonray: error: f.png: cannot write");
}

}  // namespace
}  // namespace colonray
