#include "src/pipeline/reference_cache.h"

#include <bit>
#include <cstdint>
#include <cstdio>
#include <fstream>
#include <vector>

#include "src/core/atomic_file.h"
#include "src/core/errors.h"

namespace colonray {

namespace fs = std::filesystem;

namespace {

constexpr const char* kMagic = "colonray-reference 1";

static_assert(std::endian::native == std::endian::little, "the cache stores little-endian float32");

bool read_floats(std::istream& in, float* data, std::size_t count) {
  in.read(reinterpret_cast<char*>(data), static_cast<std::streamsize>(count * sizeof(float)));
  return static_cast<std::size_t>(in.gcount()) == count * sizeof(float);
}

void write_floats(std::ostream& out, const float* data, std::size_t count) {
  out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(count * sizeof(float)));
}

}  // namespace

fs::path ReferenceCache::file_for(const std::string& key) const {
  char name[32];
  std::snprintf(name, sizeof name, "%016llx.ref", static_cast<unsigned long long>(fnv1a_64(key)));
  return dir_ / name;
}

std::optional<ReferenceCache::Entry> ReferenceCache::load(const std::string& key) const {
  if (!enabled()) return std::nullopt;
  std::ifstream in(file_for(key), std::ios::binary);
  if (!in) return std::nullopt;
  std::string magic, meta_line;
  if (!std::getline(in, magic) || magic != kMagic || !std::getline(in, meta_line)) return std::nullopt;
  nlohmann::json meta = nlohmann::json::parse(meta_line, nullptr, /*allow_exceptions=*/false);
  if (meta.is_discarded() || !meta.is_object() || meta.value("key", std::string()) != key) return std::nullopt;
  const int width = meta.value("width", 0), height = meta.value("height", 0);
  if (width <= 0 || height <= 0 || width > 16384 || height > 16384 || !meta.contains("channels") ||
      !meta["channels"].is_array()) {
    return std::nullopt;
  }
  Entry entry{Film(width, height), meta};
  std::vector<glm::vec3>& color = entry.film.color();
  if (!read_floats(in, &color[0].x, color.size() * 3)) return std::nullopt;
  for (const nlohmann::json& name : meta["channels"]) {
    if (!name.is_string()) return std::nullopt;
    FilmChannel& c = entry.film.channel(entry.film.add_channel(name.get<std::string>()));
    if (!read_floats(in, c.data.data(), c.data.size())) return std::nullopt;
  }
  return entry;
}

void ReferenceCache::store(const std::string& key, const Film& film, nlohmann::json meta) const {
  if (!enabled()) return;
  const fs::path target = file_for(key);
  meta["key"] = key;
  meta["width"] = film.width();
  meta["height"] = film.height();
  meta["channels"] = nlohmann::json::array();
  for (const FilmChannel& c : film.channels()) meta["channels"].push_back(c.name);
  AtomicOutput out(target);
  {
    std::ofstream file(out.temp_path(), std::ios::binary);
    file << kMagic << '\n' << meta.dump() << '\n';
    write_floats(file, &film.color()[0].x, film.color().size() * 3);
    for (const FilmChannel& c : film.channels()) write_floats(file, c.data.data(), c.data.size());
    file.close();
    if (!file) throw IoError(concat(target.string(), ": cannot write the reference cache entry"));
  }
  out.commit();
}

}  // namespace colonray
