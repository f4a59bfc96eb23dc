// NIfTI, NRRD and MetaImage through ITK 5.2's ImageIO classes. The only translation
// unit that includes ITK headers (about 6 s to compile).
//
// Why the ImageIO objects and not itk::ImageFileReader/Writer: the reader allocates the
// whole image its header claims before a byte of samples is read (a 110 KB .mha
// claiming 1200^3 voxels allocated 10 GB), while with the IO object colonray checks the
// header against the file and the memory limit between ReadImageInformation() (header
// only) and Read() into its own buffer. The IO is chosen from the extension, so no IO
// factory registration (ITK_USE_FILE) is needed and no other reader can claim a file.
// ITK does the parts that are easy to get wrong: NIfTI's RAS → LPS conversion of the
// qform/sform (keeping the voxel order), scl_slope/scl_inter, NRRD space directions and
// spaces other than LPS, byte order and decompression.
#include <itkImageIOBase.h>
#include <itkImageIORegion.h>
#include <itkMetaImageIO.h>
#include <itkNiftiImageIO.h>
#include <itkNrrdImageIO.h>

#include <stdlib.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <optional>
#include <span>

#include "src/core/check.h"
#include "src/core/errors.h"
#include "src/io/volume_io_internal.h"

namespace colonray::io_detail {

namespace fs = std::filesystem;

namespace {

itk::ImageIOBase::Pointer make_io(VolumeFormat format) {
  switch (format) {
    case VolumeFormat::kNifti: return itk::NiftiImageIO::New().GetPointer();
    case VolumeFormat::kNrrd: return itk::NrrdImageIO::New().GetPointer();
    case VolumeFormat::kMetaImage: return itk::MetaImageIO::New().GetPointer();
    default: break;
  }
  CHECK(false, "no ITK IO for format ", to_string(format));
  return nullptr;
}

// ITK's exception descriptions span lines and repeat the class name; one line is enough.
std::string describe(const itk::ExceptionObject& e) {
  std::string text = e.GetDescription();
  std::replace(text.begin(), text.end(), '\n', ' ');
  while (!text.empty() && (text.back() == ' ' || text.back() == '\r')) text.pop_back();
  return text;
}

struct Component {
  std::string name;                 // "int16", ...
  std::optional<SampleType> type;   // empty for 64-bit integers
  bool int64 = false;
  bool is_signed = false;
};

std::optional<Component> component_of(itk::IOComponentEnum c, std::size_t size) {
  using E = itk::IOComponentEnum;
  switch (c) {
    case E::UCHAR: return Component{"uint8", SampleType::kUInt8};
    case E::CHAR: return Component{"int8", SampleType::kInt8};
    case E::USHORT: return Component{"uint16", SampleType::kUInt16};
    case E::SHORT: return Component{"int16", SampleType::kInt16};
    case E::UINT: return Component{"uint32", SampleType::kUInt32};
    case E::INT: return Component{"int32", SampleType::kInt32};
    case E::ULONG:
    case E::ULONGLONG:
      if (size == 4) return Component{"uint32", SampleType::kUInt32};
      return Component{"uint64", std::nullopt, true, false};
    case E::LONG:
    case E::LONGLONG:
      if (size == 4) return Component{"int32", SampleType::kInt32};
      return Component{"int64", std::nullopt, true, true};
    case E::FLOAT: return Component{"float32", SampleType::kFloat32};
    case E::DOUBLE: return Component{"float64", SampleType::kFloat64};
    default: return std::nullopt;
  }
}

itk::IOComponentEnum itk_component(SampleType type) {
  using E = itk::IOComponentEnum;
  switch (type) {
    case SampleType::kUInt8: return E::UCHAR;
    case SampleType::kInt8: return E::CHAR;
    case SampleType::kUInt16: return E::USHORT;
    case SampleType::kInt16: return E::SHORT;
    case SampleType::kUInt32: return E::UINT;
    case SampleType::kInt32: return E::INT;
    case SampleType::kFloat32: return E::FLOAT;
    case SampleType::kFloat64: return E::DOUBLE;
  }
  return E::UNKNOWNCOMPONENTTYPE;
}

// A header written to a temporary file of its own for ITK to read, removed on destruction.
class HeaderFile {
 public:
  explicit HeaderFile(std::span<const unsigned char> bytes) {
    std::error_code ec;
    fs::path dir = fs::temp_directory_path(ec);
    if (ec) dir = "/tmp";
    std::string name = (dir / "colonray-nifti2-XXXXXX.nii").string();
    const int fd = mkstemps(name.data(), 4);
    if (fd < 0) throw IoError(concat(name, ": cannot create a temporary file: ", std::strerror(errno)));
    path_ = name;
    const bool written = ::write(fd, bytes.data(), bytes.size()) == static_cast<ssize_t>(bytes.size());
    ::close(fd);
    if (!written) {
      fs::remove(path_, ec);
      throw IoError(concat(name, ": cannot write a temporary file"));
    }
  }
  ~HeaderFile() {
    std::error_code ec;
    fs::remove(path_, ec);
  }
  HeaderFile(const HeaderFile&) = delete;
  HeaderFile& operator=(const HeaderFile&) = delete;
  const fs::path& path() const { return path_; }

