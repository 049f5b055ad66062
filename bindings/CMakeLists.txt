# pybind11 from the pip package (a build requirement in pyproject.toml).
if(NOT pybind11_DIR)
  find_package(Python 3.9 REQUIRED COMPONENTS Interpreter Development.Module)
  execute_process(COMMAND "${Python_EXECUTABLE}" -m pybind11 --cmakedir
                  OUTPUT_VARIABLE pybind11_DIR OUTPUT_STRIP_TRAILING_WHITESPACE)
endif()
find_package(pybind11 CONFIG REQUIRED)

# One init_<module>.cpp per C++ module; module.cpp calls them all.
pybind11_add_module(_core
  module.cpp
  init_mapping.cpp
  init_geodesic.cpp
  init_sim.cpp
  init_scene_graph.cpp
  init_planning.cpp)
target_link_libraries(_core PRIVATE igv::mapping igv::sim igv::scene_graph igv::planning)
target_compile_definitions(_core PRIVATE IGV_VERSION="${PROJECT_VERSION}")
install(TARGETS _core LIBRARY DESTINATION igv)

# Which commit this package was built from, for the benchmark's provenance (cmake/IgvBuildInfo.cmake).
set(_igv_build_info "${CMAKE_CURRENT_BINARY_DIR}/build_info.json")
add_custom_target(igv_build_info ALL
  COMMAND "${CMAKE_COMMAND}" -DSRC=${PROJECT_SOURCE_DIR} -DOUT=${_igv_build_info}
          -P "${PROJECT_SOURCE_DIR}/cmake/IgvBuildInfo.cmake"
  BYPRODUCTS "${_igv_build_info}"
  COMMENT "Recording the git commit of the build")
install(FILES "${_igv_build_info}" DESTINATION igv)
