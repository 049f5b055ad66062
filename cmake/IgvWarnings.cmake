# One place for compiler warnings; applied PRIVATE so downstream users are not affected.
function(igv_set_warnings target)
  if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
    target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic -Wno-unused-parameter)
  endif()
endfunction()

# A static library for one cpp/igv/<module>: igv_add_module(NAME sources... LIBS libs...)
function(igv_add_module name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS" ${ARGN})
  add_library(igv_${name} STATIC ${ARG_SOURCES})
  add_library(igv::${name} ALIAS igv_${name})
  target_include_directories(igv_${name} PUBLIC
    $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/cpp>
    $<INSTALL_INTERFACE:include>)
  target_link_libraries(igv_${name} PUBLIC ${ARG_LIBS})
  igv_set_warnings(igv_${name})
  if(NOT DEFINED SKBUILD)
    install(TARGETS igv_${name} ARCHIVE DESTINATION lib)
  endif()
endfunction()
