// Header checks that run before any voxel buffer is allocated.
//
// Why by hand: ITK 5.2 reads a truncated .nii/.nii.gz silently (missing voxels as 0),
// allocates and zero-fills the full claimed size of a truncated .mha, and niftilib
// replaces a zero or NaN pixdim by 1 without a word (all measured, shared/LIBS.md). So
// colonray reads the few header fields that locate the samples itself and checks that
// the file really holds them; ITK still does all the actual decoding.
#include <zlib.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <fstream>
#include <functional>
#include <limits>
#include <optional>
#include <sstream>

#include "src/core/check.h"
#include "src/core/errors.h"
#include "src/io/volume_io_internal.h"

namespace colonray::io_detail {

namespace fs = std::filesystem;

namespace {

// Text headers longer than this are refused (real ones are a few hundred bytes).
constexpr std::size_t kMaxTextHeader = 1 << 20;

std::string trim(std::string_view s) {
  std::size_t b = 0;
  std::size_t e = s.size();
  while (b < e && (s[b] == ' ' || s[b] == '\t' || s[b] == '\r' || s[b] == '\n' || s[b] == '\0')) ++b;
  while (e > b && (s[e - 1] == ' ' || s[e - 1] == '\t' || s[e - 1] == '\r' || s[e - 1] == '\n' || s[e - 1] == '\0')) --e;
  return std::string(s.substr(b, e - b));
}

std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return s;
}

std::uint64_t file_size_or_throw(const fs::path& file, const fs::path& header) {
  std::error_code ec;
  const std::uintmax_t size = fs::file_size(file, ec);
  if (ec) {
    if (file == header) throw IoError(concat(file.string(), ": cannot read: ", ec.message()));
    throw IoError(concat(header.string(), ": the data file ", file.string(), " it names cannot be read: ", ec.message()));
  }
  return size;
}

// Reads the first `limit` bytes of a file (fewer if it is shorter).
std::string read_prefix(const fs::path& file, std::size_t limit) {
  std::ifstream in(file, std::ios::binary);
  if (!in) throw IoError(concat(file.string(), ": cannot open"));
  std::string text(limit, '\0');
  in.read(text.data(), static_cast<std::streamsize>(limit));
  text.resize(static_cast<std::size_t>(in.gcount()));
  return text;
}

// The position just after `lines` newlines from `offset` (NRRD "line skip").
std::uint64_t skip_lines(const fs::path& file, std::uint64_t offset, std::int64_t lines, const fs::path& header) {
  if (lines <= 0) return offset;
  std::ifstream in(file, std::ios::binary);
  if (!in) throw IoError(concat(file.string(), ": cannot open"));
  in.seekg(static_cast<std::streamoff>(offset));
  std::uint64_t pos = offset;
  for (char c; lines > 0 && in.get(c);) {
    ++pos;
    if (c == '\n') --lines;
  }
  if (lines > 0) throw IoError(concat(header.string(), ": the data file ends inside the skipped header lines"));
  return pos;
}

template <typename T>
T load(const unsigned char* p, bool swap) {
  T v;
  std::memcpy(&v, p, sizeof(T));
  if (swap) {
    unsigned char b[sizeof(T)];
    std::memcpy(b, &v, sizeof(T));
    std::reverse(b, b + sizeof(T));
    std::memcpy(&v, b, sizeof(T));
  }
  return v;
}

std::optional<std::string> nifti_type_name(int datatype) {
  switch (datatype) {
    case 2: return "uint8";
    case 4: return "int16";
    case 8: return "int32";
    case 16: return "float32";
    case 64: return "float64";
    case 256: return "int8";
    case 512: return "uint16";
    case 768: return "uint32";
    case 1024: return "int64";
    case 1280: return "uint64";
    case 32: return "complex64";
    case 128: return "rgb24";
    case 1536: return "float128";
    case 1792: return "complex128";
    case 2048: return "complex256";
    case 2304: return "rgba32";
    default: return std::nullopt;
  }
}

[[noreturn]] void header_error(const fs::path& file, const std::string& what) {
  throw IoError(concat(file.string(), ": ", what));
}

}  // namespace

