# Volume pre-filters that use ITK's image filters. ITK stays PRIVATE, as in src/io: no
# ITK type appears in a colonray header, and features/ and render/ never link it.
colonray_add_library(colonray_prefilter SOURCES
  anisotropic_diffusion.cpp
)
target_link_libraries(colonray_prefilter PUBLIC colonray_core PRIVATE ${ITK_LIBRARIES})
