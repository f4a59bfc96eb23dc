#include "src/core/atomic_file.h"

#include <unistd.h>

#include <atomic>
#include <system_error>

#include "src/core/errors.h"

namespace colonray {

namespace fs = std::filesystem;

AtomicOutput::AtomicOutput(fs::path target) : target_(std::move(target)) {
  static std::atomic<unsigned> counter{0};
  const fs::path parent = target_.parent_path();
  if (!parent.empty()) {
    std::error_code ec;
    fs::create_directories(parent, ec);
    if (ec) {
      throw IoError(concat(target_.string(), ": cannot create folder ", parent.string(), ": ",
                           ec.message()));
    }
  }
  temp_ = parent / concat(".", target_.stem().string(), ".partial-", ::getpid(), "-",
                          counter.fetch_add(1), target_.extension().string());
}

AtomicOutput::~AtomicOutput() {
  if (!committed_) {
    std::error_code ec;
    fs::remove(temp_, ec);  // best effort: nothing to report from a destructor
  }
}

void AtomicOutput::commit() {
  std::error_code ec;
  if (!fs::exists(temp_, ec)) {
    throw IoError(concat(target_.string(), ": nothing was written"));
  }
  fs::rename(temp_, target_, ec);
  if (ec) {
    throw IoError(concat(target_.string(), ": cannot move the finished file into place: ",
                         ec.message()));
  }
  committed_ = true;
}

}  // namespace colonray
