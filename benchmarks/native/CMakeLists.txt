# benchmarks._native: what the benchmark suite needs beyond vdbclay's public API -- the dense
# baseline (the layers' dense references), tile-aware measures, and the surface distance (CGAL).
# Added by python/CMakeLists.txt when VDBCLAY_BUILD_BENCHMARKS is ON. Not in the wheel: it is
# installed beside the benchmarks package of a source tree by
#   cmake --install <build dir> --component benchmarks --prefix <source tree>
pybind11_add_module(_native MODULE module.cpp dense_scene.cpp surface_distance.cpp)
# It shares vdbclay._core's conversions and its Python types (Clay, Mesh) through pybind11's
# registry, so it is compiled from the same binding headers.
target_include_directories(_native PRIVATE ${PROJECT_SOURCE_DIR}/python/src)
target_link_libraries(_native PRIVATE vdbclay vdbclay_reference CGAL::CGAL)
target_link_options(_native PRIVATE "-Wl,--version-script=${CMAKE_CURRENT_SOURCE_DIR}/exports.map")
set_property(TARGET _native APPEND PROPERTY LINK_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/exports.map")
install(TARGETS _native LIBRARY DESTINATION benchmarks COMPONENT benchmarks EXCLUDE_FROM_ALL)
