colonray_add_library(colonray_core SOURCES
  atomic_file.cpp
  errors.cpp
  parallel.cpp
  progress.cpp
  volume.cpp
)
target_link_libraries(colonray_core PUBLIC glm::glm TBB::tbb Threads::Threads)
