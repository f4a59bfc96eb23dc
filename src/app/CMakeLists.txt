add_executable(colonray main.cpp commands.cpp navigation_commands.cpp lesion_commands.cpp compare_commands.cpp
  view_command.cpp
  study_command.cpp)
target_link_libraries(colonray PRIVATE colonray_pipeline colonray_viewer colonray_study CLI11::CLI11 colonray_build_flags)
target_include_directories(colonray PRIVATE ${PROJECT_SOURCE_DIR})