 private:
  fs::path path_;
};

template <typename T>
void decode_int64(const unsigned char* bytes, std::size_t count, float* out) {
  for (std::size_t n = 0; n < count; ++n) {
    T v;
    std::memcpy(&v, bytes + n * sizeof(T), sizeof(T));
    out[n] = static_cast<float>(v);
  }
}

}  // namespace

Volume read_itk_volume(const fs::path& path, VolumeFormat format, const VolumeReadOptions& options,
                       VolumeInfo* info) {
  // 1. colonray's own look at the header: where the samples are (no ITK yet).
  DataLayout layout;
  std::optional<NiftiHeaderFacts> nifti;
  bool has_spacing = true;
  switch (format) {
    case VolumeFormat::kNifti:
      nifti = inspect_nifti_header(path);
      layout = nifti->layout;
      break;
    case VolumeFormat::kNrrd: layout = inspect_nrrd_header(path, has_spacing); break;
    case VolumeFormat::kMetaImage: layout = inspect_metaimage_header(path); break;
    default: CHECK(false, "not an ITK format");
  }

  // 2. ITK reads the header only (for NIfTI-2, the equivalent NIfTI-1 header).
  std::optional<HeaderFile> nifti1;
  if (nifti && nifti->version == 2) nifti1.emplace(nifti->nifti1_header);
  const fs::path header = nifti1 ? nifti1->path() : path;
  itk::ImageIOBase::Pointer io = make_io(format);
  try {
    if (!io->CanReadFile(header.c_str())) {
      throw IoError(concat(path.string(), ": not a readable ", to_string(format), " file"));
    }
    io->SetFileName(header.string());
    io->ReadImageInformation();
  } catch (const itk::ExceptionObject& e) {
    throw IoError(concat(path.string(), ": cannot read the ", to_string(format), " header: ", describe(e)));
  }

  const unsigned nd = io->GetNumberOfDimensions();
  if (nd < 1) throw IoError(concat(path.string(), ": the header describes an image without dimensions"));
  std::vector<std::uint64_t> sizes(nd);
  std::uint64_t values = 1;
  for (unsigned a = 0; a < nd; ++a) {
    sizes[a] = io->GetDimensions(a);
    if (sizes[a] == 0) throw IoError(concat(path.string(), ": dimension ", a, " has size 0"));
    if (sizes[a] > (std::uint64_t{1} << 50) / values) {
      throw IoError(concat(path.string(), ": the header's dimensions multiply to an impossible number of voxels"));
    }
    values *= sizes[a];
  }
  for (unsigned a = 3; a < nd; ++a) {
    if (sizes[a] > 1) {
      std::string shape;
      for (unsigned b = 0; b < nd; ++b) shape += concat(b ? " x " : "", sizes[b]);
      throw InvalidInput(concat(path.string(), ": is a ", nd, "-D image (", shape,
                                "); expected a 3-D volume (time series and other 4-D images are not supported)"));
    }
  }
  if (io->GetNumberOfComponents() != 1 || io->GetPixelType() != itk::IOPixelEnum::SCALAR) {
    throw InvalidInput(concat(path.string(), ": has ", io->GetNumberOfComponents(), " components per voxel (pixel type ",
                              itk::ImageIOBase::GetPixelTypeAsString(io->GetPixelType()),
                              "); expected one scalar (HU) per voxel"));
  }
  const std::size_t component_size = io->GetComponentSize();
  const std::optional<Component> component = component_of(io->GetComponentType(), component_size);
  if (!component) {
    throw InvalidInput(concat(path.string(), ": sample type ",
                              itk::ImageIOBase::GetComponentTypeAsString(io->GetComponentType()),
                              " is not supported; expected an integer or floating-point scalar"));
  }

  VolumeGeometry g;
  for (int a = 0; a < 3; ++a) {
    const bool present = static_cast<unsigned>(a) < nd;
    const std::uint64_t n = present ? sizes[static_cast<std::size_t>(a)] : 1;
    if (n > (1u << 20)) {
      throw IoError(concat(path.string(), ": dimension ", "xyz"[a], " is ", n, ", out of range (1 to 1048576)"));
    }
    g.dims[a] = static_cast<int>(n);
    g.spacing[a] = present ? io->GetSpacing(static_cast<unsigned>(a)) : 1.0;
    g.origin[a] = present ? io->GetOrigin(static_cast<unsigned>(a)) : 0.0;
    glm::dvec3 column(0.0);
    column[a] = 1.0;
    if (present) {
      const std::vector<double> d = io->GetDirection(static_cast<unsigned>(a));
      // "+ 0.0" turns ITK's -0 entries into 0 (they print as "-0" otherwise).
      for (int r = 0; r < 3; ++r) column[r] = (static_cast<std::size_t>(r) < d.size() ? d[static_cast<std::size_t>(r)] : 0.0) + 0.0;
    }
    g.direction[a] = column;
  }
  g.validate(path.string());  // zero, negative or non-finite spacing; NaN or singular directions
  if (!has_spacing) {
    warn(options, concat(path.string(), ": the NRRD header gives no spacings or space directions; assuming 1 mm"));
  }

  // 3. Size checks before allocating: memory, then the file against the header.
  const std::uint64_t count = g.voxel_count();
  std::uint64_t temp_bytes = component->type == SampleType::kFloat32 ? 0 : count * component_size;
  std::uint64_t disk_bytes = values * component_size;
  std::string disk_type = component->name;
  if (nifti) {
    // ITK reports float for rescaled NIfTI (scl_slope) and reads the on-disk type
    // into a buffer of its own first.
    disk_type = nifti->component_type;
    disk_bytes = nifti->voxels * nifti->bytes_per_voxel;
    if (nifti->voxels != values) {
      throw IoError(concat(path.string(), ": ITK reads ", values, " voxels where the header's dim[] gives ", nifti->voxels));
    }
    temp_bytes = 0;  // read_nifti_samples converts through a fixed buffer
  }
  check_memory(path, g.dims, count * sizeof(float) + temp_bytes, read_limit(options));
  check_data_size(layout, disk_bytes, values, path,
                  concat(g.dims.x, " x ", g.dims.y, " x ", g.dims.z, " ", disk_type, " voxels"));

  // 4. ITK reads the samples into our buffer (NIfTI: colonray, see read_nifti_samples
  //    for why).
  std::vector<float> samples(count);
  if (nifti) {
    read_nifti_samples(path, *nifti, samples);
    check_finite(samples, path, options);
    if (info) info->component_type = disk_type;
    return Volume(g, std::move(samples));
  }
  std::vector<unsigned char> raw;
  void* target = samples.data();
  if (component->type != SampleType::kFloat32) {
    raw.resize(count * component_size);
    target = raw.data();
  }
  itk::ImageIORegion region(nd);
  for (unsigned a = 0; a < nd; ++a) {
    region.SetIndex(a, 0);
    region.SetSize(a, static_cast<itk::SizeValueType>(sizes[a]));
  }
  try {
    io->SetIORegion(region);
    io->Read(target);
  } catch (const itk::ExceptionObject& e) {
    throw IoError(concat(path.string(), ": cannot read the samples: ", describe(e)));
  }
  if (component->type && *component->type != SampleType::kFloat32) {
    decode_samples(raw.data(), count, *component->type, 1.0, 0.0, samples.data());
  } else if (component->int64) {
    if (component->is_signed) {
      decode_int64<std::int64_t>(raw.data(), count, samples.data());
    } else {
      decode_int64<std::uint64_t>(raw.data(), count, samples.data());
    }
  }
  raw = {};
  check_finite(samples, path, options);
  if (info) info->component_type = disk_type;
  return Volume(g, std::move(samples));
}

void write_itk_volume(const Volume& volume, const fs::path& path, VolumeFormat format,
                      const VolumeWriteOptions& options) {
  const VolumeGeometry& g = volume.geometry();
  if (format == VolumeFormat::kNifti) {
    // NIfTI's qform holds a rotation (and a reflection through qfac) only; ITK would
    // silently orthogonalise anything else.
    const glm::dmat3 dtd = glm::transpose(g.direction) * g.direction;
    double worst = 0.0;
    for (int c = 0; c < 3; ++c) {
      for (int r = 0; r < 3; ++r) worst = std::max(worst, std::abs(dtd[c][r] - (c == r ? 1.0 : 0.0)));
    }
    if (worst > 1e-6) {
      throw InvalidInput(concat(path.string(), ": NIfTI needs an orthonormal direction matrix (rotation or reflection); "
                                "this one deviates by ", worst, "; write NRRD or MetaImage instead"));
    }
  }
  // Encode first: a sample that cannot be stored fails before any file exists.
  const std::vector<unsigned char> bytes = encode_samples(volume.samples(), options.type, path);

  StagingFolder staging(path);
  const std::string name = path.filename().string();
  itk::ImageIOBase::Pointer io = make_io(format);
  io->SetNumberOfDimensions(3);
  itk::ImageIORegion region(3);
  for (unsigned a = 0; a < 3; ++a) {
    const int i = static_cast<int>(a);
    io->SetDimensions(a, static_cast<itk::SizeValueType>(g.dims[i]));
    io->SetSpacing(a, g.spacing[i]);
    io->SetOrigin(a, g.origin[i]);
    io->SetDirection(a, std::vector<double>{g.direction[i][0], g.direction[i][1], g.direction[i][2]});
    region.SetIndex(a, 0);
    region.SetSize(a, static_cast<itk::SizeValueType>(g.dims[i]));
  }
  io->SetPixelType(itk::IOPixelEnum::SCALAR);
  io->SetComponentType(itk_component(options.type));
  io->SetNumberOfComponents(1);
  // NIfTI compresses by its file name (.nii.gz); the others by this flag.
  if (format != VolumeFormat::kNifti) io->SetUseCompression(options.compress);
  io->SetIORegion(region);
  io->SetFileName((staging.path() / name).string());
  try {
    io->Write(bytes.data());
  } catch (const itk::ExceptionObject& e) {
    throw IoError(concat(path.string(), ": cannot write: ", describe(e)));
  }

  // Whatever ITK wrote (the header and, for .mhd/.nhdr, the data file), data first.
  std::vector<std::string> names;
  for (const fs::directory_entry& entry : fs::directory_iterator(staging.path())) {
    const std::string file = entry.path().filename().string();
    if (file != name) names.push_back(file);
  }
  std::sort(names.begin(), names.end());
  names.push_back(name);
  const fs::path parent = path.parent_path().empty() ? fs::path(".") : path.parent_path();
  staging.commit(names, parent);
}

}  // namespace colonray::io_detail
