#include "src/phantom/phantom_cache.h"

#include <cstdlib>
#include <cstring>
#include <fstream>
#include <functional>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "src/core/errors.h"
#include "src/core/hash.h"
#include "src/core/user_cache.h"
#include "tests/temp_dir.h"

namespace colonray {
namespace {

namespace fs = std::filesystem;

PhantomParams small_params(std::uint64_t seed = 3) {
  PhantomParams p;
  p.size = PhantomSize::kSmall;
  p.seed = seed;
  return p;
}

bool same_samples(const Volume& a, const Volume& b) {
  return a.size() == b.size() && a.geometry().dims == b.geometry().dims &&
         std::memcmp(a.samples().data(), b.samples().data(), a.size() * sizeof(float)) == 0;
}

std::vector<char> read_bytes(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

void write_bytes(const fs::path& file, const std::vector<char>& bytes) {
  std::ofstream out(file, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

// One generated phantom for the file-damage tests, and its cache entry's bytes.
class PhantomCacheFile : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    reference_ = new Phantom(make_phantom(small_params()));
    TempDir dir;
    PhantomCacheOutcome outcome{};
    (void)make_phantom_cached(small_params(), dir.path(), nullptr, nullptr, &outcome);
    entry_ = new std::vector<char>(read_bytes(phantom_cache_file(dir.path(), small_params())));
  }
  static void TearDownTestSuite() {
    delete reference_;
    delete entry_;
  }
  // Writes `bytes` as the cache entry, then reads through the cache: the outcome, and
  // whether the phantom equals the generated one.
  void expect_regenerated(const std::vector<char>& bytes, const std::string& what) {
    const fs::path file = phantom_cache_file(dir_.path(), small_params());
    fs::create_directories(dir_.path());
    write_bytes(file, bytes);
    PhantomCacheOutcome outcome{};
    const Phantom p = make_phantom_cached(small_params(), dir_.path(), nullptr, nullptr, &outcome);
    EXPECT_EQ(outcome, PhantomCacheOutcome::kInvalid) << what << ": the damaged entry was trusted";
    EXPECT_TRUE(same_samples(p.volume, reference_->volume)) << what;
    // The entry was rewritten whole: the next read is a hit with the right samples.
    EXPECT_EQ(read_bytes(file), *entry_) << what;
    const Phantom again = make_phantom_cached(small_params(), dir_.path(), nullptr, nullptr, &outcome);
    EXPECT_EQ(outcome, PhantomCacheOutcome::kHit) << what;
    EXPECT_TRUE(same_samples(again.volume, reference_->volume)) << what;
  }

  TempDir dir_;
  static Phantom* reference_;
  static std::vector<char>* entry_;
};
Phantom* PhantomCacheFile::reference_ = nullptr;
std::vector<char>* PhantomCacheFile::entry_ = nullptr;

TEST(PhantomCache, SecondCallReadsTheSamePhantomFromDisk) {
  TempDir dir;
  const PhantomParams p = small_params(5);
  const Phantom generated = make_phantom(p);
  PhantomCacheOutcome outcome{};
  Timings first;
  const Phantom a = make_phantom_cached(p, dir.path(), nullptr, &first, &outcome);
  EXPECT_EQ(outcome, PhantomCacheOutcome::kMiss);
  EXPECT_TRUE(fs::is_regular_file(phantom_cache_file(dir.path(), p)));
  Timings second;
  const Phantom b = make_phantom_cached(p, dir.path(), nullptr, &second, &outcome);
  EXPECT_EQ(outcome, PhantomCacheOutcome::kHit);
  EXPECT_TRUE(same_samples(a.volume, generated.volume));
  EXPECT_TRUE(same_samples(b.volume, generated.volume));
  EXPECT_EQ(b.volume.geometry().origin, generated.volume.geometry().origin);
  EXPECT_EQ(b.volume.geometry().spacing, generated.volume.geometry().spacing);
  EXPECT_EQ(truth_to_json(b.truth).dump(), truth_to_json(generated.truth).dump());
  // The hit did not generate: no voxel pass in its timings.
  for (const Timings::Entry& e : second.entries()) EXPECT_NE(e.stage, "phantom voxels");
  bool generated_first = false;
  for (const Timings::Entry& e : first.entries()) generated_first |= e.stage == "phantom voxels";
  EXPECT_TRUE(generated_first);
  // One file a phantom, nothing else left behind (no temporaries).
  int files = 0;
  for ([[maybe_unused]] const auto& e : fs::directory_iterator(dir.path())) ++files;
  EXPECT_EQ(files, 1);
}

TEST(PhantomCache, KeyHoldsEveryParameterAndTheFormat) {
  const PhantomParams base = small_params(1);
  const std::string key = phantom_cache_key(base);
  EXPECT_EQ(key, phantom_cache_key(small_params(1)));
  EXPECT_NE(key.find("format="), std::string::npos) << key;
  EXPECT_NE(key.find("generator="), std::string::npos) << key;
  const std::vector<std::pair<std::string, std::function<void(PhantomParams&)>>> changes = {
      {"size", [](PhantomParams& p) { p.size = PhantomSize::kDefault; }},
      {"seed", [](PhantomParams& p) { p.seed = 2; }},
      {"noise", [](PhantomParams& p) { p.noise_sigma_hu = 20.000000000000004; }},
      {"blur", [](PhantomParams& p) { p.blur_sigma_mm = 0.5; }},
      {"spacing.x", [](PhantomParams& p) { p.spacing.x = 0.8; }},
      {"spacing.y", [](PhantomParams& p) { p.spacing.y = 0.8; }},
      {"spacing.z", [](PhantomParams& p) { p.spacing.z = 0.9; }},
      {"position", [](PhantomParams& p) { p.position = PatientPosition::kProne; }},
      {"family", [](PhantomParams& p) { p.family = true; }},
  };
  const fs::path dir = "/cache";
  for (const auto& [name, change] : changes) {
    PhantomParams p = base;
    change(p);
    EXPECT_NE(phantom_cache_key(p), key) << name << " is not in the key: " << key;
    EXPECT_NE(phantom_cache_file(dir, p), phantom_cache_file(dir, base)) << name;
  }
}

TEST_F(PhantomCacheFile, FlippedSampleBitIsRegenerated) {
  std::vector<char> bytes = *entry_;
  bytes[bytes.size() / 2] ^= 0x10;
  expect_regenerated(bytes, "one flipped bit in the samples");
}

TEST_F(PhantomCacheFile, TruncatedFileIsRegenerated) {
  expect_regenerated(std::vector<char>(entry_->begin(), entry_->end() - 4), "4 bytes short");
  expect_regenerated(std::vector<char>(entry_->begin(), entry_->begin() + 30), "30 bytes");
  expect_regenerated({}, "empty");
}

TEST_F(PhantomCacheFile, TrailingBytesAreRegenerated) {
  std::vector<char> bytes = *entry_;
  bytes.insert(bytes.end(), {0, 0, 0, 0});
  expect_regenerated(bytes, "4 bytes too many");
}

TEST_F(PhantomCacheFile, ForeignHeaderIsRegenerated) {
  std::vector<char> bytes = *entry_;
  bytes[40] ^= 0x01;  // in the key line
  expect_regenerated(bytes, "a changed header byte");
  bytes = *entry_;
  const std::string magic = "colonray-phantom 1";
  ASSERT_EQ(std::string(bytes.begin(), bytes.begin() + static_cast<long>(magic.size())), magic);
  bytes[magic.size() - 1] = '0';  // another format version
  expect_regenerated(bytes, "format version 0");
}

TEST(PhantomCache, EmptyFolderDisablesAndUnwritableFolderStillGenerates) {
  PhantomCacheOutcome outcome{};
  const Phantom generated = make_phantom(small_params(4));
  EXPECT_TRUE(same_samples(make_phantom_cached(small_params(4), {}, nullptr, nullptr, &outcome).volume,
                           generated.volume));
  EXPECT_EQ(outcome, PhantomCacheOutcome::kDisabled);
  TempDir dir;
  const fs::path not_a_folder = dir.path() / "file";
  write_bytes(not_a_folder, {'x'});
  const Phantom p = make_phantom_cached(small_params(4), not_a_folder, nullptr, nullptr, &outcome);
  EXPECT_EQ(outcome, PhantomCacheOutcome::kMiss);
  EXPECT_TRUE(same_samples(p.volume, generated.volume));
  EXPECT_TRUE(fs::is_regular_file(not_a_folder));
}

TEST(PhantomCache, InvalidParamsThrowBeforeTouchingTheCache) {
  TempDir dir;
  PhantomParams p = small_params();
  p.spacing.x = -1.0;
  EXPECT_THROW(make_phantom_cached(p, dir.path() / "phantoms"), InvalidInput);
  EXPECT_FALSE(fs::exists(dir.path() / "phantoms"));
}

TEST(UserCache, FollowsXdgCacheHomeThenHome) {
  const char* xdg = std::getenv("XDG_CACHE_HOME");
  const char* home = std::getenv("HOME");
  const std::string saved_xdg = xdg ? xdg : "", saved_home = home ? home : "";
  ::setenv("XDG_CACHE_HOME", "/tmp/xdg", 1);
  EXPECT_EQ(default_phantom_cache_dir(), fs::path("/tmp/xdg/colonray/phantoms"));
  ::setenv("XDG_CACHE_HOME", "", 1);
  ::setenv("HOME", "/home/someone", 1);
  EXPECT_EQ(user_cache_dir(), fs::path("/home/someone/.cache/colonray"));
  ::unsetenv("HOME");
  EXPECT_TRUE(user_cache_dir().empty());
  EXPECT_TRUE(default_phantom_cache_dir().empty());
  if (xdg) ::setenv("XDG_CACHE_HOME", saved_xdg.c_str(), 1); else ::unsetenv("XDG_CACHE_HOME");
  if (home) ::setenv("HOME", saved_home.c_str(), 1);
}

TEST(Hash, Fnv1aMatchesItsReferenceVectors) {
  EXPECT_EQ(fnv1a_64(""), 0xcbf29ce484222325ULL);
  EXPECT_EQ(fnv1a_64("a"), 0xaf63dc4c8601ec8cULL);
  EXPECT_EQ(fnv1a_64("foobar"), 0x85944171f73967e8ULL);
}

TEST(Hash, ChecksumSeesEveryBitAndTheLength) {
  std::vector<std::byte> bytes(1000);
  for (std::size_t i = 0; i < bytes.size(); ++i) bytes[i] = static_cast<std::byte>(i * 7 + 3);
  const std::uint64_t c = checksum_64(bytes);
  EXPECT_EQ(c, checksum_64(bytes));
  for (std::size_t i = 0; i < bytes.size(); i += 37) {
    for (int bit = 0; bit < 8; bit += 3) {
      std::vector<std::byte> flipped = bytes;
      flipped[i] ^= static_cast<std::byte>(1 << bit);
      EXPECT_NE(checksum_64(flipped), c) << "byte " << i << " bit " << bit;
    }
  }
  EXPECT_NE(checksum_64(std::span(bytes).first(999)), c);
  std::vector<std::byte> zeros_a(64), zeros_b(72);
  EXPECT_NE(checksum_64(zeros_a), checksum_64(zeros_b)) << "zero padding must change the checksum";
}

}  // namespace
}  // namespace colonray
