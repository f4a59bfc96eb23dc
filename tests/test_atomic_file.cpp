// OutputTransaction: the outputs of one command appear all together or not at all.
#include "src/core/atomic_file.h"

#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>

#include <gtest/gtest.h>

#include "src/core/errors.h"
#include "tests/temp_dir.h"

namespace colonray {
namespace {

namespace fs = std::filesystem;

std::string read(const fs::path& p) {
  std::ifstream in(p);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

std::size_t entries(const fs::path& dir) {
  std::size_t n = 0;
  for ([[maybe_unused]] const auto& e : fs::recursive_directory_iterator(dir)) ++n;
  return n;
}

TEST(OutputTransaction, CommitPlacesEveryOutputAndReplacesOldOnes) {
  TempDir dir;
  std::ofstream(dir.path() / "b.txt") << "old";
  {
    OutputTransaction out;
    std::ofstream(out.add(dir.path() / "new/a.nii.gz")) << "A";
    std::ofstream(out.add(dir.path() / "b.txt")) << "B";
    EXPECT_FALSE(fs::exists(dir.path() / "new/a.nii.gz")) << "nothing is in place before commit()";
    EXPECT_EQ(read(dir.path() / "b.txt"), "old");
    out.commit();
  }
  EXPECT_EQ(read(dir.path() / "new/a.nii.gz"), "A");
  EXPECT_EQ(read(dir.path() / "b.txt"), "B");
  EXPECT_EQ(entries(dir.path()), 3u) << "no temporary or backup is left";
}

TEST(OutputTransaction, TemporariesKeepEveryExtension) {
  TempDir dir;
  OutputTransaction out;
  const fs::path temp = out.add(dir.path() / "scan.nii.gz");
  const std::string name = temp.filename().string();
  EXPECT_EQ(name.substr(name.size() - 7), ".nii.gz") << name;  // writers choose the format by it
  EXPECT_EQ(name[0], '.');
}

// A plausible bug: a command that failed half-way leaves its first outputs, or the
// folders it created, behind.
TEST(OutputTransaction, WithoutCommitNothingRemainsNotEvenTheFolders) {
  TempDir dir;
  std::ofstream(dir.path() / "keep.txt") << "keep";
  {
    OutputTransaction out;
    std::ofstream(out.add(dir.path() / "x/y/image.png")) << "png";
    std::ofstream(out.add(dir.path() / "keep.txt")) << "replaced";
    // The command fails here: no commit().
  }
  EXPECT_FALSE(fs::exists(dir.path() / "x"));
  EXPECT_EQ(read(dir.path() / "keep.txt"), "keep");
  EXPECT_EQ(entries(dir.path()), 1u);
}

TEST(OutputTransaction, AFolderWhereAFileGoesIsRefusedBeforeAnythingIsWritten) {
  TempDir dir;
  fs::create_directories(dir.path() / "image.exr");
  std::ofstream(dir.path() / "blocker") << "file";
  OutputTransaction out;
  EXPECT_THROW((void)out.add(dir.path() / "image.exr"), IoError);
  EXPECT_THROW((void)out.add(dir.path() / "blocker/legend.png"), IoError);
  EXPECT_THROW((void)out.add(dir.path() / "blocker", OutputTransaction::Kind::kFolder), IoError);
}

TEST(OutputTransaction, ATargetThatBecameAFolderFailsTheCommitAndChangesNothing) {
  TempDir dir;
  std::ofstream(dir.path() / "a.txt") << "old a";
  OutputTransaction out;
  std::ofstream(out.add(dir.path() / "a.txt")) << "new a";
  const fs::path b_temp = out.add(dir.path() / "b.txt");
  std::ofstream(b_temp) << "new b";
  // b's target becomes a non-empty folder after add(): its rename must fail, and a.txt
  // must be the old one again.
  fs::create_directories(dir.path() / "b.txt" / "inside");
  EXPECT_THROW(out.commit(), IoError);
  EXPECT_EQ(read(dir.path() / "a.txt"), "old a");
  EXPECT_TRUE(fs::is_directory(dir.path() / "b.txt" / "inside"));
}

}  // namespace
}  // namespace colonray
