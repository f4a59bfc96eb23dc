colonray_add_library(colonray_render SOURCES
  camera.cpp
  ray_reach.cpp
  embree_device.cpp
  film.cpp
  image_metrics.cpp
  integrator.cpp
  lights.cpp
  mesh_tracer.cpp
  phong_shader.cpp
  # implicit iso-surface caster
  cubic_roots.cpp
  implicit_tracer.cpp
  minmax_bricks.cpp
  # navigation: camera path, unfolded cube, flattened wall
  camera_path.cpp
  flattened_wall_camera.cpp
  unfolded_cube_camera.cpp
  # curvature colour maps and shader
  curvature_shader.cpp
  # lesion colouring: dilation and contrast
  lesion_shader.cpp
  # lighting models, shadows, ambient occlusion
  ambient_occlusion.cpp
  ao_bake.cpp
  polyline_nearest.cpp
  # behind the wall and candidate visualization
  behind_wall_probes.cpp
  depth_shaders.cpp
  lit_wall_shader.cpp
  magic_lens.cpp
  transfer_function.cpp
  transparency_shader.cpp
  candidate_shader.cpp
  perlin_noise.cpp
)
target_link_libraries(colonray_render PUBLIC colonray_meshing colonray_features embree)
