find_package(GTest REQUIRED)
add_executable(vdbclay_tests
  test_clay.cpp
  test_sculpt.cpp
  test_history.cpp
  test_mesh.cpp
  test_io.cpp
  test_bad_input.cpp
  test_tool.cpp
  test_mass_conservation.cpp
  test_surface_tension.cpp
  test_large_scale.cpp
  test_scene.cpp
  test_locality.cpp
  test_change_log.cpp
  test_hard_cases.cpp
  test_incremental_mesher.cpp
  test_heightfield.cpp
  test_render.cpp
)
target_link_libraries(vdbclay_tests PRIVATE vdbclay vdbclay_reference GTest::gtest GTest::gtest_main)
target_include_directories(vdbclay_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
include(GoogleTest)
gtest_discover_tests(vdbclay_tests DISCOVERY_TIMEOUT 60)
