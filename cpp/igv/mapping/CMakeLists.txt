igv_add_module(mapping
  SOURCES grid2d.cpp pinhole.cpp visible_wedge.cpp explored_mask.cpp vlm_score_map.cpp info_gain_map.cpp occupancy_map.cpp octree_insertion.cpp band_projection.cpp projection_masks.cpp navigable_map.cpp geodesic.cpp
  LIBS Eigen3::Eigen ${OCTOMAP_LIBRARIES})
target_include_directories(igv_mapping SYSTEM PUBLIC ${OCTOMAP_INCLUDE_DIRS})