InflateResult inflate_prefix(const fs::path& file, std::uint64_t offset, std::uint64_t enough,
                             std::span<unsigned char> head) {
  std::uint64_t copied = 0;
  return inflate_stream(file, offset, enough, [&](const unsigned char* data, std::size_t n) {
    if (copied < head.size()) {
      const std::size_t k = std::min<std::size_t>(n, head.size() - static_cast<std::size_t>(copied));
      std::memcpy(head.data() + copied, data, k);
      copied += k;
    }
  });
}

InflateResult inflate_stream(const fs::path& file, std::uint64_t offset, std::uint64_t enough,
                             const std::function<void(const unsigned char*, std::size_t)>& sink) {
  std::ifstream in(file, std::ios::binary);
  if (!in) throw IoError(concat(file.string(), ": cannot open"));
  in.seekg(static_cast<std::streamoff>(offset));

  z_stream zs{};
  // 15 + 32: a zlib or a gzip stream, detected from its header.
  if (inflateInit2(&zs, 15 + 32) != Z_OK) throw InternalError("zlib: inflateInit2 failed");
  struct InflateEnd {
    z_stream* zs;
    ~InflateEnd() { inflateEnd(zs); }
  } guard{&zs};

  std::vector<unsigned char> in_buf(1 << 16);
  std::vector<unsigned char> out_buf(1 << 18);
  bool eof = false;
  // Keeps unconsumed input at the front and reads more behind it.
  auto refill = [&] {
    if (eof) return;
    const std::size_t keep = zs.avail_in;
    if (keep > 0 && zs.next_in != in_buf.data()) std::memmove(in_buf.data(), zs.next_in, keep);
    in.read(reinterpret_cast<char*>(in_buf.data() + keep), static_cast<std::streamsize>(in_buf.size() - keep));
    const std::size_t got = static_cast<std::size_t>(in.gcount());
    if (got == 0) eof = true;
    zs.next_in = in_buf.data();
    zs.avail_in = static_cast<uInt>(keep + got);
  };

  InflateResult result;
  for (;;) {
    if (zs.avail_in == 0) refill();
    zs.next_out = out_buf.data();
    zs.avail_out = static_cast<uInt>(out_buf.size());
    const int rc = inflate(&zs, Z_NO_FLUSH);
    const std::size_t produced = out_buf.size() - zs.avail_out;
    if (produced > 0) sink(out_buf.data(), produced);
    result.bytes += produced;
    if (result.bytes >= enough) return result;
    if (rc == Z_STREAM_END) {
      // Another gzip member may follow (gzip files may be concatenated).
      if (zs.avail_in < 2) refill();
      if (zs.avail_in >= 2 && zs.next_in[0] == 0x1f && zs.next_in[1] == 0x8b) {
        inflateReset(&zs);
        continue;
      }
      result.ended = true;
      return result;
    }
    if (rc == Z_OK) continue;  // the loop head refills the input when it is used up
    // Z_BUF_ERROR: no progress was possible with a free output buffer, so zlib needs
    // input, and at the end of the file there is none: the stream is cut short.
    if (rc == Z_BUF_ERROR) {
      if (eof) {
        result.error = "the compressed stream ends early";
        return result;
      }
      refill();
      continue;
    }
    result.error = zs.msg ? zs.msg : concat("zlib error ", rc);  // corrupt data
    return result;
  }
}

