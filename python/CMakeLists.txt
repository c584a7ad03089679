# The extension module vdbclay._core; the pure-Python package around it is python/vdbclay.
# src/ mirrors the engine's components: one folder per component, one unit per binding.
find_package(Python COMPONENTS Interpreter Development.Module REQUIRED)
find_package(pybind11 CONFIG REQUIRED)
pybind11_add_module(_core MODULE
  src/module.cpp src/ArgumentErrors.cpp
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

# Type stubs vdbclay/_core.pyi (shipped with py.typed), generated from the built module by
# pybind11-stubgen, a build requirement: the package and the module are staged in the build
# tree and imported from there. The package reads them at import for its signatures (_signatures.py).
execute_process(COMMAND ${Python_EXECUTABLE} -c "import pybind11_stubgen"
                RESULT_VARIABLE VDBCLAY_NO_STUBGEN OUTPUT_QUIET ERROR_QUIET)
if(VDBCLAY_NO_STUBGEN EQUAL 0)
  set(stage ${CMAKE_CURRENT_BINARY_DIR}/stubgen)
  set(stub ${stage}/stubs/vdbclay/_core.pyi)
  # A command of its own (not a POST_BUILD step of _core), so that a change of stub_types.py alone
  # regenerates the stub too.
  add_custom_command(OUTPUT ${stub}
    COMMAND ${CMAKE_COMMAND} -E rm -rf ${stage}
    COMMAND ${CMAKE_COMMAND} -E copy_directory ${CMAKE_CURRENT_SOURCE_DIR}/vdbclay ${stage}/package/vdbclay
    COMMAND ${CMAKE_COMMAND} -E copy $<TARGET_FILE:_core> ${stage}/package/vdbclay/
    COMMAND ${CMAKE_COMMAND} -E env PYTHONPATH=${stage}/package PYTHONDONTWRITEBYTECODE=1
            ${Python_EXECUTABLE} -m pybind11_stubgen vdbclay._core --exit-code -o ${stage}/stubs
    # The array, point and path parameters the bindings take as py::handle, typed with numpy.typing.
    COMMAND ${Python_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/stub_types.py ${stub}
    DEPENDS _core ${CMAKE_CURRENT_SOURCE_DIR}/stub_types.py
    COMMENT "Generating the type stubs vdbclay/_core.pyi"
    VERBATIM)
  add_custom_target(_core_stubs ALL DEPENDS ${stub})
  install(FILES ${stub} DESTINATION vdbclay COMPONENT python)
else()
  message(WARNING "pybind11-stubgen is not installed: the package gets no type stubs (pip install pybind11-stubgen)")
endif()

# The benchmarks' native helpers (benchmarks._native) are no part of the library or its wheel:
# built only on request, installed only as the component "benchmarks".
option(VDBCLAY_BUILD_BENCHMARKS "Build the benchmark suite's native module benchmarks._native" OFF)
if(VDBCLAY_BUILD_BENCHMARKS)
  add_subdirectory(${PROJECT_SOURCE_DIR}/benchmarks/native ${CMAKE_BINARY_DIR}/benchmarks/native)
endif()
