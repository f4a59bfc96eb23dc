#include "src/phantom/phantom_cache.h"

#include <cstdlib>
#include <cstring>
#include <fstream>
#include <chrono>
#include <functional>
#include <optional>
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

// Sets an environment variable for one scope, restoring it after.
class ScopedEnv {
 public:
  ScopedEnv(const char* name, const char* value) : name_(name) {
    const char* old = std::getenv(name);
    if (old) saved_ = old;
    if (value) ::setenv(name, value, 1); else ::unsetenv(name);
  }
  ~ScopedEnv() {
    if (saved_) ::setenv(name_, saved_->c_str(), 1); else ::unsetenv(name_);
  }

 private:
  const char* name_;
  std::optional<std::string> saved_;
};

// Writes a fake cache entry of `bytes` bytes last used `age_s` seconds ago.
fs::path fake_entry(const fs::path& dir, const std::string& name, std::size_t bytes, int age_s) {
  const fs::path file = dir / name;
  write_bytes(file, std::vector<char>(bytes, 'x'));
  fs::last_write_time(file, fs::file_time_type::clock::now() - std::chrono::seconds(age_s));
  return file;
}

// The folder is trimmed least recently used first, down to the limit, never the entry
// just written, and only *.phantom files. A plausible bug: removing by name order, or
// counting the temporary files another writer is filling.
TEST(PhantomCache, TrimRemovesTheLeastRecentlyUsedEntriesDownToTheLimit) {
  TempDir dir;
  const fs::path oldest = fake_entry(dir.path(), "a.phantom", 1000, 400);
  const fs::path old = fake_entry(dir.path(), "c.phantom", 1000, 300);
  const fs::path recent = fake_entry(dir.path(), "b.phantom", 1000, 200);
  const fs::path kept = fake_entry(dir.path(), "d.phantom", 1000, 500);  // the oldest, but kept
  const fs::path other = fake_entry(dir.path(), "notes.txt", 5000, 900);
  EXPECT_EQ(trim_phantom_cache(dir.path(), 4000, kept), 0u) << "4000 bytes fit 4000";
  EXPECT_EQ(trim_phantom_cache(dir.path(), 2500, kept), 2u);
  EXPECT_FALSE(fs::exists(oldest));
  EXPECT_FALSE(fs::exists(old));
  EXPECT_TRUE(fs::exists(recent));
  EXPECT_TRUE(fs::exists(kept));
  EXPECT_TRUE(fs::exists(other));
  EXPECT_EQ(trim_phantom_cache(dir.path(), 0, kept), 1u);
  EXPECT_TRUE(fs::exists(kept)) << "the entry just written stays even above the limit";
  EXPECT_EQ(trim_phantom_cache(dir.path() / "missing", 0), 0u) << "no folder: nothing to do";
}

// make_phantom_cached keeps the folder within COLONRAY_PHANTOM_CACHE_MB, a hit makes an
// entry the most recent, and a bad setting is refused naming the variable.
TEST(PhantomCache, WritesKeepTheFolderWithinItsLimitAndHitsRefreshAnEntry) {
  TempDir dir;
  const fs::path a = fake_entry(dir.path(), "a.phantom", 6u << 20, 200);
  const fs::path b = fake_entry(dir.path(), "b.phantom", 6u << 20, 100);
  {
    ScopedEnv limit("COLONRAY_PHANTOM_CACHE_MB", "20");  // a small phantom is about 7 MB
    PhantomCacheOutcome outcome{};
    (void)make_phantom_cached(small_params(), dir.path(), nullptr, nullptr, &outcome);
    ASSERT_EQ(outcome, PhantomCacheOutcome::kMiss);
    EXPECT_TRUE(fs::exists(a) && fs::exists(b)) << "19 MB fit the 20 MB limit";
    fs::last_write_time(phantom_cache_file(dir.path(), small_params()),
                        fs::file_time_type::clock::now() - std::chrono::seconds(300));
    (void)make_phantom_cached(small_params(), dir.path(), nullptr, nullptr, &outcome);
    ASSERT_EQ(outcome, PhantomCacheOutcome::kHit);
    (void)make_phantom_cached(small_params(5), dir.path(), nullptr, nullptr, &outcome);
    ASSERT_EQ(outcome, PhantomCacheOutcome::kMiss);
    // 12 MB of fakes and two 7 MB phantoms: removing the least recent, `a`, is enough.
    EXPECT_FALSE(fs::exists(a)) << "the least recently used entry goes first";
    EXPECT_TRUE(fs::exists(b)) << "no more than needed is removed";
    EXPECT_TRUE(fs::exists(phantom_cache_file(dir.path(), small_params())))
        << "the hit made it the most recent (without it, it was the oldest)";
    EXPECT_TRUE(fs::exists(phantom_cache_file(dir.path(), small_params(5))));
  }
  for (const char* bad : {"", "0", "-5", "12x", "huge"}) {
    ScopedEnv limit("COLONRAY_PHANTOM_CACHE_MB", bad);
    try {
      (void)make_phantom_cached(small_params(6), dir.path());
      ADD_FAILURE() << "COLONRAY_PHANTOM_CACHE_MB=" << bad << " was accepted";
    } catch (const InvalidInput& e) {
      EXPECT_NE(std::string(e.what()).find("COLONRAY_PHANTOM_CACHE_MB"), std::string::npos) << e.what();
    }
  }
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
