// The page's files (src/viewer/www/), compiled into the program so `colonray view`
// needs no install tree and loads nothing from elsewhere.
#pragma once

#include <string_view>

namespace colonray::viewer {

struct EmbeddedFile {
  std::string_view name;          // "index.html"
  std::string_view content_type;
  std::string_view content;
};

// The file of that name, or null.
const EmbeddedFile* find_embedded_file(std::string_view name);

}  // namespace colonray::viewer
