cmake_minimum_required(VERSION 3.22)
# C is enabled because PCL's CMake config pulls VTK, whose MPI::MPI_C target needs it.
project(igv VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
# Static module libraries are linked into the Python extension (a shared object).
set(CMAKE_POSITION_INDEPENDENT_CODE ON)

if(DEFINED SKBUILD)
  set(_igv_python_default ON)
else()
  set(_igv_python_default OFF)
endif()
option(IGV_BUILD_PYTHON "Build the igv._core Python extension (pybind11)" ${_igv_python_default})
include(CTest) # provides BUILD_TESTING (default ON)

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(octomap REQUIRED)
find_package(ompl REQUIRED) # Debian 1.5.2: no imported target, variables only
find_package(PCL 1.13 REQUIRED COMPONENTS common search kdtree filters segmentation)

include(cmake/IgvWarnings.cmake)

add_subdirectory(cpp/igv/mapping)
add_subdirectory(cpp/igv/planning)
add_subdirectory(cpp/igv/sim)
add_subdirectory(cpp/igv/scene_graph)

if(IGV_BUILD_PYTHON)
  add_subdirectory(bindings)
endif()

if(BUILD_TESTING)
  find_package(GTest REQUIRED)
  add_subdirectory(tests/cpp)
endif()

if(NOT DEFINED SKBUILD)
  # colcon / plain CMake install: libraries and headers for downstream C++ users.
  install(DIRECTORY cpp/igv DESTINATION include FILES_MATCHING PATTERN "*.hpp" PATTERN "*_internal.hpp" EXCLUDE)
  install(FILES package.xml DESTINATION share/${PROJECT_NAME})
endif()
