# IGV-RRT planner (paper Sec. II-C). OMPL 1.5.2 on Debian exports variables only (no imported target).
igv_add_module(planning
  SOURCES planner_config.cpp steering.cpp edge_checker.cpp spatial_hash.cpp rrt_tree.cpp sampler.cpp utility.cpp
          global_graph.cpp escape.cpp planner.cpp
  LIBS igv::mapping ${OMPL_LIBRARIES})
target_include_directories(igv_planning SYSTEM PUBLIC ${OMPL_INCLUDE_DIRS})
