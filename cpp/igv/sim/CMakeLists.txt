igv_add_module(sim
  SOURCES box_world.cpp box_camera.cpp frame_stats.cpp frame_rgb.cpp
  LIBS igv::mapping Eigen3::Eigen)
