// The boundary between colonray_io and the OpenImageIO module (libcolonray_oiio.so).
// OpenImageIO brings about 250 shared libraries whose loading and relocation cost a
// process about 0.4 s of CPU (LIBS.md), so no colonray executable links it: the module
// is opened with dlopen the first time an image format other than 8-bit PNG, an image
// read, a plot or a legend needs it. Both sides are built together from one tree, so
// the table passes C++ types; errors cross it as values (Outcome), never as exceptions.
// Internal to src/io: the public API stays image_io.h, plot.h and legend_image.h.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <utility>
#include <vector>

#include "src/core/colormap.h"
#include "src/io/image_io.h"
#include "src/io/plot.h"

namespace colonray::oiio {

// Bump when the table or a request changes, so a stale module is refused.
inline constexpr int kApiVersion = 2;

struct Outcome {
  enum class Kind { kOk, kIoError, kInvalidInput, kInternalError };
  Kind kind = Kind::kOk;
  std::string message;
};

// Pixels interleaved, row 0 at the top; the format follows the path's extension.
struct WriteRequest {
  std::filesystem::path path;  // where the file goes (the caller makes it atomic)
  int width = 0;
  int height = 0;
  int channels = 0;
  bool float_pixels = false;   // float32 samples, else uint8
  const void* pixels = nullptr;
  std::vector<std::string> channel_names;  // empty: the format's defaults
  std::vector<std::pair<std::string, std::string>> string_attributes;
  std::vector<std::pair<std::string, int>> int_attributes;
};

// read_image's request: the file, the OpenImageIO format its extension names (only that
// reader is tried) and the most bytes reading may need (checked from the header).
struct ReadRequest {
  std::filesystem::path path;
  const char* format = nullptr;
  std::uint64_t max_bytes = 0;
};

struct Api {
  int version = kApiVersion;
  Outcome (*write)(const WriteRequest& request) = nullptr;
  // In memory, for a format named like an extension ("jpg"); `request.path` is ignored.
  Outcome (*encode)(const char* format, const WriteRequest& request, std::string& bytes) = nullptr;
  Outcome (*read)(const ReadRequest& request, Image& image) = nullptr;
  Outcome (*write_plot)(const std::filesystem::path& path, const PlotSpec& spec) = nullptr;
  Outcome (*write_legend)(const std::filesystem::path& path, const LegendImage& legend,
                          const std::string& title) = nullptr;
};

// The module's one exported symbol.
inline constexpr const char* kApiSymbol = "colonray_oiio_api";
using ApiFunction = const Api* (*)();

// The loaded module's table (opened once per process). Throws IoError naming the
// places searched if the module cannot be opened or is of another version.
const Api& api();

// Turns an Outcome that is not kOk into the matching colonray exception.
void rethrow(const Outcome& outcome);

}  // namespace colonray::oiio
