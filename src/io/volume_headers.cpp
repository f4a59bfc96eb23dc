// Header checks that run before any voxel buffer is allocated.
//
// Why by hand: ITK 5.2 reads a truncated .nii/.nii.gz silently (missing voxels as 0),
// allocates and zero-fills the full claimed size of a truncated .mha, and niftilib
// replaces a zero or NaN pixdim by 1 without a word (all measured, shared/LIBS.md). So
// colonray reads the few header fields that locate the samples itself and checks that
// the file really holds them; ITK still does all the actual decoding.
#include <zlib.h>

#include <algorithm>
#include <array>
#include <bit>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <functional>
#include <limits>
#include <cerrno>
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

// `s` with every byte outside printable ASCII as \xNN, for messages quoting a header.
std::string printable(std::string_view s) {
  std::string out;
  for (const unsigned char c : s) {
    if (c >= 0x20 && c < 0x7f) {
      out += static_cast<char>(c);
    } else {
      char hex[8];
      std::snprintf(hex, sizeof hex, "\\x%02x", c);
      out += hex;
    }
  }
  return out;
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
  // No more than the file holds: a fresh 1 MiB buffer for a 300-byte header cost more
  // than the whole rest of reading it (measured while fuzzing).
  std::error_code ec;
  const std::uintmax_t size = fs::file_size(file, ec);
  std::string text(ec ? limit : static_cast<std::size_t>(std::min<std::uintmax_t>(size, limit)), '\0');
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

// A double as float32 for a NIfTI-1 field, clamped to the float range (finite input).
float to_float(double v) {
  if (!std::isfinite(v)) return static_cast<float>(v);
  return static_cast<float>(std::clamp(v, -static_cast<double>(std::numeric_limits<float>::max()),
                                       static_cast<double>(std::numeric_limits<float>::max())));
}

// True if the 3 x 3 matrix with these columns is far from singular: |det| against the
// product of the column lengths (1 for an orthonormal matrix, 0 for a singular one).
bool well_conditioned(const double (&m)[3][3]) {
  const double det = m[0][0] * (m[1][1] * m[2][2] - m[2][1] * m[1][2]) - m[1][0] * (m[0][1] * m[2][2] - m[2][1] * m[0][2]) +
                     m[2][0] * (m[0][1] * m[1][2] - m[1][1] * m[0][2]);
  double product = 1.0;
  for (const auto& column : m) product *= std::sqrt(column[0] * column[0] + column[1] * column[1] + column[2] * column[2]);
  return std::isfinite(det) && std::isfinite(product) && product > 0.0 && std::abs(det) > 1e-6 * product;
}

// The transforms ITK would use: a non-finite value makes ITK 5.2 abort the process in
// vnl ("matrix has non-finite elements"), a singular one gives a NaN direction. So
// both are refused here, before ITK opens the file. Only the transforms a code selects
// are checked (niftilib ignores the others).
void check_nifti_transforms(const fs::path& path, int qform_code, int sform_code, double qfac, const double (&quatern)[3],
                            const double (&qoffset)[3], const double (&srow)[3][4]) {
  auto refuse = [&](const std::string& field, double v, const char* what) {
    throw InvalidInput(concat(path.string(), ": ", field, " is ", v, "; expected ", what));
  };
  if (qform_code != 0) {
    static constexpr const char* kQ[] = {"quatern_b", "quatern_c", "quatern_d"};
    static constexpr const char* kO[] = {"qoffset_x", "qoffset_y", "qoffset_z"};
    for (int i = 0; i < 3; ++i) {
      if (!std::isfinite(quatern[i])) refuse(kQ[i], quatern[i], "a finite quaternion component (the qform rotation)");
      if (!std::isfinite(qoffset[i]) || std::abs(qoffset[i]) > 1e9) refuse(kO[i], qoffset[i], "a finite origin in mm");
    }
    if (!std::isfinite(qfac)) refuse("pixdim[0] (qfac)", qfac, "-1 or 1");
    // niftilib takes a = sqrt(1 - b² - c² - d²) and normalises (b, c, d) beyond 1.
    if (quatern[0] * quatern[0] + quatern[1] * quatern[1] + quatern[2] * quatern[2] > 1.0 + 1e-3) {
      throw InvalidInput(concat(path.string(), ": the qform quaternion (", quatern[0], ", ", quatern[1], ", ", quatern[2],
                                ") is longer than 1; expected the b, c, d parts of a unit quaternion"));
    }
  }
  if (sform_code != 0) {
    static constexpr const char* kRow[] = {"srow_x", "srow_y", "srow_z"};
    double m[3][3];
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 4; ++c) {
        const double v = srow[r][c];
        if (!std::isfinite(v) || std::abs(v) > 1e9) {
          refuse(concat(kRow[r], "[", c, "]"), v, concat("a finite sform entry (sform_code ", sform_code, ")").c_str());
        }
        if (c < 3) m[c][r] = v;
      }
    }
    if (!well_conditioned(m)) {
      throw InvalidInput(concat(path.string(), ": the sform matrix (srow_x/y/z, sform_code ", sform_code,
                                ") is singular; expected three independent axes"));
    }
  }
}

