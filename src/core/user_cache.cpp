#include "src/core/user_cache.h"

#include <cstdlib>

namespace colonray {

std::filesystem::path user_cache_dir() {
  if (const char* xdg = std::getenv("XDG_CACHE_HOME"); xdg && *xdg) return std::filesystem::path(xdg) / "colonray";
  if (const char* home = std::getenv("HOME"); home && *home) return std::filesystem::path(home) / ".cache" / "colonray";
  return {};
}

}  // namespace colonray
