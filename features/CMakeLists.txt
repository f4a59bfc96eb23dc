# mesh_curvature.cpp is the only translation unit with CGAL (jet fitting): it is built as
# an object library of its own so that CGAL's usage requirements (-frounding-math, GMP,
# MPFR, Boost) reach that one file and nothing else (shared/LIBS.md).
include(CGAL_Eigen3_support)
add_library(colonray_features_jet_fitting OBJECT mesh_curvature.cpp)
target_link_libraries(colonray_features_jet_fitting PRIVATE
  colonray_build_flags colonray_meshing CGAL::CGAL CGAL::Eigen3_support TBB::tbb)
target_include_directories(colonray_features_jet_fitting PRIVATE ${PROJECT_SOURCE_DIR})

colonray_add_library(colonray_features SOURCES
  gaussian_smooth.cpp
  shape_index.cpp
  # navigation: lumen mask, distance transform, centerline
  centerline.cpp
  lumen_graph.cpp
  distance_transform.cpp
  lumen_mask.cpp
  # lesions: wall masks, masked filter, dilation, contrast clusters, candidates, evaluation
  candidates.cpp
  connected_components.cpp
  contrast_clusters.cpp
  dilation.cpp
  evaluation.cpp
  masked_filter.cpp
  wall_masks.cpp
  $<TARGET_OBJECTS:colonray_features_jet_fitting>
)
target_link_libraries(colonray_features PUBLIC colonray_core colonray_meshing)