void check_data_size(const DataLayout& layout, std::uint64_t data_bytes, std::uint64_t values,
                     const fs::path& header, const std::string& description) {
  const std::string where = layout.file == header ? std::string("the file")
                                                   : concat("its data file ", layout.file.string());
  if (layout.encoding == DataLayout::Encoding::kCompressed) {
    const std::uint64_t need = layout.stream_skip + data_bytes;
    const InflateResult r = inflate_prefix(layout.file, layout.file_offset, need, {});
    if (r.bytes < need) {
      const std::uint64_t have = r.bytes > layout.stream_skip ? r.bytes - layout.stream_skip : 0;
      throw IoError(concat(header.string(), ": ", where, " is truncated or corrupt: its compressed samples give ", have,
                           " bytes, but the header describes ", description, " (", data_bytes, " bytes)",
                           r.error.empty() ? std::string() : concat(" (zlib: ", r.error, ")")));
    }
    return;
  }
  const std::uint64_t size = file_size_or_throw(layout.file, header);
  std::uint64_t available = 0;
  if (layout.at_end) {
    available = size;
  } else {
    available = size > layout.file_offset ? size - layout.file_offset : 0;
  }
  if (layout.encoding == DataLayout::Encoding::kText) {
    // At least one character per value: a bound, not an exact size, but it keeps a
    // tiny file from claiming a huge image.
    if (available < values) {
      throw IoError(concat(header.string(), ": ", where, " is truncated: ", available,
                           " bytes of text cannot hold the ", values, " values of ", description));
    }
    return;
  }
  if (available < data_bytes) {
    throw IoError(concat(header.string(), ": ", where, " is truncated: it holds ", available,
                         " bytes of samples, but the header describes ", description, " (", data_bytes, " bytes)"));
  }
}

