# One test executable per unit under test, one ctest entry per executable (start-up
# of executables that link OpenImageIO dominates per-case entries; see shared/LIBS.md).
#
# colonray_add_test(<name> SOURCES <files...> LIBS <targets...>)
function(colonray_add_test name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} GTest::gtest_main GTest::gmock colonray_build_flags)
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR})
  # Where the sources (scenes/, bench data) and the colonray executable are.
  target_compile_definitions(${name} PRIVATE COLONRAY_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    COLONRAY_BINARY="$<TARGET_FILE:colonray>")
  add_test(NAME ${name} COMMAND ${name} --gtest_brief=1)
  # Caches (the phantom, converged references) go to the build tree, never to the user's.
  set_tests_properties(${name} PROPERTIES TIMEOUT 900
    ENVIRONMENT "XDG_CACHE_HOME=${CMAKE_BINARY_DIR}/test-cache")
endfunction()

colonray_add_test(test_volume SOURCES test_volume.cpp LIBS colonray_core)
colonray_add_test(test_gaussian_smooth SOURCES test_gaussian_smooth.cpp LIBS colonray_features)

# meshing: marching cubes, mesh invariants and PLY export
colonray_add_test(test_marching_cubes SOURCES test_marching_cubes.cpp LIBS colonray_meshing)
colonray_add_test(test_mesh_topology SOURCES test_mesh_topology.cpp LIBS colonray_meshing)
colonray_add_test(test_mesh_export SOURCES test_mesh_export.cpp LIBS colonray_meshing)
colonray_add_test(test_ply_check SOURCES test_ply_check.cpp LIBS colonray_meshing)

# --- lead: io, scene, pipeline, cli ---
colonray_add_test(test_volume_io SOURCES test_volume_io.cpp LIBS colonray_io)
find_package(ZLIB REQUIRED)
colonray_add_test(test_image_io SOURCES test_image_io.cpp LIBS colonray_io colonray_render ZLIB::ZLIB)
colonray_add_test(test_scene SOURCES test_scene.cpp LIBS colonray_scene)
colonray_add_test(test_pipeline SOURCES test_pipeline.cpp LIBS colonray_pipeline)
colonray_add_test(test_cli SOURCES test_cli.cpp LIBS colonray_io nlohmann_json::nlohmann_json)
colonray_add_test(test_image_metrics SOURCES test_image_metrics.cpp LIBS colonray_render)
add_dependencies(test_cli colonray)

# io: medical volume formats through ITK and DICOM series through GDCM
colonray_add_test(test_volume_formats SOURCES test_volume_formats.cpp LIBS colonray_io colonray_meshing)
colonray_add_test(test_dicom_series SOURCES test_dicom_series.cpp LIBS colonray_io colonray_meshing)

# render: Embree mesh path, pinhole camera, integrator, Phong / ViewForum
colonray_add_test(test_camera SOURCES test_camera.cpp LIBS colonray_render)
colonray_add_test(test_mesh_tracer SOURCES test_mesh_tracer.cpp LIBS colonray_render)
colonray_add_test(test_integrator SOURCES test_integrator.cpp LIBS colonray_render)
colonray_add_test(test_phong_shader SOURCES test_phong_shader.cpp LIBS colonray_render)

# phantom: the built-in colon phantom with ground truth
colonray_add_test(test_phantom SOURCES test_phantom.cpp LIBS colonray_phantom)
colonray_add_test(test_phantom_cache SOURCES test_phantom_cache.cpp LIBS colonray_phantom)
colonray_add_test(test_stage_cache SOURCES test_stage_cache.cpp LIBS colonray_pipeline)
colonray_add_test(test_table_reader SOURCES test_table_reader.cpp LIBS colonray_scene tomlplusplus::tomlplusplus)
colonray_add_test(test_plot SOURCES test_plot.cpp LIBS colonray_io)

# render: implicit iso-surface caster, root finding, numerical stability of both paths
colonray_add_test(test_cubic_roots SOURCES test_cubic_roots.cpp LIBS colonray_render)
colonray_add_test(test_implicit_tracer SOURCES test_implicit_tracer.cpp LIBS colonray_render)
colonray_add_test(test_stability SOURCES test_stability.cpp LIBS colonray_render)

