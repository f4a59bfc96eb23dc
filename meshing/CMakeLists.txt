colonray_add_library(colonray_meshing SOURCES
  marching_cubes.cpp
  mesh_resolution.cpp
  mesh_export.cpp
  mesh_topology.cpp
  ply_check.cpp
  surface_mesh.cpp
  vtp_writer.cpp
)
target_link_libraries(colonray_meshing PUBLIC colonray_core OpenMeshCore OpenMeshTools)
