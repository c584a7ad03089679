cmake_minimum_required(VERSION 3.20)
project(vdbclay VERSION 0.1.0 LANGUAGES CXX)

# Release by default: CGAL warns without a build type and the engine is useless unoptimised.
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(VDBCLAY_BUILD_TESTS "Build the C++ test suite (GoogleTest)" ON)
option(VDBCLAY_BUILD_PYTHON "Build the pybind11 module vdbclay._core" OFF)
option(VDBCLAY_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(VDBCLAY_FUZZ "Build the libFuzzer targets (clang), the engine instrumented, with ASan and UBSan" OFF)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
# The static core is linked into the Python extension module.
set(CMAKE_POSITION_INDEPENDENT_CODE ON)

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM AND NOT CMAKE_CXX_COMPILER_LAUNCHER)
  set(CMAKE_CXX_COMPILER_LAUNCHER "${CCACHE_PROGRAM}")
endif()

if(VDBCLAY_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()
if(VDBCLAY_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "VDBCLAY_FUZZ needs clang (libFuzzer): configure with -DCMAKE_CXX_COMPILER=clang++")
  endif()
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined
    -fsanitize-ignorelist=${CMAKE_CURRENT_SOURCE_DIR}/tests/fuzz/sanitizer_ignorelist.txt)
  add_link_options(-fsanitize=address,undefined)
endif()

# OpenVDB ships a find module only (Debian puts it here).
list(APPEND CMAKE_MODULE_PATH "/usr/lib/x86_64-linux-gnu/cmake/OpenVDB" "${CMAKE_CURRENT_SOURCE_DIR}/cmake")
find_package(OpenVDB REQUIRED)
find_package(TBB REQUIRED)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
set(CGAL_DO_NOT_WARN_ABOUT_CMAKE_BUILD_TYPE TRUE)
find_package(CGAL REQUIRED)

# The linker options that route the engine's calls of OpenVDB 10.0's chunk readers through the
# engine's size checks (engine/src/io/GridReader.cpp); the engine and the fuzz build use them.
set(VDBCLAY_CHECKED_CHUNK_READERS
  "LINKER:--wrap=_ZN7openvdb5v10_02io15bloscFromStreamERSiPcm,--wrap=_ZN7openvdb5v10_02io15unzipFromStreamERSiPcm")

add_subdirectory(engine)

if(VDBCLAY_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests/cpp)
endif()

if(VDBCLAY_FUZZ)
  add_subdirectory(tests/fuzz)
endif()

if(VDBCLAY_BUILD_PYTHON)
  add_subdirectory(python)
endif()
