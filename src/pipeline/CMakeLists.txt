colonray_add_library(colonray_pipeline SOURCES
  pipeline.cpp
  lighting_stage.cpp
  stage_cache.cpp
  stage_key.cpp
  compare.cpp
  compare_report.cpp
  experiment.cpp           # converged references, grids, Pareto
  reference_cache.cpp
  behind_wall_shading.cpp
)
target_link_libraries(colonray_pipeline PUBLIC colonray_scene colonray_io colonray_prefilter colonray_phantom
  colonray_meshing colonray_render colonray_features)
