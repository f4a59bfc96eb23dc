colonray_add_library(colonray_io SOURCES
  candidates_json.cpp
  centerline_json.cpp
  evaluation_json.cpp
  image_io.cpp
  png_encoder.cpp
  oiio_loader.cpp
  plot_ticks.cpp
  volume_io.cpp
  volume_headers.cpp
  volume_io_itk.cpp
  dicom_elements.cpp
  dicom_series.cpp
  dicom_writer.cpp
)
find_package(ZLIB REQUIRED)
# ITK and GDCM stay PRIVATE: no ITK or GDCM type appears in a colonray header. The ITK
# IO objects are created directly by extension in volume_io_itk.cpp, so neither
# ITK_USE_FILE nor its IO factory registration is needed. GDCM (gdcmMSFF) comes with
# ITK's GDCM module; dicom_series.cpp uses it directly for per-file DICOM checks.
target_link_libraries(colonray_io PUBLIC colonray_core colonray_features nlohmann_json::nlohmann_json
  PRIVATE ${ITK_LIBRARIES} gdcmMSFF ZLIB::ZLIB ${CMAKE_DL_LIBS})

# OpenImageIO lives in a module opened with dlopen on first use (oiio_module.h): linked
# into an executable it costs every process about 0.4 s of CPU to load. It goes to
# <build>/lib; installed, it sits beside the Python extension (src/python).
add_library(colonray_oiio MODULE oiio_module.cpp plot.cpp plot_ticks.cpp legend_image.cpp)
target_link_libraries(colonray_oiio PRIVATE colonray_core OpenImageIO::OpenImageIO colonray_build_flags
  # Its copy of colonray_core binds to itself, never to a same-named symbol of the host.
  -Wl,-Bsymbolic -Wl,--exclude-libs,ALL)
target_include_directories(colonray_oiio PRIVATE ${PROJECT_SOURCE_DIR})
set_target_properties(colonray_oiio PROPERTIES
  OUTPUT_NAME colonray_oiio
  PREFIX lib
  CXX_VISIBILITY_PRESET hidden
  VISIBILITY_INLINES_HIDDEN ON
  LIBRARY_OUTPUT_DIRECTORY "${PROJECT_BINARY_DIR}/lib")
target_compile_definitions(colonray_io PRIVATE
  COLONRAY_OIIO_MODULE_BUILD_PATH="${PROJECT_BINARY_DIR}/lib/libcolonray_oiio.so")
add_dependencies(colonray_io colonray_oiio)
