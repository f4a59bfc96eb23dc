// Internal to src/pipeline: converged reference renders on disk, so a second experiment
// on the same scene reuses them (docs/experiments.md, "The reference cache").
//
// One file a reference, DIR/<16 hex digits>.ref, the FNV-1a hash of the key that
// defines it: a text line "colonray-reference 1", one line of JSON metadata (the key
// itself, to tell hash collisions apart, the film size and channel names, the numbers
// of the experiment), then the colour and the channels as raw little-endian float32.
// Files are written through AtomicOutput, so a crash leaves no partial entry; a file
// that does not parse is treated as missing and overwritten.
#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <utility>

#include <nlohmann/json.hpp>

#include "render/film.h"
#include "src/core/hash.h"

namespace colonray {

class ReferenceCache {
 public:
  // An empty `dir` disables the cache (load finds nothing, store writes nothing).
  explicit ReferenceCache(std::filesystem::path dir) : dir_(std::move(dir)) {}
  bool enabled() const { return !dir_.empty(); }
  const std::filesystem::path& dir() const { return dir_; }
  std::filesystem::path file_for(const std::string& key) const;

  struct Entry {
    Film film;
    nlohmann::json meta;
  };
  std::optional<Entry> load(const std::string& key) const;
  // Throws IoError if the folder cannot be created or the file cannot be written.
  void store(const std::string& key, const Film& film, nlohmann::json meta) const;

 private:
  std::filesystem::path dir_;
};

}  // namespace colonray
