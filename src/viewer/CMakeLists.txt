# The viewer (`colonray view`): an HTTP server (cpp-httplib) over one
# pipeline session, and its page, compiled in (docs/viewer.md).
find_package(PkgConfig REQUIRED)
pkg_check_modules(CPP_HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)

set(viewer_inputs
  ${PROJECT_SOURCE_DIR}/docs/scene-reference.md
  ${CMAKE_CURRENT_SOURCE_DIR}/www/index.html
  ${CMAKE_CURRENT_SOURCE_DIR}/www/viewer.js
  ${CMAKE_CURRENT_SOURCE_DIR}/www/viewer.css)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${viewer_inputs})
file(READ ${PROJECT_SOURCE_DIR}/docs/scene-reference.md COLONRAY_SCENE_REFERENCE)
file(READ www/index.html COLONRAY_WWW_INDEX)
file(READ www/viewer.js COLONRAY_WWW_JS)
file(READ www/viewer.css COLONRAY_WWW_CSS)
configure_file(embedded_files.cpp.in ${CMAKE_CURRENT_BINARY_DIR}/embedded_files.cpp @ONLY)

colonray_add_library(colonray_viewer SOURCES
  view_session.cpp
  view_server.cpp
  frame_png.cpp
  ${CMAKE_CURRENT_BINARY_DIR}/embedded_files.cpp
)
target_link_libraries(colonray_viewer PUBLIC colonray_pipeline nlohmann_json::nlohmann_json
  PRIVATE PkgConfig::CPP_HTTPLIB TBB::tbb)
