#include "src/phantom/phantom_cache.h"

#include <algorithm>
#include <bit>
#include <charconv>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string_view>
#include <fstream>
#include <iostream>
#include <optional>
#include <span>
#include <vector>

#include "phantom_generator_hash.h"
#include "src/core/atomic_file.h"
#include "src/core/errors.h"
#include "src/core/first_touch.h"
#include "src/core/hash.h"
#include "src/core/user_cache.h"

namespace colonray {

namespace fs = std::filesystem;

namespace {

// Bump when the layout of a cache file changes.
constexpr int kFormatVersion = 1;

static_assert(std::endian::native == std::endian::little, "the phantom cache stores little-endian data");
// A new field of PhantomParams must join phantom_cache_key (then update this size).
static_assert(sizeof(PhantomParams) == 64, "PhantomParams changed: add the new field to phantom_cache_key");

std::string magic() { return concat("colonray-phantom ", kFormatVersion); }

// Doubles as exact hexadecimal floats, so two params that differ in the last bit differ.
std::string hex_double(double v) {
  char text[64];
  std::snprintf(text, sizeof text, "%a", v);
  return text;
}

std::span<const std::byte> bytes_of(std::span<const float> samples) {
  return std::as_bytes(samples);
}

// The samples of a verified file, or nothing: any mismatch means "generate again".
std::optional<std::vector<float>> read_entry(const fs::path& file, const std::string& key,
                                            std::size_t voxel_count) {
  std::ifstream in(file, std::ios::binary);
  if (!in) return std::nullopt;
  std::string line_magic, line_key;
  if (!std::getline(in, line_magic) || line_magic != magic()) return std::nullopt;
  if (!std::getline(in, line_key) || line_key != key) return std::nullopt;
  std::uint64_t header[2];
  if (!in.read(reinterpret_cast<char*>(header), sizeof header)) return std::nullopt;
  if (header[0] != voxel_count) return std::nullopt;
  const std::streamoff data_begin = in.tellg();
  std::error_code ec;
  const std::uintmax_t size = fs::file_size(file, ec);
  if (ec || data_begin < 0 || size != static_cast<std::uintmax_t>(data_begin) + voxel_count * sizeof(float)) {
    return std::nullopt;  // truncated or with trailing bytes
  }
  std::vector<float> samples;
  resize_for_first_touch(samples, voxel_count);  // tens of MB, written right away
  if (!in.read(reinterpret_cast<char*>(samples.data()), static_cast<std::streamsize>(voxel_count * sizeof(float)))) {
    return std::nullopt;
  }
  if (checksum_64(bytes_of(std::span<const float>(samples))) != header[1]) return std::nullopt;
  return samples;
}

void write_entry(const fs::path& file, const std::string& key, std::span<const float> samples) {
  AtomicOutput out(file);
  {
    std::ofstream f(out.temp_path(), std::ios::binary);
    const std::uint64_t header[2] = {samples.size(), checksum_64(bytes_of(samples))};
    f << magic() << '\n' << key << '\n';
    f.write(reinterpret_cast<const char*>(header), sizeof header);
    f.write(reinterpret_cast<const char*>(samples.data()), static_cast<std::streamsize>(samples.size() * sizeof(float)));
    f.close();
    if (!f) throw IoError(concat(file.string(), ": cannot write the phantom cache entry"));
  }
  out.commit();
}

}  // namespace

std::uintmax_t phantom_cache_limit_bytes() {
  constexpr std::uintmax_t kMiB = 1024 * 1024;
  const char* text = std::getenv("COLONRAY_PHANTOM_CACHE_MB");
  if (!text) return 4096 * kMiB;
  const std::string_view v(text);
  std::uintmax_t mib = 0;
  const auto [end, error] = std::from_chars(v.data(), v.data() + v.size(), mib);
  // Up to 2^40 MiB, so the byte count cannot overflow.
  if (v.empty() || error != std::errc() || end != v.data() + v.size() || mib == 0 || mib > (std::uintmax_t{1} << 40)) {
    throw InvalidInput(concat("COLONRAY_PHANTOM_CACHE_MB=", v, ": expected a positive whole number of MiB"));
  }
  return mib * kMiB;
}

std::size_t trim_phantom_cache(const fs::path& dir, std::uintmax_t max_bytes, const fs::path& keep) {
  struct Entry {
    fs::path path;
    std::uintmax_t bytes;
    fs::file_time_type used;
  };
  std::vector<Entry> entries;
  std::uintmax_t total = 0;
  std::error_code ec;
  for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
    if (it->path().extension() != ".phantom") continue;
    std::error_code e1, e2;
    const std::uintmax_t bytes = fs::file_size(it->path(), e1);
    const fs::file_time_type used = fs::last_write_time(it->path(), e2);
    if (e1 || e2) continue;  // removed meanwhile, or not a regular file
    entries.push_back({it->path(), bytes, used});
    total += bytes;
  }
  std::sort(entries.begin(), entries.end(), [](const Entry& a, const Entry& b) {
    return a.used != b.used ? a.used < b.used : a.path < b.path;
  });
  std::size_t removed = 0;
  for (const Entry& e : entries) {
    if (total <= max_bytes) break;
    if (!keep.empty() && e.path == keep) continue;
    std::error_code e1;
    if (fs::remove(e.path, e1)) ++removed;
    if (!e1) total -= e.bytes;  // removed here or by another process
  }
  return removed;
}

