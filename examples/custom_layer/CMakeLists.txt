# A custom layer built against the installed engine, used both ways:
#   cmake -S examples/custom_layer -B build/custom_layer -DCMAKE_PREFIX_PATH=<vdbclay install prefix>
#   build/custom_layer/custom_layer build/custom_layer/libdrop_dust_layer.so
cmake_minimum_required(VERSION 3.20)
project(vdbclay_custom_layer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
find_package(vdbclay REQUIRED)

# Compiled into a program, which adds it with Scene::addLayer and loads the plug-in below.
add_executable(custom_layer main.cpp)
target_link_libraries(custom_layer PRIVATE vdbclay::vdbclay)

# The same layer as a shared library, loaded at run time (Scene::loadLayer, scene.layers.load).
add_library(drop_dust_layer MODULE plugin.cpp)
set_target_properties(drop_dust_layer PROPERTIES PREFIX "lib" CXX_VISIBILITY_PRESET hidden)
target_link_libraries(drop_dust_layer PRIVATE vdbclay::vdbclay)