# curvature: volumetric and mesh shape index / curvedness, colour maps, curvature shader,
# annotated mesh export
colonray_add_test(test_shape_index SOURCES test_shape_index.cpp LIBS colonray_features)
colonray_add_test(test_mesh_curvature SOURCES test_mesh_curvature.cpp LIBS colonray_features)
colonray_add_test(test_mesh_attributes_export SOURCES test_mesh_attributes_export.cpp
  LIBS colonray_meshing nlohmann_json::nlohmann_json)
colonray_add_test(test_colormap SOURCES test_colormap.cpp LIBS colonray_render)
colonray_add_test(test_curvature_shader SOURCES test_curvature_shader.cpp LIBS colonray_render)

# navigation: lumen mask, centerline, camera path, unfolded cube, flattened wall
colonray_add_test(test_lumen_mask SOURCES test_lumen_mask.cpp LIBS colonray_features)
colonray_add_test(test_centerline SOURCES test_centerline.cpp LIBS colonray_io colonray_phantom)
colonray_add_test(test_camera_path SOURCES test_camera_path.cpp LIBS colonray_render)
colonray_add_test(test_unfolded_cube SOURCES test_unfolded_cube.cpp LIBS colonray_render)
colonray_add_test(test_flattened_wall SOURCES test_flattened_wall.cpp LIBS colonray_render colonray_phantom)

# lesions: wall masks, masked filter, flat-lesion dilation, contrast clusters, candidates and
# evaluation
colonray_add_test(test_wall_masks SOURCES test_wall_masks.cpp LIBS colonray_features)
colonray_add_test(test_masked_filter SOURCES test_masked_filter.cpp LIBS colonray_features)
colonray_add_test(test_dilation SOURCES test_dilation.cpp LIBS colonray_features)
colonray_add_test(test_contrast_clusters SOURCES test_contrast_clusters.cpp LIBS colonray_features)
colonray_add_test(test_candidates SOURCES test_candidates.cpp LIBS colonray_io colonray_phantom)
colonray_add_test(test_lesion_cli SOURCES test_lesion_cli.cpp LIBS colonray_features colonray_io)
add_dependencies(test_lesion_cli colonray)
colonray_add_test(test_lesion_scene SOURCES test_lesion_scene.cpp LIBS colonray_scene colonray_render)

# compare: mesh resolution knobs, colonray compare and sweeps
colonray_add_test(test_mesh_resolution SOURCES test_mesh_resolution.cpp LIBS colonray_meshing)
colonray_add_test(test_compare SOURCES test_compare.cpp LIBS colonray_pipeline)

# lighting models, hard shadows, ambient occlusion on both paths
colonray_add_test(test_ambient_occlusion SOURCES test_ambient_occlusion.cpp LIBS colonray_render)
colonray_add_test(test_lights SOURCES test_lights.cpp LIBS colonray_render)
colonray_add_test(test_lighting_stage SOURCES test_lighting_stage.cpp LIBS colonray_pipeline)
# anisotropic diffusion pre-filter (thesis §2.2.2)
colonray_add_test(test_anisotropic_diffusion SOURCES test_anisotropic_diffusion.cpp LIBS colonray_pipeline)

# behind the wall: threshold projection, transparency, wall-parallel filters, wall thickness,
# magic lens, candidate visualization, Perlin noise
colonray_add_test(test_perlin_noise SOURCES test_perlin_noise.cpp LIBS colonray_render)
colonray_add_test(test_behind_wall SOURCES test_behind_wall.cpp LIBS colonray_pipeline)
add_dependencies(test_behind_wall colonray)