NiftiHeaderFacts inspect_nifti_header(const fs::path& path) {
  const std::string name = lower(path.filename().string());
  const bool gz = name.ends_with(".gz");
  std::array<unsigned char, 540> h{};
  std::size_t got = 0;
  if (gz) {
    const InflateResult r = inflate_prefix(path, 0, h.size(), h);
    got = static_cast<std::size_t>(std::min<std::uint64_t>(r.bytes, h.size()));
    if (got < 348 && !r.error.empty()) {
      header_error(path, concat("cannot decompress the NIfTI header: ", r.error));
    }
  } else {
    const std::string prefix = read_prefix(path, h.size());
    got = prefix.size();
    std::memcpy(h.data(), prefix.data(), got);
  }
  if (got < 348) header_error(path, concat("holds ", got, " bytes, less than a NIfTI header (348 bytes): truncated"));

  const std::int32_t size_le = load<std::int32_t>(h.data(), false);
  const std::int32_t size_sw = load<std::int32_t>(h.data(), true);
  int version = 0;
  bool swap = false;
  if (size_le == 348 || size_sw == 348) {
    version = 1;
    swap = size_le != 348;
  } else if (size_le == 540 || size_sw == 540) {
    version = 2;
    swap = size_le != 540;
  } else {
    header_error(path, concat("is not a NIfTI file (sizeof_hdr is ", size_le, ", expected 348 or 540)"));
  }
  if (version == 2 && got < 540) header_error(path, concat("holds ", got, " bytes, less than a NIfTI-2 header (540 bytes)"));

  NiftiHeaderFacts facts;
  std::int64_t dim[8];
  double pixdim[8];
  int datatype = 0;
  int bitpix = 0;
  double vox_offset = 0;
  double scl_slope = 0;
  double scl_inter = 0;
  if (version == 1) {
    if (std::memcmp(h.data() + 344, "n+1", 4) != 0) {
      header_error(path, "is not a single-file NIfTI-1 image (magic is not \"n+1\"; Analyze and .hdr/.img pairs are not supported)");
    }
    for (int i = 0; i < 8; ++i) dim[i] = load<std::int16_t>(h.data() + 40 + 2 * i, swap);
    datatype = load<std::int16_t>(h.data() + 70, swap);
    bitpix = load<std::int16_t>(h.data() + 72, swap);
    for (int i = 0; i < 8; ++i) pixdim[i] = load<float>(h.data() + 76 + 4 * i, swap);
    vox_offset = load<float>(h.data() + 108, swap);
    scl_slope = load<float>(h.data() + 112, swap);
    scl_inter = load<float>(h.data() + 116, swap);
  } else {
    if (std::memcmp(h.data() + 4, "n+2", 4) != 0) {
      header_error(path, "is not a single-file NIfTI-2 image (magic is not \"n+2\")");
    }
    datatype = load<std::int16_t>(h.data() + 12, swap);
    bitpix = load<std::int16_t>(h.data() + 14, swap);
    for (int i = 0; i < 8; ++i) dim[i] = load<std::int64_t>(h.data() + 16 + 8 * i, swap);
    for (int i = 0; i < 8; ++i) pixdim[i] = load<double>(h.data() + 104 + 8 * i, swap);
    vox_offset = static_cast<double>(load<std::int64_t>(h.data() + 168, swap));
    scl_slope = load<double>(h.data() + 176, swap);
    scl_inter = load<double>(h.data() + 184, swap);
  }

  if (dim[0] < 1 || dim[0] > 7) header_error(path, concat("dim[0] is ", dim[0], "; expected 1 to 7 dimensions"));
  facts.dimensions = static_cast<int>(dim[0]);
  std::uint64_t voxels = 1;
  for (int i = 1; i <= dim[0]; ++i) {
    if (dim[i] < 1) header_error(path, concat("dim[", i, "] is ", dim[i], "; expected a positive size"));
    if (static_cast<std::uint64_t>(dim[i]) > (std::uint64_t{1} << 40) / voxels) {
      header_error(path, "the image dimensions multiply to an impossible number of voxels");
    }
    voxels *= static_cast<std::uint64_t>(dim[i]);
  }
  facts.voxels = voxels;
  const std::optional<std::string> type = nifti_type_name(datatype);
  if (!type) header_error(path, concat("datatype ", datatype, " is not a NIfTI data type"));
  facts.component_type = *type;
  facts.datatype = datatype;
  if (bitpix <= 0 || bitpix % 8 != 0) header_error(path, concat("bitpix is ", bitpix, "; expected a whole number of bytes"));
  facts.bytes_per_voxel = static_cast<std::size_t>(bitpix / 8);

  static constexpr const char* kAxis[] = {"", "x", "y", "z"};
  for (int i = 1; i <= std::min<std::int64_t>(dim[0], 3); ++i) {
    if (!std::isfinite(pixdim[i]) || pixdim[i] <= 0.0) {
      throw InvalidInput(concat(path.string(), ": pixdim[", i, "] (the ", kAxis[i], " spacing) is ", pixdim[i],
                                "; expected a positive, finite spacing in mm"));
    }
  }
  const double min_offset = version == 1 ? 348.0 : 540.0;
  if (!std::isfinite(vox_offset) || vox_offset < min_offset || vox_offset > 1e12) {
    header_error(path, concat("vox_offset is ", vox_offset, "; expected the samples after the header"));
  }
  facts.swapped = swap;
  // niftilib's rule: a zero or non-finite scl_slope means no scaling at all.
  if (std::isfinite(scl_slope) && scl_slope != 0.0) {
    facts.scl_slope = scl_slope;
    facts.scl_inter = std::isfinite(scl_inter) ? scl_inter : 0.0;
  }
  if (gz) {
    facts.layout = {path, DataLayout::Encoding::kCompressed, 0, static_cast<std::uint64_t>(vox_offset), false};
  } else {
    facts.layout = {path, DataLayout::Encoding::kRaw, static_cast<std::uint64_t>(vox_offset), 0, false};
  }
  return facts;
}

