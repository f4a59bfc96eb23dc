add_executable(colonray main.cpp)
target_link_libraries(colonray PRIVATE colonray_pipeline CLI11::CLI11 colonray_build_flags)
