colonray_add_library(colonray_io SOURCES
  image_io.cpp
  volume_io.cpp
)
target_link_libraries(colonray_io PUBLIC colonray_core colonray_render nlohmann_json::nlohmann_json
  PRIVATE OpenImageIO::OpenImageIO)
