# What the phantom's samples depend on: a change to any of these files changes the
# generator hash, so cached phantoms of an older generator are never read.
set(COLONRAY_PHANTOM_GENERATOR_SOURCES
  ${CMAKE_CURRENT_SOURCE_DIR}/anatomy_truth.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/centerline_curve.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/centerline_curve.h
  ${CMAKE_CURRENT_SOURCE_DIR}/phantom.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/phantom_anatomy.h
  ${CMAKE_CURRENT_SOURCE_DIR}/phantom_field.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/phantom_layout.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/phantom_params.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/phantom_params.h
  ${CMAKE_CURRENT_SOURCE_DIR}/phantom_shapes.h
  ${CMAKE_CURRENT_SOURCE_DIR}/tube_index.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/tube_index.h
  ${PROJECT_SOURCE_DIR}/src/core/geometry.h
  ${PROJECT_SOURCE_DIR}/src/core/random.h
  ${PROJECT_SOURCE_DIR}/src/core/volume.cpp
)
string(REPLACE ";" "|" generator_inputs "${COLONRAY_PHANTOM_GENERATOR_SOURCES}")
set(generator_hash_header ${CMAKE_CURRENT_BINARY_DIR}/generated/phantom_generator_hash.h)
add_custom_command(
  OUTPUT ${generator_hash_header}
  COMMAND ${CMAKE_COMMAND} -DOUTPUT=${generator_hash_header} -DNAME=kPhantomGeneratorHash
    "-DINPUTS=${generator_inputs}" -P ${PROJECT_SOURCE_DIR}/cmake/HashSources.cmake
  DEPENDS ${COLONRAY_PHANTOM_GENERATOR_SOURCES} ${PROJECT_SOURCE_DIR}/cmake/HashSources.cmake
  COMMENT "Hashing the phantom generator's sources"
  VERBATIM)

colonray_add_library(colonray_phantom SOURCES
  anatomy_truth.cpp
  centerline_curve.cpp
  phantom.cpp
  phantom_cache.cpp
  phantom_field.cpp
  phantom_layout.cpp
  phantom_params.cpp
  phantom_truth.cpp
  tube_index.cpp
  ${generator_hash_header}
)
target_include_directories(colonray_phantom PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/generated)
target_link_libraries(colonray_phantom PUBLIC colonray_core nlohmann_json::nlohmann_json)
