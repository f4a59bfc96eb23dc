#include "src/io/volume_io.h"

#include <unistd.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <vector>

#include <nlohmann/json.hpp>

#include "src/core/atomic_file.h"
#include "src/core/errors.h"

namespace colonray {

namespace fs = std::filesystem;
using nlohmann::json;

std::string_view to_string(SampleType type) {
  switch (type) {
    case SampleType::kUInt8: return "uint8";
    case SampleType::kInt8: return "int8";
    case SampleType::kUInt16: return "uint16";
    case SampleType::kInt16: return "int16";
    case SampleType::kUInt32: return "uint32";
    case SampleType::kInt32: return "int32";
    case SampleType::kFloat32: return "float32";
    case SampleType::kFloat64: return "float64";
  }
  return "?";
}

SampleType parse_sample_type(std::string_view name) {
  for (SampleType t : {SampleType::kUInt8, SampleType::kInt8, SampleType::kUInt16, SampleType::kInt16,
                       SampleType::kUInt32, SampleType::kInt32, SampleType::kFloat32, SampleType::kFloat64}) {
    if (to_string(t) == name) return t;
  }
  throw InvalidInput(concat("sample type '", name,
                            "' is unknown; expected uint8, int8, uint16, int16, uint32, int32, float32 or float64"));
}

std::size_t sample_size(SampleType type) {
  switch (type) {
    case SampleType::kUInt8:
    case SampleType::kInt8: return 1;
    case SampleType::kUInt16:
    case SampleType::kInt16: return 2;
    case SampleType::kUInt32:
    case SampleType::kInt32:
    case SampleType::kFloat32: return 4;
    case SampleType::kFloat64: return 8;
  }
  return 0;
}

std::uint64_t memory_limit_bytes() {
  const long pages = ::sysconf(_SC_PHYS_PAGES);
  const long page_size = ::sysconf(_SC_PAGE_SIZE);
  if (pages <= 0 || page_size <= 0) return std::uint64_t{8} << 30;
  return static_cast<std::uint64_t>(pages) * static_cast<std::uint64_t>(page_size) / 2;
}

namespace {

[[noreturn]] void sidecar_error(const fs::path& file, const std::string& what) {
  throw IoError(concat(file.string(), ": ", what));
}

const json& require(const json& j, const char* key, const fs::path& file) {
  const auto it = j.find(key);
  if (it == j.end()) sidecar_error(file, concat("missing key '", key, "'"));
  return *it;
}

glm::dvec3 read_vec3(const json& j, const char* key, const fs::path& file) {
  const json& v = require(j, key, file);
  if (!v.is_array() || v.size() != 3 || !v[0].is_number() || !v[1].is_number() || !v[2].is_number()) {
    sidecar_error(file, concat("'", key, "' must be an array of 3 numbers"));
  }
  return {v[0].get<double>(), v[1].get<double>(), v[2].get<double>()};
}

template <typename T>
void convert_samples(const char* bytes, std::size_t count, float slope, float intercept, float* out) {
  for (std::size_t n = 0; n < count; ++n) {
    T value;
    std::memcpy(&value, bytes + n * sizeof(T), sizeof(T));
    out[n] = static_cast<float>(static_cast<double>(value) * slope + intercept);
  }
}

fs::path sidecar_for(const fs::path& path) {
  fs::path p = path;
  return p.replace_extension(".json");
}

void check_finite(std::vector<float>& samples, const fs::path& file, const VolumeReadOptions& options) {
  std::size_t bad = 0;
  std::size_t first = 0;
  for (std::size_t n = 0; n < samples.size(); ++n) {
    if (!std::isfinite(samples[n])) {
      if (bad == 0) first = n;
      ++bad;
      if (options.replace_non_finite) samples[n] = *options.replace_non_finite;
    }
  }
  if (bad > 0 && !options.replace_non_finite) {
    throw InvalidInput(concat(file.string(), ": ", bad, " voxels are NaN or infinite (first at sample ",
                              first, "); give a replacement value to read it anyway"));
  }
}

Volume read_raw_with_sidecar(const fs::path& json_path, const VolumeReadOptions& options) {
  std::ifstream in(json_path);
  if (!in) throw IoError(concat(json_path.string(), ": cannot open the sidecar"));
  json j;
  try {
    j = json::parse(in);
  } catch (const json::parse_error& e) {
    sidecar_error(json_path, concat("not valid JSON: ", e.what()));
  }
  if (!j.is_object()) sidecar_error(json_path, "expected a JSON object");

  VolumeGeometry g;
  const json& dims = require(j, "dims", json_path);
  if (!dims.is_array() || dims.size() != 3) sidecar_error(json_path, "'dims' must be an array of 3 integers");
  for (int a = 0; a < 3; ++a) {
    if (!dims[static_cast<std::size_t>(a)].is_number_integer()) sidecar_error(json_path, "'dims' must hold integers");
    const long long d = dims[static_cast<std::size_t>(a)].get<long long>();
    if (d <= 0 || d > (1 << 20)) {
      sidecar_error(json_path, concat("dims[", a, "] = ", d, " is out of range (1 to 1048576)"));
    }
    g.dims[a] = static_cast<int>(d);
  }
  g.spacing = read_vec3(j, "spacing", json_path);
  g.origin = j.contains("origin") ? read_vec3(j, "origin", json_path) : glm::dvec3(0.0);
  if (j.contains("direction")) {
    const json& d = j["direction"];
    if (!d.is_array() || d.size() != 3) sidecar_error(json_path, "'direction' must be 3 rows of 3 numbers");
    for (std::size_t r = 0; r < 3; ++r) {
      if (!d[r].is_array() || d[r].size() != 3) sidecar_error(json_path, "'direction' must be 3 rows of 3 numbers");
      for (std::size_t c = 0; c < 3; ++c) {
        if (!d[r][c].is_number()) sidecar_error(json_path, "'direction' must hold numbers");
        g.direction[static_cast<int>(c)][static_cast<int>(r)] = d[r][c].get<double>();  // glm is column-major
      }
    }
  }
  if (j.contains("space") && j["space"] != "LPS") {
    sidecar_error(json_path, concat("space ", j["space"].dump(), " is not supported; expected \"LPS\""));
  }
  try {
    g.validate(json_path.string());
  } catch (const InvalidInput& e) {
    throw IoError(e.what());
  }

  const json& type_node = require(j, "type", json_path);
  if (!type_node.is_string()) sidecar_error(json_path, "'type' must be a string");
  SampleType type;
  try {
    type = parse_sample_type(type_node.get<std::string>());
  } catch (const InvalidInput& e) {
    sidecar_error(json_path, e.what());
  }
  const std::string byte_order = j.value("byte_order", std::string("little"));
  if (byte_order != "little" && byte_order != "big") {
    sidecar_error(json_path, concat("byte_order '", byte_order, "' must be \"little\" or \"big\""));
  }
  const bool swap = (byte_order == "big") != (std::endian::native == std::endian::big);
  const float slope = j.value("rescale_slope", 1.0f);
  const float intercept = j.value("rescale_intercept", 0.0f);
  if (!std::isfinite(slope) || !std::isfinite(intercept) || slope == 0.0f) {
    sidecar_error(json_path, "rescale_slope must be finite and non-zero, rescale_intercept finite");
  }

  const std::uint64_t count = g.voxel_count();
  const std::uint64_t limit = options.max_bytes ? options.max_bytes : memory_limit_bytes();
  if (count > limit / sizeof(float)) {
    throw IoError(concat(json_path.string(), ": ", g.dims.x, " x ", g.dims.y, " x ", g.dims.z, " voxels need ",
                         count * sizeof(float) / (1 << 20), " MiB, more than the limit of ", limit / (1 << 20),
                         " MiB"));
  }
  fs::path data = json_path;
  data.replace_extension(".raw");
  if (j.contains("data")) {
    if (!j["data"].is_string()) sidecar_error(json_path, "'data' must be a file name");
    data = json_path.parent_path() / j["data"].get<std::string>();
  }
  std::error_code ec;
  const std::uintmax_t file_size = fs::file_size(data, ec);
  if (ec) throw IoError(concat(data.string(), ": cannot read the sample file named by ", json_path.string(), ": ", ec.message()));
  const std::uint64_t expected = count * sample_size(type);
  if (file_size != expected) {
    throw IoError(concat(data.string(), ": holds ", file_size, " bytes but ", json_path.string(), " describes ",
                         g.dims.x, " x ", g.dims.y, " x ", g.dims.z, " ", to_string(type), " samples (", expected,
                         " bytes)", file_size < expected ? ": the file is truncated" : ""));
  }

  std::vector<float> samples(count);
  std::ifstream raw(data, std::ios::binary);
  if (!raw) throw IoError(concat(data.string(), ": cannot open"));
  // Read and convert in chunks so a large int16 file never needs a second full copy.
  constexpr std::size_t kChunk = 1 << 20;
  const std::size_t size = sample_size(type);
  std::vector<char> buffer(kChunk * size);
  for (std::size_t done = 0; done < count;) {
    const std::size_t n = std::min<std::size_t>(kChunk, count - done);
    raw.read(buffer.data(), static_cast<std::streamsize>(n * size));
    if (static_cast<std::size_t>(raw.gcount()) != n * size) throw IoError(concat(data.string(), ": read failed"));
    if (swap && size > 1) {
      for (std::size_t s = 0; s < n; ++s) std::reverse(buffer.data() + s * size, buffer.data() + (s + 1) * size);
    }
    float* out = samples.data() + done;
    switch (type) {
      case SampleType::kUInt8: convert_samples<std::uint8_t>(buffer.data(), n, slope, intercept, out); break;
      case SampleType::kInt8: convert_samples<std::int8_t>(buffer.data(), n, slope, intercept, out); break;
      case SampleType::kUInt16: convert_samples<std::uint16_t>(buffer.data(), n, slope, intercept, out); break;
      case SampleType::kInt16: convert_samples<std::int16_t>(buffer.data(), n, slope, intercept, out); break;
      case SampleType::kUInt32: convert_samples<std::uint32_t>(buffer.data(), n, slope, intercept, out); break;
      case SampleType::kInt32: convert_samples<std::int32_t>(buffer.data(), n, slope, intercept, out); break;
      case SampleType::kFloat32: convert_samples<float>(buffer.data(), n, slope, intercept, out); break;
      case SampleType::kFloat64: convert_samples<double>(buffer.data(), n, slope, intercept, out); break;
    }
    done += n;
  }
  check_finite(samples, data, options);
  return Volume(g, std::move(samples));
}

template <typename T>
void write_samples(std::ofstream& out, std::span<const float> samples) {
  constexpr std::size_t kChunk = 1 << 16;
  std::vector<T> buffer(kChunk);
  for (std::size_t done = 0; done < samples.size();) {
    const std::size_t n = std::min(kChunk, samples.size() - done);
    for (std::size_t s = 0; s < n; ++s) {
      const double v = samples[done + s];
      if constexpr (std::is_floating_point_v<T>) {
        buffer[s] = static_cast<T>(v);
      } else {
        const double lo = static_cast<double>(std::numeric_limits<T>::lowest());
        const double hi = static_cast<double>(std::numeric_limits<T>::max());
        buffer[s] = static_cast<T>(std::clamp(std::round(v), lo, hi));
      }
    }
    out.write(reinterpret_cast<const char*>(buffer.data()), static_cast<std::streamsize>(n * sizeof(T)));
    done += n;
  }
}

}  // namespace

Volume read_volume(const fs::path& path, const VolumeReadOptions& options) {
  std::error_code ec;
  if (!fs::exists(path, ec)) throw IoError(concat(path.string(), ": no such file or folder"));
  const std::string ext = path.extension().string();
  if (ext == ".json") return read_raw_with_sidecar(path, options);
  if (ext == ".raw") {
    const fs::path sidecar = sidecar_for(path);
    if (!fs::exists(sidecar, ec)) {
      throw IoError(concat(path.string(), ": a raw file needs a JSON sidecar describing it (", sidecar.string(), ")"));
    }
    return read_raw_with_sidecar(sidecar, options);
  }
  throw InvalidInput(concat(path.string(), ": unknown volume format '", ext, "'; expected .json or .raw"));
}

void write_volume(const Volume& volume, const fs::path& path, const VolumeWriteOptions& options) {
  const std::string ext = path.extension().string();
  if (ext != ".json" && ext != ".raw") {
    throw InvalidInput(concat(path.string(), ": cannot write volume format '", ext, "'; expected .json or .raw"));
  }
  fs::path raw_path = path;
  raw_path.replace_extension(".raw");
  const fs::path json_path = sidecar_for(path);
  AtomicOutput raw_out(raw_path);
  AtomicOutput json_out(json_path);
  {
    std::ofstream out(raw_out.temp_path(), std::ios::binary);
    if (!out) throw IoError(concat(raw_path.string(), ": cannot open for writing"));
    const std::span<const float> s = volume.samples();
    switch (options.type) {
      case SampleType::kUInt8: write_samples<std::uint8_t>(out, s); break;
      case SampleType::kInt8: write_samples<std::int8_t>(out, s); break;
      case SampleType::kUInt16: write_samples<std::uint16_t>(out, s); break;
      case SampleType::kInt16: write_samples<std::int16_t>(out, s); break;
      case SampleType::kUInt32: write_samples<std::uint32_t>(out, s); break;
      case SampleType::kInt32: write_samples<std::int32_t>(out, s); break;
      case SampleType::kFloat32: write_samples<float>(out, s); break;
      case SampleType::kFloat64: write_samples<double>(out, s); break;
    }
    out.close();
    if (!out) throw IoError(concat(raw_path.string(), ": write failed (disk full?)"));
  }
  const VolumeGeometry& g = volume.geometry();
  json j;
  j["format"] = "colonray-raw";
  j["data"] = raw_path.filename().string();
  j["dims"] = {g.dims.x, g.dims.y, g.dims.z};
  j["spacing"] = {g.spacing.x, g.spacing.y, g.spacing.z};
  j["origin"] = {g.origin.x, g.origin.y, g.origin.z};
  json rows = json::array();
  for (int r = 0; r < 3; ++r) rows.push_back({g.direction[0][r], g.direction[1][r], g.direction[2][r]});
  j["direction"] = rows;
  j["type"] = std::string(to_string(options.type));
  j["byte_order"] = std::endian::native == std::endian::big ? "big" : "little";
  j["space"] = "LPS";
  j["units"] = "HU";
  {
    std::ofstream out(json_out.temp_path());
    if (!out) throw IoError(concat(json_path.string(), ": cannot open for writing"));
    out << j.dump(2) << '\n';
    out.close();
    if (!out) throw IoError(concat(json_path.string(), ": write failed"));
  }
  raw_out.commit();
  json_out.commit();
}

}  // namespace colonray