# Tests against the outside world: volume geometry of files made by hand or by pydicom.
colonray_add_test(test_volume_geometry_external SOURCES test_volume_geometry_external.cpp LIBS colonray_io)
# The command line's failure contract: exact exit codes, messages, nothing written.
colonray_add_test(test_cli_contract SOURCES test_cli_contract.cpp LIBS colonray_core)
add_dependencies(test_cli_contract colonray)
colonray_add_test(test_atomic_file SOURCES test_atomic_file.cpp LIBS colonray_core)
# Results do not depend on --threads, through the command line.
colonray_add_test(test_cli_threads SOURCES test_cli_threads.cpp LIBS colonray_io)
add_dependencies(test_cli_threads colonray)
# real-world input: third-party DICOM/NIfTI files, exported folders, NIfTI-2, header
# transforms; replay of the fuzzers' regression inputs (tests/fuzz/)
colonray_add_test(test_real_world_input SOURCES test_real_world_input.cpp LIBS colonray_io)
add_dependencies(test_real_world_input colonray)
colonray_add_test(test_fuzz_regressions SOURCES test_fuzz_regressions.cpp fuzz/fuzz_input.cpp
  fuzz/volume_targets.cpp fuzz/scene_target.cpp fuzz/candidates_target.cpp fuzz/truth_target.cpp
  fuzz/centerline_target.cpp fuzz/mesh_image_targets.cpp LIBS colonray_io colonray_scene colonray_features
  colonray_meshing)
# experiments: converged references, grids, Pareto, the reference cache
colonray_add_test(test_experiment SOURCES test_experiment.cpp LIBS colonray_pipeline)

# Layering: src/io includes no render/ header, an executable of io alone loads no Embree, and
# no header of features/ includes nlohmann (docs/architecture.md, "Modules and dependencies").
add_test(NAME layering_io_below_render COMMAND sh -c
  "! grep -rn '#include \"render/' '${PROJECT_SOURCE_DIR}/src/io' && ! ldd '$<TARGET_FILE:test_volume_io>' | grep -i embree && ! grep -ln nlohmann '${PROJECT_SOURCE_DIR}'/features/*.h")

# python: the colonray module against the command line (tests/python, docs/python.md).
# One ctest entry for the whole pytest run; not registered under COLONRAY_SANITIZE, where
# the module is not built (docs/python.md says why).
if(COLONRAY_BUILD_PYTHON)
  add_test(NAME test_python
    COMMAND ${Python3_EXECUTABLE} -m pytest -q -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}/python)
  set_tests_properties(test_python PROPERTIES TIMEOUT 900
    ENVIRONMENT "PYTHONPATH=${PROJECT_BINARY_DIR}/python;COLONRAY_BINARY=$<TARGET_FILE:colonray>;PYTHONDONTWRITEBYTECODE=1;XDG_CACHE_HOME=${CMAKE_BINARY_DIR}/test-cache")
endif()
# viewer: `colonray view` without a browser; the browser test is below
colonray_add_test(test_viewer SOURCES test_viewer.cpp LIBS colonray_viewer colonray_io)
# The page in a real browser: Debian's chromium headless over the DevTools protocol,
# with Debian's python3 (python3-websocket, python3-skimage), not a pyenv one.
find_program(COLONRAY_SYSTEM_PYTHON python3 PATHS /usr/bin NO_DEFAULT_PATH REQUIRED)
add_test(NAME browser_viewer
  COMMAND ${COLONRAY_SYSTEM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/browser/viewer_test.py
    --colonray $<TARGET_FILE:colonray> --work ${CMAKE_CURRENT_BINARY_DIR}/browser_viewer)
set_tests_properties(browser_viewer PROPERTIES TIMEOUT 900
  ENVIRONMENT "PYTHONDONTWRITEBYTECODE=1;XDG_CACHE_HOME=${CMAKE_BINARY_DIR}/test-cache")
# studies: manifest, task ids, the one-task runner, the merge, through the command line; and a
# study through a real single-node Slurm cluster (munged, slurmctld, slurmd; needs root)
colonray_add_test(test_study SOURCES study/test_study.cpp LIBS colonray_study)
add_dependencies(test_study colonray)
add_test(NAME study_slurm COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/study/slurm_study_test.sh
  $<TARGET_FILE:colonray> ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/study_slurm_state)
set_tests_properties(study_slurm PROPERTIES TIMEOUT 900 SKIP_RETURN_CODE 77
  ENVIRONMENT "XDG_CACHE_HOME=${CMAKE_BINARY_DIR}/test-cache")