void read_nifti_samples(const fs::path& path, const NiftiHeaderFacts& facts, std::span<float> out) {
  const std::size_t size = facts.bytes_per_voxel;
  // The decoder of one sample of the on-disk type, scaled as niftilib scales.
  const double slope = facts.scl_slope;
  const double inter = facts.scl_inter;
  const bool swap = facts.swapped;
  float (*decode)(const unsigned char*, bool, double, double) = nullptr;
  auto expect = [&](std::size_t bytes) {
    if (size != bytes) {
      throw IoError(concat(path.string(), ": bitpix ", 8 * size, " does not match datatype ", facts.component_type));
    }
  };
#define COLONRAY_NIFTI_TYPE(T)                                                                     \
  decode = [](const unsigned char* p, bool sw, double m, double b) {                               \
    return static_cast<float>(static_cast<double>(load<T>(p, sw)) * m + b);                          \
  };                                                                                               \
  expect(sizeof(T))
  switch (facts.datatype) {
    case 2: COLONRAY_NIFTI_TYPE(std::uint8_t); break;
    case 256: COLONRAY_NIFTI_TYPE(std::int8_t); break;
    case 4: COLONRAY_NIFTI_TYPE(std::int16_t); break;
    case 512: COLONRAY_NIFTI_TYPE(std::uint16_t); break;
    case 8: COLONRAY_NIFTI_TYPE(std::int32_t); break;
    case 768: COLONRAY_NIFTI_TYPE(std::uint32_t); break;
    case 1024: COLONRAY_NIFTI_TYPE(std::int64_t); break;
    case 1280: COLONRAY_NIFTI_TYPE(std::uint64_t); break;
    case 16: COLONRAY_NIFTI_TYPE(float); break;
    case 64: COLONRAY_NIFTI_TYPE(double); break;
    default:
      throw InvalidInput(concat(path.string(), ": NIfTI datatype ", facts.component_type,
                                " is not supported; expected an integer or floating-point scalar"));
  }
#undef COLONRAY_NIFTI_TYPE
  const std::uint64_t need = static_cast<std::uint64_t>(out.size()) * size;
  std::uint64_t skip = facts.layout.stream_skip;
  std::size_t done = 0;  // samples written
  unsigned char partial[8];
  std::size_t partial_n = 0;
  auto consume = [&](const unsigned char* data, std::size_t n) {
    if (skip > 0) {
      const std::size_t k = static_cast<std::size_t>(std::min<std::uint64_t>(skip, n));
      data += k;
      n -= k;
      skip -= k;
    }
    if (partial_n > 0) {  // a sample split between two pieces
      const std::size_t k = std::min(n, size - partial_n);
      std::memcpy(partial + partial_n, data, k);
      partial_n += k;
      data += k;
      n -= k;
      if (partial_n < size) return;
      if (done < out.size()) out[done++] = decode(partial, swap, slope, inter);
      partial_n = 0;
    }
    const std::size_t whole = std::min(n / size, out.size() - done);
    for (std::size_t s = 0; s < whole; ++s) out[done + s] = decode(data + s * size, swap, slope, inter);
    done += whole;
    data += whole * size;
    n -= whole * size;
    if (done < out.size() && n > 0) {
      std::memcpy(partial, data, n);
      partial_n = n;
    }
  };
  if (facts.layout.encoding == DataLayout::Encoding::kCompressed) {
    const InflateResult r = inflate_stream(path, facts.layout.file_offset, facts.layout.stream_skip + need, consume);
    if (!r.error.empty() && done < out.size()) throw IoError(concat(path.string(), ": cannot decompress the samples: ", r.error));
  } else {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw IoError(concat(path.string(), ": cannot open"));
    in.seekg(static_cast<std::streamoff>(facts.layout.file_offset));
    std::vector<unsigned char> buffer(1 << 20);
    while (done < out.size() && in) {
      in.read(reinterpret_cast<char*>(buffer.data()), static_cast<std::streamsize>(buffer.size()));
      consume(buffer.data(), static_cast<std::size_t>(in.gcount()));
    }
  }
  if (done < out.size()) {
    throw IoError(concat(path.string(), ": the samples end after ", done, " of ", out.size(), " voxels (truncated)"));
  }
}

