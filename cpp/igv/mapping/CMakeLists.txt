igv_add_module(mapping
  SOURCES grid2d.cpp pinhole.cpp
  LIBS Eigen3::Eigen ${OCTOMAP_LIBRARIES})
target_include_directories(igv_mapping SYSTEM PUBLIC ${OCTOMAP_INCLUDE_DIRS})
