colonray_add_library(colonray_phantom SOURCES
  phantom.cpp
)
target_link_libraries(colonray_phantom PUBLIC colonray_core nlohmann_json::nlohmann_json)