DataLayout inspect_nrrd_header(const fs::path& path, bool& has_spacing) {
  has_spacing = false;
  const std::string text = read_prefix(path, kMaxTextHeader);
  if (!text.starts_with("NRRD")) header_error(path, "is not a NRRD file (it does not start with \"NRRD\")");
  std::string encoding = "raw";
  std::optional<std::string> data_file;
  std::int64_t line_skip = 0;
  std::int64_t byte_skip = 0;
  std::optional<std::uint64_t> data_start;  // attached data: just after the blank line
  std::size_t pos = text.find('\n');
  if (pos == std::string::npos) header_error(path, "the NRRD header has no end of line");
  ++pos;
  while (pos < text.size()) {
    std::size_t end = text.find('\n', pos);
    if (end == std::string::npos) {
      if (text.size() == kMaxTextHeader) header_error(path, "the NRRD header is longer than 1 MiB");
      end = text.size();
    }
    const std::string line = trim(std::string_view(text).substr(pos, end - pos));
    const std::size_t next = std::min(end + 1, text.size());
    if (line.empty()) {
      data_start = next;
      break;
    }
    pos = next;
    if (line[0] == '#' || line.find(":=") != std::string::npos) continue;
    const std::size_t colon = line.find(':');
    if (colon == std::string::npos) header_error(path, concat("malformed NRRD header line \"", line, "\""));
    const std::string field = lower(trim(std::string_view(line).substr(0, colon)));
    const std::string value = trim(std::string_view(line).substr(colon + 1));
    auto parse_int = [&](const std::string& v) {
      try {
        std::size_t used = 0;
        const long long n = std::stoll(v, &used);
        if (used != v.size()) throw std::invalid_argument(v);
        return static_cast<std::int64_t>(n);
      } catch (const std::exception&) {
        header_error(path, concat("NRRD field \"", field, "\" is \"", v, "\"; expected an integer"));
      }
    };
    if (field == "encoding") {
      encoding = lower(value);
    } else if (field == "data file" || field == "datafile") {
      if (value.starts_with("LIST") || value.find('%') != std::string::npos) {
        // File names follow on the next lines: nothing more to parse.
        throw InvalidInput(concat(path.string(), ": NRRD data split over several files (\"data file: ", value,
                                  "\") is not supported; expected one data file"));
      }
      data_file = value;
    } else if (field == "line skip" || field == "lineskip") {
      line_skip = parse_int(value);
    } else if (field == "byte skip" || field == "byteskip") {
      byte_skip = parse_int(value);
    } else if (field == "spacings" || field == "space directions") {
      has_spacing = true;
    }
  }

  DataLayout layout;
  if (encoding == "raw") {
    layout.encoding = DataLayout::Encoding::kRaw;
  } else if (encoding == "gzip" || encoding == "gz") {
    layout.encoding = DataLayout::Encoding::kCompressed;
  } else if (encoding == "ascii" || encoding == "text" || encoding == "txt" || encoding == "hex") {
    layout.encoding = DataLayout::Encoding::kText;
  } else {
    throw InvalidInput(concat(path.string(), ": NRRD encoding \"", encoding, "\" is not supported; expected raw, gzip, ascii or hex"));
  }
  if (data_file) {
    fs::path file(*data_file);
    if (file.is_relative()) file = path.parent_path() / file;
    layout.file = file;
    layout.file_offset = 0;
  } else {
    if (!data_start) header_error(path, "the NRRD header is not ended by a blank line, so there are no samples (truncated?)");
    layout.file = path;
    layout.file_offset = *data_start;
  }
  if (line_skip < 0) header_error(path, concat("NRRD line skip is ", line_skip));
  layout.file_offset = skip_lines(layout.file, layout.file_offset, line_skip, path);
  if (byte_skip == -1) {
    if (layout.encoding != DataLayout::Encoding::kRaw) header_error(path, "NRRD byte skip -1 needs raw encoding");
    layout.at_end = true;
  } else if (byte_skip < 0) {
    header_error(path, concat("NRRD byte skip is ", byte_skip));
  } else if (layout.encoding == DataLayout::Encoding::kCompressed) {
    layout.stream_skip = static_cast<std::uint64_t>(byte_skip);  // NRRD skips bytes after decompression
  } else {
    layout.file_offset += static_cast<std::uint64_t>(byte_skip);
  }
  return layout;
}