// Whitespace-separated numbers of a text header (strtod syntax, "nan" and "inf" too).
std::optional<std::vector<double>> parse_number_list(std::string_view text) {
  std::vector<double> out;
  std::istringstream in{std::string(text)};
  std::string item;
  while (in >> item) {
    char* stop = nullptr;
    const double v = std::strtod(item.c_str(), &stop);
    if (stop != item.c_str() + item.size()) return std::nullopt;
    out.push_back(v);
  }
  return out;
}

// NRRD "space directions" (vectors or "none" per axis) and "space origin" (one vector):
// each component finite, and the direction vectors of the spatial axes independent.
// ITK turns them into a vnl matrix that aborts the process on a non-finite entry.
void check_nrrd_vectors(const fs::path& path, const std::string& field, const std::string& value, bool directions) {
  std::vector<std::array<double, 3>> vectors;
  std::size_t pos = 0;
  for (;;) {
    while (pos < value.size() && (value[pos] == ' ' || value[pos] == '\t')) ++pos;
    if (pos >= value.size()) break;
    if (value.compare(pos, 4, "none") == 0) {
      pos += 4;
      continue;
    }
    const std::size_t close = value.find(')', pos);
    if (value[pos] != '(' || close == std::string::npos) {
      throw InvalidInput(concat(path.string(), ": NRRD ", field, " \"", value.substr(0, 120),
                                "\" is malformed; expected vectors such as (1,0,0)"));
    }
    std::string inner = value.substr(pos + 1, close - pos - 1);
    std::replace(inner.begin(), inner.end(), ',', ' ');
    const auto numbers = parse_number_list(inner);
    if (!numbers || numbers->empty() || numbers->size() > 3) {
      throw InvalidInput(concat(path.string(), ": NRRD ", field, " vector (", value.substr(pos + 1, close - pos - 1),
                                ") is malformed; expected 3 numbers"));
    }
    std::array<double, 3> v{0.0, 0.0, 0.0};
    for (std::size_t i = 0; i < numbers->size(); ++i) {
      v[i] = (*numbers)[i];
      if (!std::isfinite(v[i]) || std::abs(v[i]) > 1e9) {
        throw InvalidInput(concat(path.string(), ": NRRD ", field, " has the component ", v[i],
                                  "; expected finite values in mm"));
      }
    }
    vectors.push_back(v);
    pos = close + 1;
  }
  if (!directions) return;
  if (vectors.size() == 3) {
    double m[3][3];
    for (int c = 0; c < 3; ++c) {
      for (int r = 0; r < 3; ++r) m[c][r] = vectors[static_cast<std::size_t>(c)][static_cast<std::size_t>(r)];
    }
    if (!well_conditioned(m)) {
      throw InvalidInput(concat(path.string(), ": NRRD space directions \"", value.substr(0, 120),
                                "\" are singular; expected three independent axes"));
    }
  }
}