fs::path default_phantom_cache_dir() {
  const fs::path root = user_cache_dir();
  return root.empty() ? fs::path() : root / "phantoms";
}

std::string phantom_cache_key(const PhantomParams& p) {
  return concat("format=", kFormatVersion, " generator=", kPhantomGeneratorHash, " size=", phantom_size_name(p.size),
                " seed=", p.seed, " noise_sigma_hu=", hex_double(p.noise_sigma_hu),
                " blur_sigma_mm=", hex_double(p.blur_sigma_mm), " spacing=", hex_double(p.spacing.x), ",",
                hex_double(p.spacing.y), ",", hex_double(p.spacing.z),
                " position=", patient_position_name(p.position), " family=", p.family ? 1 : 0);
}

fs::path phantom_cache_file(const fs::path& dir, const PhantomParams& params) {
  char name[40];
  std::snprintf(name, sizeof name, "%016llx.phantom",
                static_cast<unsigned long long>(fnv1a_64(phantom_cache_key(params))));
  return dir / name;
}

Phantom make_phantom_cached(const PhantomParams& params, const fs::path& dir, Progress* progress, Timings* timings,
                            PhantomCacheOutcome* outcome) {
  const VolumeGeometry geometry = phantom_geometry(params);  // validates params
  auto report = [&](PhantomCacheOutcome o) {
    if (outcome) *outcome = o;
  };
  if (dir.empty()) {
    report(PhantomCacheOutcome::kDisabled);
    return make_phantom(params, progress, timings);
  }
  const std::string key = phantom_cache_key(params);
  const fs::path file = phantom_cache_file(dir, params);
  Stopwatch watch;
  std::optional<std::vector<float>> samples = read_entry(file, key, geometry.voxel_count());
  if (samples) {
    Phantom phantom{Volume(geometry, std::move(*samples)), make_phantom_truth(params)};
    if (progress) progress->advance(static_cast<std::size_t>(geometry.dims.z));
    if (timings) timings->add("phantom cache read", watch.seconds(), file.string());
    // The modification time is the entry's last use: trimming removes the least recent.
    std::error_code touched;
    fs::last_write_time(file, fs::file_time_type::clock::now(), touched);
    report(PhantomCacheOutcome::kHit);
    return phantom;
  }
  std::error_code ec;
  const bool existed = fs::exists(file, ec);
  const std::uintmax_t limit = phantom_cache_limit_bytes();  // a bad setting fails before the work
  Phantom phantom = make_phantom(params, progress, timings);
  watch.restart();
  try {
    write_entry(file, key, phantom.volume.samples());
    trim_phantom_cache(dir, limit, file);
    if (timings) timings->add("phantom cache write", watch.seconds(), file.string());
  } catch (const IoError& e) {
    std::cerr << "warning: the phantom was not cached: " << e.what() << '\n';
  }
  report(existed ? PhantomCacheOutcome::kInvalid : PhantomCacheOutcome::kMiss);
  return phantom;
}

}  // namespace colonray
