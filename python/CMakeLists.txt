# The extension module vdbclay._core; the pure-Python package around it is python/vdbclay.
find_package(Python COMPONENTS Interpreter Development.Module REQUIRED)
find_package(pybind11 CONFIG REQUIRED)
pybind11_add_module(_core MODULE src/bindings.cpp src/scene.cpp src/mesher.cpp src/view.cpp src/reference.cpp
  src/surface_distance.cpp)
# vdbclay_reference: the dense layers of the benchmarks' baseline; CGAL: their surface distance.
target_link_libraries(_core PRIVATE vdbclay vdbclay_reference CGAL::CGAL)
target_link_options(_core PRIVATE "-Wl,--version-script=${CMAKE_CURRENT_SOURCE_DIR}/exports.map")
set_property(TARGET _core APPEND PROPERTY LINK_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/exports.map")
install(TARGETS _core LIBRARY DESTINATION vdbclay)
