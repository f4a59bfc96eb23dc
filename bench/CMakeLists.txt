add_custom_target(colonray_bench)

# render: primary-ray throughput (bare Embree vs render_frame) and BVH build (render task)
add_executable(bench_render bench_render.cpp)
target_link_libraries(bench_render PRIVATE colonray_render benchmark::benchmark colonray_build_flags)
add_dependencies(colonray_bench bench_render)

# meshing: marching cubes and the OpenMesh build; flying_edges_vtk.py compares with VTK (marching cubes task)
add_executable(bench_marching_cubes bench_marching_cubes.cpp)
target_link_libraries(bench_marching_cubes PRIVATE colonray_meshing benchmark::benchmark TBB::tbb colonray_build_flags)
target_include_directories(bench_marching_cubes PRIVATE ${PROJECT_SOURCE_DIR})
add_dependencies(colonray_bench bench_marching_cubes)

# io: read/write throughput of every volume format and DICOM series (io task)
add_executable(bench_volume_io bench_volume_io.cpp)
target_link_libraries(bench_volume_io PRIVATE colonray_io benchmark::benchmark colonray_build_flags)
target_include_directories(bench_volume_io PRIVATE ${PROJECT_SOURCE_DIR})
add_dependencies(colonray_bench bench_volume_io)

# phantom: generation time of the default and full phantoms (phantom task)
add_executable(bench_phantom bench_phantom.cpp)
target_link_libraries(bench_phantom PRIVATE colonray_phantom benchmark::benchmark colonray_build_flags)
add_dependencies(colonray_bench bench_phantom)

# render: implicit path rays/s per root-finding mode against the mesh path (implicit task)
add_executable(bench_implicit bench_implicit.cpp)
target_link_libraries(bench_implicit PRIVATE colonray_render benchmark::benchmark TBB::tbb colonray_build_flags)
add_dependencies(colonray_bench bench_implicit)

# features: volumetric and mesh shape index / curvedness, vertices per second (curvature task, issue 7)
add_executable(bench_curvature bench_curvature.cpp)
target_link_libraries(bench_curvature PRIVATE colonray_features benchmark::benchmark TBB::tbb colonray_build_flags)
add_dependencies(colonray_bench bench_curvature)

# navigation: centerline extraction on the default and full phantoms (navigation task, issue 5)
add_executable(bench_centerline bench_centerline.cpp)
target_link_libraries(bench_centerline PRIVATE colonray_features colonray_phantom benchmark::benchmark colonray_build_flags)
add_dependencies(colonray_bench bench_centerline)

# lesions: masks, masked filter, dilation, contrast clusters, re-extraction and candidates on
# the full phantom with peak RSS; --table prints the evaluation table (lesion task, issue 8)
add_executable(bench_lesions bench_lesions.cpp)
target_link_libraries(bench_lesions PRIVATE colonray_features colonray_phantom benchmark::benchmark colonray_build_flags)
add_dependencies(colonray_bench bench_lesions)

# behind the wall: transparency step-size sweep, error against time on the default phantom (wall task, issue 9)
add_executable(bench_behind_wall bench_behind_wall.cpp)
target_link_libraries(bench_behind_wall PRIVATE colonray_pipeline colonray_build_flags)
target_include_directories(bench_behind_wall PRIVATE ${PROJECT_SOURCE_DIR})
target_compile_definitions(bench_behind_wall PRIVATE COLONRAY_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_dependencies(colonray_bench bench_behind_wall)
