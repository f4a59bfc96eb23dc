# Warnings and sanitizers as interface targets, linked PRIVATE by every colonray target.

add_library(colonray_warnings INTERFACE)
target_compile_options(colonray_warnings INTERFACE
  -Wall -Wextra -Wpedantic -Wshadow -Wnon-virtual-dtor -Wcast-align -Woverloaded-virtual
  -Wformat=2 -Wimplicit-fallthrough
  $<$<BOOL:${COLONRAY_STRICT}>:-Werror>)

add_library(colonray_sanitizers INTERFACE)
if(COLONRAY_SANITIZE)
  # GCC's maybe-uninitialized analysis gives false positives inside OpenMesh and the
  # standard library once the sanitizers instrument the code; it stays on in normal builds.
  target_compile_options(colonray_sanitizers INTERFACE
    -fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined
    $<$<CXX_COMPILER_ID:GNU>:-Wno-maybe-uninitialized>)
  target_link_options(colonray_sanitizers INTERFACE -fsanitize=address,undefined)
endif()
if(COLONRAY_BUILD_FUZZ)
  # Coverage instrumentation for libFuzzer in every colonray source the targets link;
  # the fuzz executables link the fuzzer runtime themselves (tests/fuzz/CMakeLists.txt).
  target_compile_options(colonray_sanitizers INTERFACE -fsanitize=fuzzer-no-link)
endif()

# Everything colonray compiles links these two.
add_library(colonray_build_flags INTERFACE)
target_link_libraries(colonray_build_flags INTERFACE colonray_warnings colonray_sanitizers)

# colonray_add_library(name SOURCES ... ) : a static library with the project's flags.
function(colonray_add_library name)
  cmake_parse_arguments(ARG "" "" "SOURCES" ${ARGN})
  add_library(${name} STATIC ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE colonray_build_flags)
  target_include_directories(${name} PUBLIC ${PROJECT_SOURCE_DIR})
endfunction()
