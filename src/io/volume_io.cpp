#include "src/io/volume_io.h"

#include <stdlib.h>
#include <unistd.h>

#include <algorithm>
#include <bit>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <fstream>
#include <iostream>
#include <limits>
#include <vector>

#include <nlohmann/json.hpp>

#include "src/core/atomic_file.h"
#include "src/core/check.h"
#include "src/core/errors.h"
#include "src/io/volume_io_internal.h"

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

std::string_view to_string(VolumeFormat format) {
  switch (format) {
    case VolumeFormat::kRaw: return "raw";
    case VolumeFormat::kNifti: return "NIfTI";
    case VolumeFormat::kNrrd: return "NRRD";
    case VolumeFormat::kMetaImage: return "MetaImage";
    case VolumeFormat::kDicom: return "DICOM";
  }
  return "?";
}

namespace {

constexpr const char* kSupportedExtensions =
    "a DICOM folder or .dcm, .nii, .nii.gz, .nrrd, .nhdr, .mha, .mhd, .json or .raw "
    "(or an existing DICOM file named without an extension, .ima, .dicom or a numeric one)";

std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return s;
}

// The extension that decides the format; ".nii.gz" counts as one.
std::string format_extension(const fs::path& path) {
  const std::string name = lower(path.filename().string());
  if (name.size() > 7 && name.ends_with(".nii.gz")) return ".nii.gz";
  return lower(path.extension().string());
}

std::optional<VolumeFormat> format_for_extension(const std::string& ext) {
  if (ext == ".dcm") return VolumeFormat::kDicom;
  if (ext == ".nii" || ext == ".nii.gz") return VolumeFormat::kNifti;
  if (ext == ".nrrd" || ext == ".nhdr") return VolumeFormat::kNrrd;
  if (ext == ".mha" || ext == ".mhd") return VolumeFormat::kMetaImage;
  if (ext == ".json" || ext == ".raw") return VolumeFormat::kRaw;
  return std::nullopt;
}

}  // namespace

VolumeFormat volume_format_of(const fs::path& path) {
  std::error_code ec;
  if (fs::is_directory(path, ec)) return VolumeFormat::kDicom;
  const std::string ext = format_extension(path);
  if (const auto format = format_for_extension(ext)) return *format;
  // DICOM files as scanners and media exports name them: IM000001, 00000123.IMA,
  // 1.2.840.113619.2.55.3.4 (a UID). Only for an existing file, so writing never guesses.
  const bool numeric = ext.size() > 1 && std::all_of(ext.begin() + 1, ext.end(), [](char c) { return c >= '0' && c <= '9'; });
  if ((ext.empty() || ext == ".ima" || ext == ".dicom" || numeric) && fs::is_regular_file(path, ec)) {
    return VolumeFormat::kDicom;
  }
  throw InvalidInput(concat(path.string(), ": unknown volume format '", ext, "'; expected ", kSupportedExtensions));
}

void print_warning(const std::string& message) { std::cerr << "warning: " << message << '\n'; }

namespace io_detail {

std::uint64_t read_limit(const VolumeReadOptions& options) {
  return options.max_bytes ? options.max_bytes : memory_limit_bytes();
}

void check_memory(const fs::path& what, const glm::ivec3& dims, std::uint64_t bytes, std::uint64_t limit) {
  if (bytes > limit) {
    throw IoError(concat(what.string(), ": ", dims.x, " x ", dims.y, " x ", dims.z, " voxels need ",
                         bytes / (1 << 20), " MiB to read, more than the limit of ", limit / (1 << 20),
                         " MiB (raise it with the scene key volume.max_memory_mib or info --max-memory)"));
  }
}

void warn(const VolumeReadOptions& options, const std::string& message) {
  if (options.warn) options.warn(message);
}

void check_finite(std::span<float> samples, const fs::path& what, const VolumeReadOptions& options) {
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
    throw InvalidInput(concat(what.string(), ": ", bad, " voxels are NaN or infinite (first at sample ", first,
                              "); give a replacement value to read it anyway"));
  }
}

namespace {

template <typename T>
void decode_as(const unsigned char* bytes, std::size_t count, double slope, double intercept, float* out) {
  for (std::size_t n = 0; n < count; ++n) {
    T value;
    std::memcpy(&value, bytes + n * sizeof(T), sizeof(T));
    out[n] = static_cast<float>(static_cast<double>(value) * slope + intercept);
  }
}

template <typename T>
void encode_as(std::span<const float> samples, unsigned char* out, const fs::path& what) {
  for (std::size_t n = 0; n < samples.size(); ++n) {
    T value;
    if constexpr (std::is_floating_point_v<T>) {
      value = static_cast<T>(samples[n]);
    } else {
      const double v = samples[n];
      if (!std::isfinite(v)) {
        throw InvalidInput(concat(what.string(), ": sample ", n, " is ", v, " and cannot be stored as an integer"));
      }
      const double lo = static_cast<double>(std::numeric_limits<T>::lowest());
      const double hi = static_cast<double>(std::numeric_limits<T>::max());
      value = static_cast<T>(std::clamp(std::round(v), lo, hi));
    }
    std::memcpy(out + n * sizeof(T), &value, sizeof(T));
  }
}

}  // namespace

