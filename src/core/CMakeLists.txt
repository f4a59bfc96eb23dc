colonray_add_library(colonray_core SOURCES
  atomic_file.cpp
  colormap.cpp
  errors.cpp
  gaussian.cpp
  hash.cpp
  memory_limit.cpp
  parallel.cpp
  progress.cpp
  user_cache.cpp
  volume.cpp
)
target_link_libraries(colonray_core PUBLIC glm::glm TBB::tbb Threads::Threads)
