colonray_add_library(colonray_phantom SOURCES
  centerline_curve.cpp
  phantom.cpp
  phantom_anatomy.cpp
  phantom_params.cpp
  phantom_truth.cpp
  tube_index.cpp
)
target_link_libraries(colonray_phantom PUBLIC colonray_core nlohmann_json::nlohmann_json)
