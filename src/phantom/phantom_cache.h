// The built-in phantom cached on disk, so a second command on the same phantom reads it
// instead of generating it again (docs/volume-input.md, "The phantom cache").
//
// One file a phantom, DIR/<16 hex digits>.phantom, named by the FNV-1a hash of its key.
// The key holds the format version, a hash of the generator's sources (so a changed
// phantom never reads a stale file) and every field of PhantomParams. The file: a text
// line "colonray-phantom <version>", the key on its own line, the voxel count and a
// checksum of the samples (two little-endian uint64), then the samples as raw float32.
// A file whose magic, key, length or checksum does not match is never trusted: the
// phantom is generated again and the file overwritten. Files are written through
// AtomicOutput, so a crash or a concurrent writer leaves no partial entry. The truth is
// not stored: make_phantom_truth recomputes it in milliseconds.
#pragma once

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <string>

#include "src/core/progress.h"
#include "src/phantom/phantom.h"

namespace colonray {

// The cache folder of phantoms: user_cache_dir() / "phantoms" (empty when there is none).
std::filesystem::path default_phantom_cache_dir();

// The text that identifies a phantom in the cache: equal for equal params, different
// when any field of the params, the generator or the file format differs.
std::string phantom_cache_key(const PhantomParams& params);
std::filesystem::path phantom_cache_file(const std::filesystem::path& dir, const PhantomParams& params);

// The most bytes of phantom files a cache folder keeps: the environment variable
// COLONRAY_PHANTOM_CACHE_MB (a positive whole number of MiB), else 4096 MiB. Throws
// InvalidInput naming the variable when it is set to anything else.
std::uintmax_t phantom_cache_limit_bytes();

// Removes the least recently used `*.phantom` files of `dir` (oldest modification time
// first; a cache hit refreshes it) until the rest hold at most `max_bytes`, never removing
// `keep`. Other files are left alone; a file another process removed first is skipped.
// Returns how many files it removed.
std::size_t trim_phantom_cache(const std::filesystem::path& dir, std::uintmax_t max_bytes,
                               const std::filesystem::path& keep = {});

enum class PhantomCacheOutcome {
  kDisabled,     // no cache folder: generated, nothing stored
  kHit,          // read from the cache
  kMiss,         // no file: generated and stored
  kInvalid,      // a file that did not verify: generated and stored over it
};

// make_phantom through the cache in `dir` (an empty `dir` disables it). After storing a
// new entry it trims the folder to phantom_cache_limit_bytes(). `timings` gets
// "phantom cache read" on a hit, the stages of make_phantom and "phantom cache write"
// otherwise. A cache folder that cannot be written is not an error (the phantom is
// returned, a warning goes to stderr). Throws InvalidInput for invalid params.
Phantom make_phantom_cached(const PhantomParams& params, const std::filesystem::path& dir,
                            Progress* progress = nullptr, Timings* timings = nullptr,
                            PhantomCacheOutcome* outcome = nullptr);

}  // namespace colonray
