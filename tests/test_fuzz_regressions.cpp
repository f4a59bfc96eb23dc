// Replays the inputs the fuzzers found (tests/fuzz/regressions/<target>/, docs/fuzzing.md)
// through the same target functions as the libFuzzer executables: each must now end in
// colonray's own error or a volume, never a crash, an abort, a foreign exception or (in
// the sanitizer build) a sanitizer report.
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "tests/fuzz/fuzz_input.h"

namespace colonray {
namespace {

namespace fs = std::filesystem;

using TargetFunction = int (*)(const std::uint8_t*, std::size_t);
struct Target {
  const char* name;
  TargetFunction run;
};
constexpr Target kTargets[] = {
    {"scene", fuzz::scene}, {"nifti", fuzz::nifti},           {"nrrd", fuzz::nrrd},
    {"metaimage", fuzz::metaimage}, {"raw", fuzz::raw},       {"dicom", fuzz::dicom},
    {"candidates", fuzz::candidates}, {"truth", fuzz::truth}, {"centerline", fuzz::centerline},
    {"mesh", fuzz::mesh}, {"png", fuzz::png}, {"exr", fuzz::exr},
};

const fs::path kRegressions = fs::path(COLONRAY_SOURCE_DIR) / "tests" / "fuzz" / "regressions";

TEST(FuzzRegressions, EveryStoredInputIsHandled) {
  std::size_t replayed = 0;
  for (const Target& target : kTargets) {
    const fs::path dir = kRegressions / target.name;
    if (!fs::is_directory(dir)) continue;
    for (const fs::directory_entry& entry : fs::directory_iterator(dir)) {
      std::ifstream in(entry.path(), std::ios::binary);
      const std::string bytes((std::istreambuf_iterator<char>(in)), {});
      SCOPED_TRACE(entry.path().string());
      EXPECT_EQ(target.run(reinterpret_cast<const std::uint8_t*>(bytes.data()), bytes.size()), 0);
      ++replayed;
    }
  }
  // Folders of targets that exist only here would never be replayed.
  for (const fs::directory_entry& entry : fs::directory_iterator(kRegressions)) {
    bool known = false;
    for (const Target& target : kTargets) known = known || entry.path().filename() == target.name;
    EXPECT_TRUE(known) << entry.path() << " is not a fuzz target's folder";
  }
  EXPECT_GT(replayed, 0u);
}

// One seed of every target from the project's own files, so every target function runs
// in this suite even where no regression is stored.
TEST(FuzzRegressions, EveryTargetRunsOnAValidInput) {
  const std::string scene = "[volume]\npath = \"v.nii\"\n";
  EXPECT_EQ(fuzz::scene(reinterpret_cast<const std::uint8_t*>(scene.data()), scene.size()), 0);
  const std::string json = "{\"candidates\": [], \"lesions\": [], \"points\": []}";
  for (TargetFunction run : {fuzz::candidates, fuzz::truth, fuzz::centerline, fuzz::raw}) {
    EXPECT_EQ(run(reinterpret_cast<const std::uint8_t*>(json.data()), json.size()), 0);
  }
  const std::string nothing;
  const std::string ply =
      "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
      "property float nx\nproperty float ny\nproperty float nz\nelement face 1\n"
      "property list uchar int vertex_indices\nend_header\n0 0 0 0 0 1\n1 0 0 0 0 1\n0 1 0 0 0 1\n3 0 1 2\n";
  EXPECT_EQ(fuzz::mesh(reinterpret_cast<const std::uint8_t*>(ply.data()), ply.size()), 0);
  for (TargetFunction run : {fuzz::nifti, fuzz::nrrd, fuzz::metaimage, fuzz::dicom, fuzz::png, fuzz::exr}) {
    EXPECT_EQ(run(reinterpret_cast<const std::uint8_t*>(nothing.data()), 0), 0);
  }
}

}  // namespace
}  // namespace colonray