// MetaImage TransformMatrix (or its synonyms Rotation, Orientation): 9 finite values of
// an invertible matrix; Offset (Position, Origin) and CenterOfRotation: finite values.
void check_metaimage_geometry(const fs::path& path, const std::string& key, const std::string& value) {
  const bool matrix = key == "TransformMatrix" || key == "Rotation" || key == "Orientation";
  const bool vector = key == "Offset" || key == "Position" || key == "Origin" || key == "CenterOfRotation";
  if (!matrix && !vector) return;
  const auto numbers = parse_number_list(value);
  if (!numbers) {
    throw InvalidInput(concat(path.string(), ": MetaImage ", key, " \"", value.substr(0, 120), "\" is not a list of numbers"));
  }
  for (double v : *numbers) {
    if (!std::isfinite(v) || std::abs(v) > 1e9) {
      throw InvalidInput(concat(path.string(), ": MetaImage ", key, " holds ", v, "; expected finite values"));
    }
  }
  if (matrix && numbers->size() == 9) {
    double m[3][3];
    for (int c = 0; c < 3; ++c) {
      for (int r = 0; r < 3; ++r) m[c][r] = (*numbers)[static_cast<std::size_t>(3 * c + r)];
    }
    if (!well_conditioned(m)) {
      throw InvalidInput(concat(path.string(), ": MetaImage ", key, " ", value, " is singular; expected an invertible direction matrix"));
    }
  }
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
  int qform_code = 0;
  int sform_code = 0;
  int xyzt_units = 0;
  double quatern[3];  // b, c, d
  double qoffset[3];
  double srow[3][4];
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
    xyzt_units = h[123];
    qform_code = load<std::int16_t>(h.data() + 252, swap);
    sform_code = load<std::int16_t>(h.data() + 254, swap);
    for (int i = 0; i < 3; ++i) quatern[i] = load<float>(h.data() + 256 + 4 * i, swap);
    for (int i = 0; i < 3; ++i) qoffset[i] = load<float>(h.data() + 268 + 4 * i, swap);
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 4; ++c) srow[r][c] = load<float>(h.data() + 280 + 16 * r + 4 * c, swap);
    }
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
    qform_code = load<std::int32_t>(h.data() + 344, swap);
    sform_code = load<std::int32_t>(h.data() + 348, swap);
    for (int i = 0; i < 3; ++i) quatern[i] = load<double>(h.data() + 352 + 8 * i, swap);
    for (int i = 0; i < 3; ++i) qoffset[i] = load<double>(h.data() + 376 + 8 * i, swap);
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 4; ++c) srow[r][c] = load<double>(h.data() + 400 + 32 * r + 8 * c, swap);
    }
    xyzt_units = load<std::int32_t>(h.data() + 500, swap);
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
  check_nifti_transforms(path, qform_code, sform_code, pixdim[0], quatern, qoffset, srow);
  if (!std::isfinite(vox_offset) || vox_offset < 0.0 || vox_offset > 1e12) {
    header_error(path, concat("vox_offset is ", vox_offset, "; expected the samples after the header"));
  }
  // niftilib's rule: samples of a single-file image never start inside the header and
  // its 4 extension bytes (nibabel's standard.nii.gz has vox_offset 0).
  vox_offset = std::max(vox_offset, version == 1 ? 352.0 : 544.0);
  facts.swapped = swap;
  facts.version = version;
  if (version == 2) {
    // The NIfTI-1 header ITK reads in its place: the same fields (transforms rounded to
    // float32, as NIfTI-1 stores them), so both versions follow one set of geometry rules.
    for (int i = 0; i <= dim[0]; ++i) {
      if (dim[i] > 32767) {
        throw InvalidInput(concat(path.string(), ": NIfTI-2 dim[", i, "] is ", dim[i],
                                  "; colonray reads NIfTI-2 images of at most 32767 voxels along each axis"));
      }
    }
    std::array<unsigned char, 352>& n1 = facts.nifti1_header;
    n1.fill(0);
    auto put = [&](std::size_t at, auto value) { std::memcpy(n1.data() + at, &value, sizeof(value)); };
    put(0, std::int32_t{348});
    put(39, h[524]);  // dim_info
    for (int i = 0; i < 8; ++i) put(40 + 2 * static_cast<std::size_t>(i), static_cast<std::int16_t>(i <= dim[0] ? dim[i] : 1));
    put(70, static_cast<std::int16_t>(datatype));
    put(72, static_cast<std::int16_t>(bitpix));
    for (int i = 0; i < 8; ++i) put(76 + 4 * static_cast<std::size_t>(i), to_float(pixdim[i]));
    put(108, 352.0f);
    put(112, to_float(scl_slope));
    put(116, to_float(scl_inter));
    put(123, static_cast<unsigned char>(xyzt_units));
    put(252, static_cast<std::int16_t>(std::clamp(qform_code, -32768, 32767)));
    put(254, static_cast<std::int16_t>(std::clamp(sform_code, -32768, 32767)));
    for (int i = 0; i < 3; ++i) put(256 + 4 * static_cast<std::size_t>(i), to_float(quatern[i]));
    for (int i = 0; i < 3; ++i) put(268 + 4 * static_cast<std::size_t>(i), to_float(qoffset[i]));
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 4; ++c) put(280 + 16 * static_cast<std::size_t>(r) + 4 * static_cast<std::size_t>(c), to_float(srow[r][c]));
    }
    std::memcpy(n1.data() + 344, "n+1", 4);
  }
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
    // No larger than the samples: a zero-filled 1 MiB buffer for a file of a few hundred
    // bytes cost more than reading it.
    std::vector<unsigned char> buffer(static_cast<std::size_t>(std::min<std::uint64_t>(need, 1 << 20)));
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
  // NrrdIO formats its error messages, which quote the offending header line, into a
  // 1025-byte buffer on the stack without a bound (biffMsgAddVL): a longer line that it
  // cannot parse overflowed it (stack smashing, found by fuzzing). Lines are therefore
  // limited to less than half of that, so that even a message quoting a line twice fits.
  constexpr std::size_t kMaxNrrdLine = 480;
  std::size_t line_number = 1;
  auto check_length = [&](std::size_t begin, std::size_t end) {
    if (end - begin > kMaxNrrdLine) {
      header_error(path, concat("line ", line_number, " of the NRRD header is ", end - begin,
                                " bytes long; at most ", kMaxNrrdLine, " are read"));
    }
  };
  std::size_t pos = text.find('\n');
  if (pos == std::string::npos) header_error(path, "the NRRD header has no end of line");
  check_length(0, pos);
  ++pos;
  while (pos < text.size()) {
    std::size_t end = text.find('\n', pos);
    if (end == std::string::npos) {
      if (text.size() == kMaxTextHeader) header_error(path, "the NRRD header is longer than 1 MiB");
      end = text.size();
    }
    ++line_number;
    check_length(pos, end);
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
    } else if (field == "spacings") {
      has_spacing = true;
    } else if (field == "space directions") {
      has_spacing = true;
      check_nrrd_vectors(path, field, value, true);
    } else if (field == "space origin") {
      check_nrrd_vectors(path, field, value, false);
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
  std::optional<std::uint64_t> compressed_size;
  std::int64_t header_size = 0;
  std::size_t pos = 0;
  bool any_field = false;
  while (pos < text.size()) {
    std::size_t end = text.find('\n', pos);
    if (end == std::string::npos) end = text.size();
    const std::string_view raw_line = std::string_view(text).substr(pos, end - pos);
    const std::string line = trim(raw_line);
    pos = std::min(end + 1, text.size());
    // MetaIO reads a key up to the next '=' across lines into a 255-byte buffer with
    // strcpy: NUL bytes or a long key overflow it (found by fuzzing). No real header has either.
    if (raw_line.find('\0') != std::string_view::npos) header_error(path, "the MetaImage header holds a NUL byte");
    if (line.empty()) continue;
    if (line.find('=') != std::string::npos && line.find('=') > 200) {
      header_error(path, "a MetaImage header key is longer than 200 characters");
    }
    const std::size_t eq = line.find('=');
    if (eq == std::string::npos) {
      header_error(path, concat("malformed MetaImage header line \"", line.substr(0, 80), "\""));
    }
    any_field = true;
    const std::string key = trim(std::string_view(line).substr(0, eq));
    const std::string value = trim(std::string_view(line).substr(eq + 1));
    // MetaIO copies string values (ObjectType, Comment, Name, ElementDataFile, ...) into
    // 255-byte fields with strcpy: a longer value overflows them (found by fuzzing).
    if (value.size() > 254) {
      throw InvalidInput(concat(path.string(), ": the MetaImage header value of ", printable(key.substr(0, 40)), " is ",
                                value.size(), " characters long; MetaIO reads at most 254"));
    }
    // A key is a MetaIO field name. Carriage returns inside a line (other than the one of
    // a CRLF ending, which trim drops) or a key with spaces or control characters are
    // read differently by MetaIO than here: it took "NDims \r\r\r\rX = 26027209412102947"
    // as a huge NDims and hung reading that many numbers (found by fuzzing).
    if (line.find('\r') != std::string::npos ||
        key.empty() || !std::all_of(key.begin(), key.end(), [](unsigned char c) { return std::isalnum(c) || c == '_'; })) {
      header_error(path, concat("malformed MetaImage header line \"", printable(line.substr(0, 80)), "\""));
    }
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
    check_metaimage_geometry(path, key, value);
    if (key == "NDims") {
      // MetaIO reads NDims numbers for every array field: a huge NDims makes it hang.
      char* stop = nullptr;
      const long n = std::strtol(value.c_str(), &stop, 10);
      if (stop == value.c_str() || *stop != '\0' || n < 1 || n > 10) {
        throw InvalidInput(concat(path.string(), ": MetaImage NDims is \"", value.substr(0, 40),
                                  "\"; expected 1 to 10 dimensions"));
      }
    }
    if (key == "CompressedData") compressed = lower(value) == "true";
    if (key == "CompressedDataSize") {
      // MetaIO allocates this many bytes before reading (found by fuzzing): check it
      // against the file below, before ITK sees the header.
      char* stop = nullptr;
      errno = 0;
      const unsigned long long n = std::strtoull(value.c_str(), &stop, 10);
      if (value.empty() || value[0] == '-' || stop != value.c_str() + value.size() || errno == ERANGE) {
        header_error(path, concat("MetaImage CompressedDataSize is \"", value.substr(0, 40),
                                  "\"; expected a whole number of bytes"));
      }
      compressed_size = n;
    }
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
  // The compressed stream cannot be longer than what the data file holds after the header.
  const auto check_compressed_size = [&](const DataLayout& l) {
    if (!compressed_size) return;
    std::error_code ec;
    const std::uint64_t size = fs::file_size(l.file, ec);
    if (ec) return;  // a missing data file is reported when it is read
    const std::uint64_t available = size > l.file_offset ? size - l.file_offset : 0;
    if (*compressed_size > available) {
      header_error(path, concat("truncated: MetaImage CompressedDataSize is ", *compressed_size, " bytes but ",
                                l.file.string(), " holds only ", available, " bytes of data"));
    }
  };
  DataLayout layout;
  layout.encoding = compressed ? DataLayout::Encoding::kCompressed
                               : (binary ? DataLayout::Encoding::kRaw : DataLayout::Encoding::kText);
  const std::string& v = *data_file;
  if (v == "LOCAL" || v == "Local" || v == "local") {
    layout.file = path;
    layout.file_offset = data_start;
    check_compressed_size(layout);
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
  check_compressed_size(layout);
  return layout;
}

}  // namespace colonray::io_detail
