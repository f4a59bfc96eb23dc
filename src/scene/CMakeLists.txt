colonray_add_library(colonray_scene SOURCES
  scene.cpp
)
target_link_libraries(colonray_scene PUBLIC colonray_core colonray_phantom colonray_render
  PRIVATE tomlplusplus::tomlplusplus)
