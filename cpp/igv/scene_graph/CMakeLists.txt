igv_add_module(scene_graph
  SOURCES clustering.cpp instance_merger.cpp
  LIBS ${PCL_LIBRARIES} Eigen3::Eigen)
# PCL 1.13 exports variables, not imported targets, for its include dirs and definitions.
target_include_directories(igv_scene_graph SYSTEM PUBLIC ${PCL_INCLUDE_DIRS})
target_compile_definitions(igv_scene_graph PUBLIC ${PCL_DEFINITIONS})
