// Where colonray keeps what it can recompute: the user's cache folder.
#pragma once

#include <filesystem>

namespace colonray {

// $XDG_CACHE_HOME/colonray, else $HOME/.cache/colonray; empty when neither variable is
// set (callers then cache nothing). The test suite points XDG_CACHE_HOME at the build
// tree, so tests never write to the real cache.
std::filesystem::path user_cache_dir();

}  // namespace colonray
