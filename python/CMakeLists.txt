# The extension module vdbclay._core; the pure-Python package around it is python/vdbclay.
# src/ mirrors the engine's components: one folder per component, one unit per binding.
find_package(Python COMPONENTS Interpreter Development.Module REQUIRED)
find_package(pybind11 CONFIG REQUIRED)
pybind11_add_module(_core MODULE
  src/module.cpp
  src/core/clay.cpp src/core/mesh.cpp
  src/tools/tool.cpp
  src/scene/scene.cpp src/scene/layers.cpp
  src/mesh/mesher.cpp
  src/view/heightfield_view.cpp src/view/render.cpp src/view/render_policy.cpp)
target_include_directories(_core PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(_core PRIVATE vdbclay)
target_link_options(_core PRIVATE "-Wl,--version-script=${CMAKE_CURRENT_SOURCE_DIR}/exports.map")
set_property(TARGET _core APPEND PROPERTY LINK_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/exports.map")
install(TARGETS _core LIBRARY DESTINATION vdbclay COMPONENT python)

# The benchmarks' native helpers (benchmarks._native) are no part of the library or its wheel:
# built only on request, installed only as the component "benchmarks".
option(VDBCLAY_BUILD_BENCHMARKS "Build the benchmark suite's native module benchmarks._native" OFF)
if(VDBCLAY_BUILD_BENCHMARKS)
  add_subdirectory(${PROJECT_SOURCE_DIR}/benchmarks/native ${CMAKE_BINARY_DIR}/benchmarks/native)
endif()
