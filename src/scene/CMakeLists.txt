# The built-in default scene is scenes/default.toml compiled in, so `colonray render`
# works from any folder and the file and the built-in scene never diverge.
set(default_scene_toml ${PROJECT_SOURCE_DIR}/scenes/default.toml)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${default_scene_toml})
file(READ ${default_scene_toml} COLONRAY_DEFAULT_SCENE)
configure_file(default_scene.cpp.in ${CMAKE_CURRENT_BINARY_DIR}/default_scene.cpp @ONLY)

colonray_add_library(colonray_scene SOURCES
  scene.cpp
  table_reader.cpp
  lesion_scene.cpp
  lighting_scene.cpp
  behind_wall_scene.cpp
  scene_text.cpp
  ${CMAKE_CURRENT_BINARY_DIR}/default_scene.cpp
)
target_link_libraries(colonray_scene PUBLIC colonray_core colonray_phantom colonray_render
  PRIVATE tomlplusplus::tomlplusplus)
