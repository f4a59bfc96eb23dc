colonray_add_library(colonray_render SOURCES
  camera.cpp
  film.cpp
)
target_link_libraries(colonray_render PUBLIC colonray_meshing colonray_features embree)
