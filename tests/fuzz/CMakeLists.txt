# libFuzzer targets, one per parser of untrusted bytes (docs/fuzzing.md). scripts/fuzz
# configures this in build-fuzz/ with clang, AddressSanitizer and UBSan
# (COLONRAY_SANITIZE) and builds only the targets below: each links the few colonray
# sources its parser needs, compiled here with coverage instrumentation, rather than
# the project's libraries (whose dependencies reach Embree, CGAL and the renderer).
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "COLONRAY_BUILD_FUZZ needs clang with libFuzzer: configure with "
                      "-DCMAKE_CXX_COMPILER=clang++-14 (scripts/fuzz does)")
endif()
if(NOT COLONRAY_SANITIZE)
  message(FATAL_ERROR "COLONRAY_BUILD_FUZZ needs COLONRAY_SANITIZE=ON: findings are sanitizer reports")
endif()

# Function sections, so that the linker's --gc-sections drops what no parser reaches.
add_library(colonray_fuzz_sections INTERFACE)
target_compile_options(colonray_fuzz_sections INTERFACE -ffunction-sections -fdata-sections)
target_link_options(colonray_fuzz_sections INTERFACE -Wl,--gc-sections)
target_link_libraries(colonray_build_flags INTERFACE colonray_fuzz_sections)

# The parsers, as their own libraries (sources of src/, features/, listed explicitly).
colonray_add_library(colonray_fuzz_core SOURCES
  ${PROJECT_SOURCE_DIR}/src/core/atomic_file.cpp
  ${PROJECT_SOURCE_DIR}/src/core/colormap.cpp
  ${PROJECT_SOURCE_DIR}/src/core/hash.cpp
  ${PROJECT_SOURCE_DIR}/src/core/gaussian.cpp
  ${PROJECT_SOURCE_DIR}/src/core/memory_limit.cpp
  ${PROJECT_SOURCE_DIR}/src/core/parallel.cpp
  ${PROJECT_SOURCE_DIR}/src/core/progress.cpp
  ${PROJECT_SOURCE_DIR}/src/core/volume.cpp
)
target_link_libraries(colonray_fuzz_core PUBLIC glm::glm TBB::tbb Threads::Threads)

# Debian's ITK 5.2 generated its compiler detection header for GCC only: under clang it
# stops with "Unsupported compiler". A copy that declares every C++ feature ITK asks
# about (all present in clang 14 at C++20) is included first, so that ITK's own header
# is skipped by its include guard.
find_file(COLONRAY_ITK_DETECTION itk_compiler_detection.h PATHS ${ITK_INCLUDE_DIRS} NO_DEFAULT_PATH REQUIRED)
get_filename_component(itk_include_dir ${COLONRAY_ITK_DETECTION} DIRECTORY)
file(READ ${COLONRAY_ITK_DETECTION} itk_detection)
file(STRINGS ${itk_include_dir}/compilers/ITK_COMPILER_INFO_GNU_CXX.h itk_features REGEX "define ITK_COMPILER_CXX_[A-Z_]+ 1")
list(TRANSFORM itk_features STRIP)
list(REMOVE_DUPLICATES itk_features)
list(JOIN itk_features "\n" itk_features)
string(REGEX REPLACE "#  if ITK_COMPILER_IS_GNU[^#]*#    include \"compilers/ITK_COMPILER_INFO_GNU_CXX.h\"[^#]*#  else[^#]*#    error Unsupported compiler[^#]*#  endif"
       "${itk_features}" itk_detection "${itk_detection}")
if(itk_detection MATCHES "Unsupported compiler\n")
  message(FATAL_ERROR "could not adapt ${COLONRAY_ITK_DETECTION} for clang")
endif()
set(itk_clang_header ${CMAKE_CURRENT_BINARY_DIR}/itk_clang/itk_compiler_detection.h)
file(WRITE ${itk_clang_header} "${itk_detection}")
set_source_files_properties(${PROJECT_SOURCE_DIR}/src/io/volume_io_itk.cpp PROPERTIES
  COMPILE_OPTIONS "-include;${itk_clang_header}")

find_package(ZLIB REQUIRED)
colonray_add_library(colonray_fuzz_io SOURCES
  ${PROJECT_SOURCE_DIR}/src/io/volume_io.cpp
  ${PROJECT_SOURCE_DIR}/src/io/volume_headers.cpp
  ${PROJECT_SOURCE_DIR}/src/io/volume_io_itk.cpp
  ${PROJECT_SOURCE_DIR}/src/io/dicom_elements.cpp
  ${PROJECT_SOURCE_DIR}/src/io/dicom_series.cpp
  ${PROJECT_SOURCE_DIR}/src/io/dicom_writer.cpp
)
target_link_libraries(colonray_fuzz_io PUBLIC colonray_fuzz_core nlohmann_json::nlohmann_json
  PRIVATE ${ITK_LIBRARIES} gdcmMSFF ZLIB::ZLIB)

