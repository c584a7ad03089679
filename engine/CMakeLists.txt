# The engine: one static library, its sources listed by the components' own CMakeLists (the
# index comment at the top of each names which file does what). CGAL and MeshToVolume are heavy
# to compile, so each lives in a translation unit of its own.
add_library(vdbclay STATIC)
add_library(vdbclay::vdbclay ALIAS vdbclay)
target_include_directories(vdbclay PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:include>)
# The components' private headers, included as "component/File.h".
target_include_directories(vdbclay PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
foreach(component core io tools scene layers mesh view)
  add_subdirectory(src/${component})
endforeach()
# zlib writes the PNG pictures; OpenVDB's find module requires it already.
find_package(ZLIB REQUIRED)
target_link_libraries(vdbclay PUBLIC OpenVDB::openvdb TBB::tbb TBB::tbbmalloc PRIVATE CGAL::CGAL Eigen3::Eigen ZLIB::ZLIB)
target_compile_options(vdbclay PRIVATE -Wall -Wextra)
# OpenVDB 10.0's chunk readers trust the sizes in a file (io/GridReader.cpp): every program linking
# the engine routes the engine's calls to them through its checks (VDBCLAY_CHECKED_CHUNK_READERS:
# the top-level CMakeLists.txt).
target_link_options(vdbclay INTERFACE ${VDBCLAY_CHECKED_CHUNK_READERS})

# Dense-array implementations of the three layers, written to be obviously right: the reference
# the tests check the sparse layers against, and the dense baseline of the benchmarks. Header-only
# and not installed (not part of the engine's API).
add_library(vdbclay_reference INTERFACE)
# Each layer keeps its reference in its own folder (layers/<name>/Dense*.h).
target_include_directories(vdbclay_reference INTERFACE $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/src>)
target_link_libraries(vdbclay_reference INTERFACE vdbclay)

include(GNUInstallDirs)
include(CMakePackageConfigHelpers)
install(TARGETS vdbclay EXPORT vdbclayTargets
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(DIRECTORY include/vdbclay DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(EXPORT vdbclayTargets NAMESPACE vdbclay:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/vdbclay)
configure_package_config_file(${PROJECT_SOURCE_DIR}/cmake/vdbclayConfig.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/vdbclayConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/vdbclay)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/vdbclayConfigVersion.cmake
  VERSION ${PROJECT_VERSION} COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/vdbclayConfig.cmake ${CMAKE_CURRENT_BINARY_DIR}/vdbclayConfigVersion.cmake
  DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/vdbclay)
