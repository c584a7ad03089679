# The C++ tests sit at the paths of the components they test (core/, layers/<name>/, ...); a
# component's new test file is picked up without a change here.
find_package(GTest REQUIRED)
file(GLOB_RECURSE VDBCLAY_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*/test_*.cpp)
add_executable(vdbclay_tests ${VDBCLAY_TEST_SOURCES})
target_link_libraries(vdbclay_tests PRIVATE vdbclay vdbclay_reference GTest::gtest GTest::gtest_main)
target_include_directories(vdbclay_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
include(GoogleTest)
gtest_discover_tests(vdbclay_tests DISCOVERY_TIMEOUT 60)

# Layer plug-ins that the scene tests load at run time: working, another version, no entry point.
foreach(kind 0 1 2)
  add_library(vdbclay_test_plugin_${kind} MODULE scene/plugins/sample_plugin.cpp)
  target_compile_definitions(vdbclay_test_plugin_${kind} PRIVATE PLUGIN_KIND=${kind})
  target_link_libraries(vdbclay_test_plugin_${kind} PRIVATE vdbclay)
  set_target_properties(vdbclay_test_plugin_${kind} PROPERTIES CXX_VISIBILITY_PRESET hidden)
  add_dependencies(vdbclay_tests vdbclay_test_plugin_${kind})
  target_compile_definitions(vdbclay_tests PRIVATE
    VDBCLAY_TEST_PLUGIN_${kind}="$<TARGET_FILE:vdbclay_test_plugin_${kind}>")
endforeach()

# The fuzz target's seed corpus, which the loader's tests read too (every input loads or is refused).
target_compile_definitions(vdbclay_tests PRIVATE VDBCLAY_FUZZ_CORPUS="${PROJECT_SOURCE_DIR}/tests/fuzz/corpus/load")
