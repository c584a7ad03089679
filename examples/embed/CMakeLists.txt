# A C++ program embedding vdbclay through its installed CMake package:
#   cmake -S examples/embed -B build/embed -DCMAKE_PREFIX_PATH=<vdbclay install prefix>
cmake_minimum_required(VERSION 3.20)
project(vdbclay_embed LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
find_package(vdbclay REQUIRED)
add_executable(embed main.cpp)
target_link_libraries(embed PRIVATE vdbclay::vdbclay)
