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
# Position-independent: the OpenImageIO module (src/io) links it into a shared object.
set_target_properties(colonray_core PROPERTIES POSITION_INDEPENDENT_CODE ON)
