# One test executable per unit under test, one ctest entry per executable (start-up
# of executables that link OpenImageIO dominates per-case entries; see shared/LIBS.md).
#
# colonray_add_test(<name> SOURCES <files...> LIBS <targets...>)
function(colonray_add_test name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} GTest::gtest_main GTest::gmock colonray_build_flags)
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR})
  add_test(NAME ${name} COMMAND ${name} --gtest_brief=1)
  set_tests_properties(${name} PROPERTIES TIMEOUT 900
    ENVIRONMENT "COLONRAY_SOURCE_DIR=${PROJECT_SOURCE_DIR};COLONRAY_BINARY=$<TARGET_FILE:colonray>")
endfunction()

colonray_add_test(test_volume SOURCES test_volume.cpp LIBS colonray_core)
colonray_add_test(test_gaussian_smooth SOURCES test_gaussian_smooth.cpp LIBS colonray_features)

# --- lead: io, scene, pipeline, cli ---
colonray_add_test(test_volume_io SOURCES test_volume_io.cpp LIBS colonray_io)
colonray_add_test(test_image_io SOURCES test_image_io.cpp LIBS colonray_io)
