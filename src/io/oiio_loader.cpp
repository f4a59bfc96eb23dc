// Opens libcolonray_oiio.so on first use (oiio_module.h says why it is not linked) and
// forwards the OpenImageIO-backed functions of plot.h and legend_image.h to it.
#include <dlfcn.h>

#include <mutex>

#include "src/core/errors.h"
#include "src/io/legend_image.h"
#include "src/io/oiio_module.h"
#include "src/io/plot.h"

#ifndef COLONRAY_OIIO_MODULE_BUILD_PATH
#error "COLONRAY_OIIO_MODULE_BUILD_PATH must name the module in the build tree"
#endif

namespace colonray::oiio {

namespace {

constexpr const char* kModuleName = "libcolonray_oiio.so";

// The folder of the executable or shared object this code is linked into: an installed
// module sits beside it (the Python package installs it beside its extension).
std::filesystem::path own_folder() {
  Dl_info info{};
  if (dladdr(reinterpret_cast<void*>(&own_folder), &info) == 0 || info.dli_fname == nullptr) return {};
  std::error_code ec;
  const std::filesystem::path self = std::filesystem::canonical(info.dli_fname, ec);
  return ec ? std::filesystem::path() : self.parent_path();
}

const Api* load(std::string& failures) {
  std::vector<std::filesystem::path> candidates;
  if (const std::filesystem::path folder = own_folder(); !folder.empty()) candidates.push_back(folder / kModuleName);
  candidates.emplace_back(COLONRAY_OIIO_MODULE_BUILD_PATH);
  for (const std::filesystem::path& candidate : candidates) {
    std::error_code ec;
    if (!std::filesystem::exists(candidate, ec)) {
      failures += concat("\n  ", candidate.string(), ": not found");
      continue;
    }
    // Never closed: the table's functions live in the module for the rest of the process.
    void* handle = dlopen(candidate.c_str(), RTLD_NOW | RTLD_LOCAL);
    if (!handle) {
      const char* why = dlerror();
      failures += concat("\n  ", candidate.string(), ": ", why ? why : "dlopen failed");
      continue;
    }
    auto entry = reinterpret_cast<ApiFunction>(dlsym(handle, kApiSymbol));
    const Api* table = entry ? entry() : nullptr;
    if (!table || table->version != kApiVersion) {
      failures += concat("\n  ", candidate.string(), ": not a colonray OpenImageIO module of API version ",
                         kApiVersion, " (rebuild it with this colonray)");
      continue;
    }
    return table;
  }
  return nullptr;
}

}  // namespace

const Api& api() {
  static std::once_flag once;
  static const Api* table = nullptr;
  static std::string failures;
  std::call_once(once, [] { table = load(failures); });
  if (!table) {
    throw IoError(concat("cannot load ", kModuleName,
                         " (OpenImageIO: image formats other than 8-bit PNG, image reading, plots, legends):",
                         failures));
  }
  return *table;
}

void rethrow(const Outcome& outcome) {
  switch (outcome.kind) {
    case Outcome::Kind::kOk: return;
    case Outcome::Kind::kIoError: throw IoError(outcome.message);
    case Outcome::Kind::kInvalidInput: throw InvalidInput(outcome.message);
    case Outcome::Kind::kInternalError: throw InternalError(outcome.message);
  }
  throw InternalError(concat("unknown outcome from the OpenImageIO module: ", outcome.message));
}

}  // namespace colonray::oiio

namespace colonray {

void write_plot(const std::filesystem::path& path, const PlotSpec& spec) {
  oiio::rethrow(oiio::api().write_plot(path, spec));
}

void write_legend_png(const std::filesystem::path& path, const LegendImage& legend, const std::string& title) {
  oiio::rethrow(oiio::api().write_legend(path, legend, title));
}

}  // namespace colonray
