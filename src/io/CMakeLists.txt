colonray_add_library(colonray_io SOURCES
  candidates_json.cpp
  centerline_json.cpp
  evaluation_json.cpp
  image_io.cpp
  plot.cpp
  legend_image.cpp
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
  PRIVATE OpenImageIO::OpenImageIO ${ITK_LIBRARIES} gdcmMSFF ZLIB::ZLIB)
