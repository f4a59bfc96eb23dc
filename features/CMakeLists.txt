colonray_add_library(colonray_features SOURCES
  gaussian_smooth.cpp
)
target_link_libraries(colonray_features PUBLIC colonray_core)
