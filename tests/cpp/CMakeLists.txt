include(GoogleTest)
# igv_add_test(<unit> LIBS ...): tests/cpp/utest_<unit>.cpp -> ctest entries.
function(igv_add_test unit)
  cmake_parse_arguments(ARG "" "" "LIBS" ${ARGN})
  add_executable(utest_${unit} utest_${unit}.cpp)
  target_link_libraries(utest_${unit} PRIVATE ${ARG_LIBS} GTest::gtest_main)
  igv_set_warnings(utest_${unit})
  gtest_discover_tests(utest_${unit} DISCOVERY_TIMEOUT 60)
endfunction()

igv_add_test(grid2d LIBS igv::mapping)
igv_add_test(pinhole LIBS igv::mapping)