DataLayout inspect_metaimage_header(const fs::path& path) {
  const std::string text = read_prefix(path, kMaxTextHeader);
  std::optional<std::string> data_file;
  std::uint64_t data_start = 0;
  bool compressed = false;
  bool binary = true;
  std::int64_t header_size = 0;
  std::size_t pos = 0;
  bool any_field = false;
  while (pos < text.size()) {
    std::size_t end = text.find('\n', pos);
    if (end == std::string::npos) end = text.size();
    const std::string line = trim(std::string_view(text).substr(pos, end - pos));
    pos = std::min(end + 1, text.size());
    if (line.empty()) continue;
    const std::size_t eq = line.find('=');
    if (eq == std::string::npos) {
      header_error(path, concat("malformed MetaImage header line \"", line.substr(0, 80), "\""));
    }
    any_field = true;
    const std::string key = trim(std::string_view(line).substr(0, eq));
    const std::string value = trim(std::string_view(line).substr(eq + 1));
    if (key == "ElementDataFile") {
      data_file = value;
      data_start = end + 1;  // LOCAL samples start on the next byte
      break;
    }
    if (key == "ElementSpacing") {
      // Checked here: MetaIO fails on "nan" with messages on stderr only, and passes 0
      // and negative spacings through.
      std::istringstream values(value);
      std::string item;
      int axis = 0;
      while (values >> item) {
        char* stop = nullptr;
        const double v = std::strtod(item.c_str(), &stop);
        if (stop != item.c_str() + item.size() || !std::isfinite(v) || v <= 0.0) {
          throw InvalidInput(concat(path.string(), ": ElementSpacing ", axis < 3 ? std::string(1, "xyz"[axis]) : concat(axis),
                                    " is ", item, "; expected a positive, finite spacing in mm"));
        }
        ++axis;
      }
    }
    if (key == "CompressedData") compressed = lower(value) == "true";
    if (key == "BinaryData") binary = lower(value) == "true";
    if (key == "HeaderSize") {
      try {
        header_size = std::stoll(value);
      } catch (const std::exception&) {
        header_error(path, concat("MetaImage HeaderSize is \"", value, "\"; expected an integer"));
      }
    }
  }
  if (!any_field) header_error(path, "is not a MetaImage file (no \"Key = Value\" header)");
  if (!data_file) {
    if (text.size() == kMaxTextHeader) header_error(path, "the MetaImage header is longer than 1 MiB");
    header_error(path, "the MetaImage header has no ElementDataFile line (truncated?)");
  }
  DataLayout layout;
  layout.encoding = compressed ? DataLayout::Encoding::kCompressed
                               : (binary ? DataLayout::Encoding::kRaw : DataLayout::Encoding::kText);
  const std::string& v = *data_file;
  if (v == "LOCAL" || v == "Local" || v == "local") {
    layout.file = path;
    layout.file_offset = data_start;
    return layout;
  }
  if (v.starts_with("LIST") || v.find('%') != std::string::npos) {
    throw InvalidInput(concat(path.string(), ": MetaImage data split over several files (ElementDataFile = ", v,
                              ") is not supported; expected LOCAL or one data file"));
  }
  fs::path file(v);
  if (file.is_relative()) file = path.parent_path() / file;
  layout.file = file;
  if (header_size == -1) {
    if (compressed) header_error(path, "MetaImage HeaderSize -1 cannot be used with compressed data");
    layout.at_end = true;
  } else if (header_size > 0) {
    layout.file_offset = static_cast<std::uint64_t>(header_size);
  }
  return layout;
}

}  // namespace colonray::io_detail
