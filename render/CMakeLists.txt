colonray_add_library(colonray_render SOURCES
  camera.cpp
  embree_device.cpp
  film.cpp
  image_metrics.cpp
  integrator.cpp
  lights.cpp
  mesh_tracer.cpp
  phong_shader.cpp
  # implicit iso-surface caster (implicit task)
  cubic_roots.cpp
  implicit_tracer.cpp
  minmax_bricks.cpp
  # navigation: camera path, unfolded cube, flattened wall (navigation task, issue 5)
  camera_path.cpp
  flattened_wall_camera.cpp
  unfolded_cube_camera.cpp
  # curvature colour maps and shader (curvature task, issue 7)
  curvature_shader.cpp
  # lesion colouring: dilation and contrast (lesion task, issue 8)
  lesion_shader.cpp
  # lighting models, shadows, ambient occlusion (lighting task, issue 6)
  ambient_occlusion.cpp
  ao_bake.cpp
  polyline_nearest.cpp
  # behind the wall and candidate visualization (wall task, issue 9)
  behind_wall.cpp
  candidate_shader.cpp
  perlin_noise.cpp
)
target_link_libraries(colonray_render PUBLIC colonray_meshing colonray_features embree)
