add_custom_target(colonray_bench)

# render: primary-ray throughput (bare Embree vs render_frame) and BVH build
add_executable(bench_render bench_render.cpp)
target_link_libraries(bench_render PRIVATE colonray_render colonray_pipeline benchmark::benchmark colonray_build_flags)
add_dependencies(colonray_bench bench_render)

# meshing: marching cubes and the OpenMesh build; flying_edges_vtk.py compares with VTK
add_executable(bench_marching_cubes bench_marching_cubes.cpp)
target_link_libraries(bench_marching_cubes PRIVATE colonray_meshing colonray_phantom benchmark::benchmark TBB::tbb colonray_build_flags)
target_include_directories(bench_marching_cubes PRIVATE ${PROJECT_SOURCE_DIR})
add_dependencies(colonray_bench bench_marching_cubes)

# io: read/write throughput of every volume format and DICOM series
add_executable(bench_volume_io bench_volume_io.cpp)
target_link_libraries(bench_volume_io PRIVATE colonray_io benchmark::benchmark colonray_build_flags)
target_include_directories(bench_volume_io PRIVATE ${PROJECT_SOURCE_DIR})
add_dependencies(colonray_bench bench_volume_io)

# phantom: generation time of the default and full phantoms
add_executable(bench_phantom bench_phantom.cpp)
target_link_libraries(bench_phantom PRIVATE colonray_phantom benchmark::benchmark colonray_build_flags)
add_dependencies(colonray_bench bench_phantom)

# render: implicit path rays/s per root-finding mode against the mesh path
add_executable(bench_implicit bench_implicit.cpp)
target_link_libraries(bench_implicit PRIVATE colonray_render benchmark::benchmark TBB::tbb colonray_build_flags)
add_dependencies(colonray_bench bench_implicit)

# features: volumetric and mesh shape index / curvedness, vertices per second
add_executable(bench_curvature bench_curvature.cpp)
target_link_libraries(bench_curvature PRIVATE colonray_features colonray_phantom benchmark::benchmark TBB::tbb colonray_build_flags)
add_dependencies(colonray_bench bench_curvature)

# navigation: centerline extraction on the default and full phantoms
add_executable(bench_centerline bench_centerline.cpp)
target_link_libraries(bench_centerline PRIVATE colonray_features colonray_phantom benchmark::benchmark colonray_build_flags)
add_dependencies(colonray_bench bench_centerline)

# lesions: masks, masked filter, dilation, contrast clusters, re-extraction and candidates on
# the full phantom with peak RSS; --table prints the evaluation table
add_executable(bench_lesions bench_lesions.cpp)
target_link_libraries(bench_lesions PRIVATE colonray_io colonray_phantom benchmark::benchmark colonray_build_flags)
add_dependencies(colonray_bench bench_lesions)

# compare: implicit exact vs mesh path on the default phantom at 1024², rays/s, speed-up and
# errors; bench/README.md "Implicit reference and compare"
add_executable(bench_compare bench_compare.cpp)
target_link_libraries(bench_compare PRIVATE colonray_pipeline colonray_build_flags)
add_dependencies(colonray_bench bench_compare)
# lighting: per-pixel AO, shadowed frames, occlusion rays/s vs bare Embree, AO variance vs ray count
add_executable(bench_lighting bench_lighting.cpp)
target_link_libraries(bench_lighting PRIVATE colonray_pipeline TBB::tbb embree colonray_build_flags)
target_include_directories(bench_lighting PRIVATE ${PROJECT_SOURCE_DIR})
add_dependencies(colonray_bench bench_lighting)
# behind the wall: transparency step-size sweep, error against time on the default phantom
add_executable(bench_behind_wall bench_behind_wall.cpp)
target_link_libraries(bench_behind_wall PRIVATE colonray_pipeline colonray_build_flags)
target_include_directories(bench_behind_wall PRIVATE ${PROJECT_SOURCE_DIR})
target_compile_definitions(bench_behind_wall PRIVATE COLONRAY_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_dependencies(colonray_bench bench_behind_wall)
# volume pre-filter: curvature noise on the phantom with and without anisotropic diffusion (thesis §2.2.2)
add_executable(bench_prefilter bench_prefilter.cpp)
target_link_libraries(bench_prefilter PRIVATE colonray_prefilter colonray_features colonray_meshing colonray_phantom TBB::tbb colonray_build_flags)
add_dependencies(colonray_bench bench_prefilter)
# flattened colon wall: area distortion of straight/bent rays without/with 2D scaling (thesis §3.3.2)
add_executable(bench_flattened bench_flattened.cpp)
target_link_libraries(bench_flattened PRIVATE colonray_pipeline colonray_build_flags)
target_compile_definitions(bench_flattened PRIVATE COLONRAY_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_dependencies(colonray_bench bench_flattened)