# The scene reader and the JSON readers, with what their files call: the JSON readers
# (src/io) use the types of the algorithms that write those files, and the scene reader calls the
# parameter checks of the renderer's stages. Function sections and --gc-sections keep
# the executables small; the sources are the link closure of the readers' files.
colonray_add_library(colonray_fuzz_parsers SOURCES
  ${PROJECT_SOURCE_DIR}/src/scene/scene.cpp
  ${PROJECT_SOURCE_DIR}/src/scene/table_reader.cpp
  ${PROJECT_SOURCE_DIR}/src/scene/lesion_scene.cpp
  ${PROJECT_SOURCE_DIR}/src/scene/lighting_scene.cpp
  ${PROJECT_SOURCE_DIR}/src/scene/behind_wall_scene.cpp
  ${PROJECT_BINARY_DIR}/src/scene/default_scene.cpp
  ${PROJECT_SOURCE_DIR}/render/ambient_occlusion.cpp
  ${PROJECT_SOURCE_DIR}/render/behind_wall.cpp
  ${PROJECT_SOURCE_DIR}/render/cubic_roots.cpp
  ${PROJECT_SOURCE_DIR}/render/embree_device.cpp
  ${PROJECT_SOURCE_DIR}/render/lights.cpp
  ${PROJECT_SOURCE_DIR}/render/phong_shader.cpp
  ${PROJECT_SOURCE_DIR}/render/polyline_nearest.cpp
  ${PROJECT_SOURCE_DIR}/features/candidates.cpp
  ${PROJECT_SOURCE_DIR}/features/centerline.cpp
  ${PROJECT_SOURCE_DIR}/features/lumen_graph.cpp
  ${PROJECT_SOURCE_DIR}/features/evaluation.cpp
  ${PROJECT_SOURCE_DIR}/features/connected_components.cpp
  ${PROJECT_SOURCE_DIR}/features/contrast_clusters.cpp
  ${PROJECT_SOURCE_DIR}/features/dilation.cpp
  ${PROJECT_SOURCE_DIR}/features/distance_transform.cpp
  ${PROJECT_SOURCE_DIR}/features/lumen_mask.cpp
  ${PROJECT_SOURCE_DIR}/features/masked_filter.cpp
  ${PROJECT_SOURCE_DIR}/features/wall_masks.cpp
  ${PROJECT_SOURCE_DIR}/meshing/marching_cubes.cpp
  ${PROJECT_SOURCE_DIR}/meshing/surface_mesh.cpp
  ${PROJECT_SOURCE_DIR}/src/io/candidates_json.cpp
  ${PROJECT_SOURCE_DIR}/src/io/centerline_json.cpp
  ${PROJECT_SOURCE_DIR}/src/io/evaluation_json.cpp
  ${PROJECT_SOURCE_DIR}/src/phantom/phantom_truth.cpp
  ${PROJECT_SOURCE_DIR}/src/phantom/phantom_params.cpp
)
target_link_libraries(colonray_fuzz_parsers PUBLIC colonray_fuzz_core nlohmann_json::nlohmann_json
  OpenMeshCore OpenMeshTools embree PRIVATE tomlplusplus::tomlplusplus)

# The mesh reader (its PLY checks, then OpenMesh) and the image reader (OpenImageIO).
colonray_add_library(colonray_fuzz_mesh_image SOURCES
  ${PROJECT_SOURCE_DIR}/meshing/mesh_export.cpp
  ${PROJECT_SOURCE_DIR}/meshing/ply_check.cpp
  ${PROJECT_SOURCE_DIR}/meshing/vtp_writer.cpp
  ${PROJECT_SOURCE_DIR}/src/io/image_io.cpp
)
target_link_libraries(colonray_fuzz_mesh_image PUBLIC colonray_fuzz_parsers OpenImageIO::OpenImageIO ZLIB::ZLIB)

colonray_add_library(colonray_fuzz_input SOURCES fuzz_input.cpp)
# The volume targets' functions, compiled once for their five executables.
colonray_add_library(colonray_fuzz_volume_targets SOURCES volume_targets.cpp)
target_link_libraries(colonray_fuzz_volume_targets PUBLIC colonray_fuzz_input colonray_fuzz_io)

# fuzz_<name>: one libFuzzer executable per target function of fuzz_input.h.
add_custom_target(colonray_fuzz)
function(colonray_add_fuzz_target name)
  add_executable(fuzz_${name} fuzz_main.cpp ${ARGN})
  target_compile_definitions(fuzz_${name} PRIVATE COLONRAY_FUZZ_TARGET=${name})
  target_link_libraries(fuzz_${name} PRIVATE colonray_fuzz_input colonray_build_flags)
  target_include_directories(fuzz_${name} PRIVATE ${PROJECT_SOURCE_DIR})
  target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer)
  add_dependencies(colonray_fuzz fuzz_${name})
endfunction()

foreach(target nifti nrrd metaimage raw dicom)
  colonray_add_fuzz_target(${target})
  target_link_libraries(fuzz_${target} PRIVATE colonray_fuzz_volume_targets)
endforeach()
foreach(target scene candidates truth centerline)
  colonray_add_fuzz_target(${target} ${target}_target.cpp)
  target_link_libraries(fuzz_${target} PRIVATE colonray_fuzz_parsers)
endforeach()
colonray_add_library(colonray_fuzz_mesh_image_targets SOURCES mesh_image_targets.cpp)
target_link_libraries(colonray_fuzz_mesh_image_targets PUBLIC colonray_fuzz_input colonray_fuzz_mesh_image)
foreach(target mesh png exr)
  colonray_add_fuzz_target(${target})
  target_link_libraries(fuzz_${target} PRIVATE colonray_fuzz_mesh_image_targets)
endforeach()

# The seed corpora from colonray's own writers.
add_executable(fuzz_seeds fuzz_seeds.cpp)
target_link_libraries(fuzz_seeds PRIVATE colonray_fuzz_io colonray_fuzz_parsers colonray_fuzz_mesh_image
  colonray_build_flags)
target_include_directories(fuzz_seeds PRIVATE ${PROJECT_SOURCE_DIR})
target_link_options(fuzz_seeds PRIVATE -fsanitize=address,undefined)
add_dependencies(colonray_fuzz fuzz_seeds)
