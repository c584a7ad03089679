# The C++ tests sit at the paths of the components they test (core/, layers/<name>/, ...); a
# component's new test file is picked up without a change here.
find_package(GTest REQUIRED)
file(GLOB_RECURSE VDBCLAY_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*/test_*.cpp)
add_executable(vdbclay_tests ${VDBCLAY_TEST_SOURCES})
target_link_libraries(vdbclay_tests PRIVATE vdbclay vdbclay_reference GTest::gtest GTest::gtest_main)
target_include_directories(vdbclay_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
include(GoogleTest)
gtest_discover_tests(vdbclay_tests DISCOVERY_TIMEOUT 60)
