# The study runner (docs/studies.md): manifest, plan, one-task runner, local and
# Slurm back ends behind one interface, and the merge into results.csv and report.html.
colonray_add_library(colonray_study SOURCES
  manifest.cpp
  task_id.cpp
  task_scene.cpp
  plan.cpp
  process.cpp
  figures.cpp
  task_runner.cpp
  local_backend.cpp
  slurm_backend.cpp
  svg_plot.cpp
  collect.cpp
)
target_link_libraries(colonray_study PUBLIC colonray_scene colonray_features colonray_io nlohmann_json::nlohmann_json
  PRIVATE tomlplusplus::tomlplusplus)