void decode_samples(const void* bytes, std::size_t count, SampleType type, double slope, double intercept,
                    float* out) {
  const auto* b = static_cast<const unsigned char*>(bytes);
  switch (type) {
    case SampleType::kUInt8: decode_as<std::uint8_t>(b, count, slope, intercept, out); return;
    case SampleType::kInt8: decode_as<std::int8_t>(b, count, slope, intercept, out); return;
    case SampleType::kUInt16: decode_as<std::uint16_t>(b, count, slope, intercept, out); return;
    case SampleType::kInt16: decode_as<std::int16_t>(b, count, slope, intercept, out); return;
    case SampleType::kUInt32: decode_as<std::uint32_t>(b, count, slope, intercept, out); return;
    case SampleType::kInt32: decode_as<std::int32_t>(b, count, slope, intercept, out); return;
    case SampleType::kFloat32: decode_as<float>(b, count, slope, intercept, out); return;
    case SampleType::kFloat64: decode_as<double>(b, count, slope, intercept, out); return;
  }
  CHECK(false, "unknown sample type");
}

std::vector<unsigned char> encode_samples(std::span<const float> samples, SampleType type, const fs::path& what) {
  std::vector<unsigned char> out(samples.size() * sample_size(type));
  switch (type) {
    case SampleType::kUInt8: encode_as<std::uint8_t>(samples, out.data(), what); break;
    case SampleType::kInt8: encode_as<std::int8_t>(samples, out.data(), what); break;
    case SampleType::kUInt16: encode_as<std::uint16_t>(samples, out.data(), what); break;
    case SampleType::kInt16: encode_as<std::int16_t>(samples, out.data(), what); break;
    case SampleType::kUInt32: encode_as<std::uint32_t>(samples, out.data(), what); break;
    case SampleType::kInt32: encode_as<std::int32_t>(samples, out.data(), what); break;
    case SampleType::kFloat32: encode_as<float>(samples, out.data(), what); break;
    case SampleType::kFloat64: encode_as<double>(samples, out.data(), what); break;
  }
  return out;
}

StagingFolder::StagingFolder(const fs::path& target) : target_(target) {
  fs::path parent = target_.parent_path();
  if (parent.empty()) parent = ".";
  std::error_code ec;
  fs::create_directories(parent, ec);
  if (ec || !fs::is_directory(parent)) {
    throw IoError(concat(target_.string(), ": cannot create folder ", parent.string(),
                         ec ? ": " + ec.message() : std::string()));
  }
  std::string pattern = (parent / concat(".", target_.filename().string(), ".partial-XXXXXX")).string();
  // mkdtemp creates a fresh, uniquely named folder atomically: no name can clash with
  // another writer, in this process or another.
  if (::mkdtemp(pattern.data()) == nullptr) {
    throw IoError(concat(target_.string(), ": cannot create a temporary folder in ", parent.string(), ": ",
                         std::strerror(errno)));
  }
  path_ = pattern;
}

StagingFolder::~StagingFolder() {
  std::error_code ec;
  fs::remove_all(path_, ec);  // best effort: nothing to report from a destructor
}

void StagingFolder::commit(const std::vector<std::string>& names, const fs::path& destination_folder) {
  // Check every destination first: a rename onto an existing file is atomic, so the
  // realistic failure (a folder in the way) is found before anything moves.
  for (const std::string& name : names) {
    std::error_code ec;
    if (!fs::is_regular_file(path_ / name, ec)) {
      throw IoError(concat(target_.string(), ": the writer did not produce ", name));
    }
    if (fs::is_directory(destination_folder / name, ec)) {
      throw IoError(concat((destination_folder / name).string(), ": a folder of that name is in the way"));
    }
  }
  std::vector<fs::path> created;  // moved files that replaced nothing, removed again on failure
  for (const std::string& name : names) {
    const fs::path to = destination_folder / name;
    std::error_code ec;
    const bool existed = fs::exists(to, ec);
    fs::rename(path_ / name, to, ec);
    if (ec) {
      const std::string why = ec.message();
      for (const fs::path& p : created) fs::remove(p, ec);
      throw IoError(concat(to.string(), ": cannot move the finished file into place: ", why));
    }
    if (!existed) created.push_back(to);
  }
}

}  // namespace io_detail

