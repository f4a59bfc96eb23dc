cmake_minimum_required(VERSION 3.25)
# C is enabled because ITK 5.2's HDF5 lookup compiles a C probe (see shared/LIBS.md).
project(colonray VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(COLONRAY_STRICT "Treat warnings as errors (CI turns this on)" OFF)
option(COLONRAY_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(COLONRAY_BUILD_TESTS "Build the GoogleTest suite" ON)
option(COLONRAY_BUILD_BENCH "Build the Google Benchmark programs" ON)
option(COLONRAY_BUILD_PYTHON "Build the Python module colonray (src/python; docs/python.md)" ON)
option(COLONRAY_BUILD_FUZZ "Build the libFuzzer targets (clang; scripts/fuzz configures build-fuzz/)" OFF)

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_CXX_COMPILER_LAUNCHER "${CCACHE_PROGRAM}")
endif()

# The Python module is a shared library that links the static colonray libraries, so
# they are compiled position-independent (-fPIC; Debian's default -fPIE cannot go into
# a shared object). Under the sanitizers the module is not built: docs/python.md says why.
if(COLONRAY_BUILD_PYTHON AND COLONRAY_SANITIZE)
  message(STATUS "colonray: the Python module is not built with COLONRAY_SANITIZE (docs/python.md)")
  set(COLONRAY_BUILD_PYTHON OFF)
endif()
if(COLONRAY_BUILD_PYTHON)
  set(CMAKE_POSITION_INDEPENDENT_CODE ON)
endif()

include(cmake/Dependencies.cmake)
include(cmake/BuildOptions.cmake)

add_subdirectory(src/core)
add_subdirectory(features)
add_subdirectory(meshing)
add_subdirectory(src/phantom)
add_subdirectory(render)
add_subdirectory(src/io)
add_subdirectory(src/prefilter)
add_subdirectory(src/scene)
add_subdirectory(src/pipeline)
add_subdirectory(src/viewer)  # issue 19
add_subdirectory(src/app)
if(COLONRAY_BUILD_PYTHON)
  add_subdirectory(src/python)
endif()

if(COLONRAY_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(COLONRAY_BUILD_BENCH)
  add_subdirectory(bench)
endif()
if(COLONRAY_BUILD_FUZZ)
  add_subdirectory(tests/fuzz)
endif()