namespace {

using io_detail::check_finite;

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

fs::path sidecar_for(const fs::path& path) {
  fs::path p = path;
  return p.replace_extension(".json");
}

Volume read_raw_with_sidecar(const fs::path& json_path, const VolumeReadOptions& options, VolumeInfo* info) {
  std::ifstream in(json_path);
  if (!in) throw IoError(concat(json_path.string(), ": cannot open the sidecar"));
  json j;
  try {
    j = json::parse(in);
  } catch (const json::exception& e) {  // parse_error, or out_of_range for "1e999"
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
  const double slope = j.value("rescale_slope", 1.0);
  const double intercept = j.value("rescale_intercept", 0.0);
  if (!std::isfinite(slope) || !std::isfinite(intercept) || slope == 0.0) {
    sidecar_error(json_path, "rescale_slope must be finite and non-zero, rescale_intercept finite");
  }

  const std::uint64_t count = g.voxel_count();
  io_detail::check_memory(json_path, g.dims, count * sizeof(float), io_detail::read_limit(options));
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
    io_detail::decode_samples(buffer.data(), n, type, slope, intercept, samples.data() + done);
    done += n;
  }
  check_finite(samples, data, options);
  if (info) info->component_type = std::string(to_string(type));
  return Volume(g, std::move(samples));
}

void write_raw_with_sidecar(const Volume& volume, const fs::path& path, const VolumeWriteOptions& options) {
  fs::path raw_path = path;
  raw_path.replace_extension(".raw");
  const fs::path json_path = sidecar_for(path);
  // Encode first: a sample that cannot be stored fails before any file exists.
  const std::vector<unsigned char> bytes = io_detail::encode_samples(volume.samples(), options.type, raw_path);
  AtomicOutput raw_out(raw_path);
  AtomicOutput json_out(json_path);
  {
    std::ofstream out(raw_out.temp_path(), std::ios::binary);
    if (!out) throw IoError(concat(raw_path.string(), ": cannot open for writing"));
    out.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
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
  // Data first, header last: a reader never finds a header without its samples.
  raw_out.commit();
  json_out.commit();
}

Volume read_any(const fs::path& path, const VolumeReadOptions& options, VolumeInfo* info) {
  std::error_code ec;
  if (!fs::exists(path, ec)) throw IoError(concat(path.string(), ": no such file or folder"));
  const VolumeFormat format = volume_format_of(path);
  if (info) info->format = format;
  switch (format) {
    case VolumeFormat::kDicom: return io_detail::read_dicom_volume(path, options, info);
    case VolumeFormat::kNifti:
    case VolumeFormat::kNrrd:
    case VolumeFormat::kMetaImage: return io_detail::read_itk_volume(path, format, options, info);
    case VolumeFormat::kRaw: break;
  }
  if (format_extension(path) == ".raw") {
    const fs::path sidecar = sidecar_for(path);
    if (!fs::exists(sidecar, ec)) {
      throw IoError(concat(path.string(), ": a raw file needs a JSON sidecar describing it (", sidecar.string(), ")"));
    }
    return read_raw_with_sidecar(sidecar, options, info);
  }
  return read_raw_with_sidecar(path, options, info);
}

}  // namespace

Volume read_volume(const fs::path& path, const VolumeReadOptions& options) {
  return read_any(path, options, nullptr);
}

VolumeInfo read_volume_info(const fs::path& path, const VolumeReadOptions& options) {
  VolumeInfo info;
  const Volume volume = read_any(path, options, &info);
  if (volume.empty()) return info;  // a DICOM folder with several series and none chosen
  info.has_volume = true;
  info.geometry = volume.geometry();
  const auto [lo, hi] = volume.value_range();
  info.min_value = lo;
  info.max_value = hi;
  return info;
}

void write_volume(const Volume& volume, const fs::path& path, const VolumeWriteOptions& options) {
  // The extension alone decides (an existing folder of that name is not DICOM here).
  const std::string ext = format_extension(path);
  const std::optional<VolumeFormat> found = format_for_extension(ext);
  if (found == VolumeFormat::kDicom) {
    throw InvalidInput(concat(path.string(), ": DICOM is written as a series into a folder with write_dicom_series"));
  }
  if (!found) {
    throw InvalidInput(concat(path.string(), ": cannot write volume format '", ext,
                              "'; expected .nii, .nii.gz, .nrrd, .nhdr, .mha, .mhd, .json or .raw"));
  }
  const VolumeFormat format = *found;
  if (volume.empty()) throw InvalidInput(concat(path.string(), ": the volume to write is empty"));
  if (format == VolumeFormat::kRaw) {
    write_raw_with_sidecar(volume, path, options);
  } else {
    io_detail::write_itk_volume(volume, path, format, options);
  }
}

}  // namespace colonray
