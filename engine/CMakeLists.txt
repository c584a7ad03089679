# The engine: one static library, one source per feature. CGAL and MeshToVolume are heavy to
# compile, so each lives in a translation unit of its own.
add_library(vdbclay STATIC
  src/Shapes.cpp
  src/MeshShape.cpp
  src/EditHistory.cpp
  src/ChangeLog.cpp
  src/Clay.cpp
  src/ClayIO.cpp
  src/Meshing.cpp
  src/IncrementalMesher.cpp
  src/MeshMeasures.cpp
  src/MeshExport.cpp
  src/AtomicFile.cpp
  src/Tool.cpp
  src/Topology.cpp
  src/LargeScaleDisplacement.cpp
  src/MassConservation.cpp
  src/RoomRoutes.cpp
  src/WindowRelaxation.cpp
  src/SurfaceTension.cpp
  src/Layers.cpp
  src/Scene.cpp
  src/ToolRoom.cpp
  src/HeightfieldView.cpp
  src/RenderPolicy.cpp
  src/Render.cpp
)
add_library(vdbclay::vdbclay ALIAS vdbclay)
target_include_directories(vdbclay PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:include>)
# zlib writes the PNG pictures; OpenVDB's find module requires it already.
find_package(ZLIB REQUIRED)
target_link_libraries(vdbclay PUBLIC OpenVDB::openvdb TBB::tbb PRIVATE CGAL::CGAL Eigen3::Eigen ZLIB::ZLIB)
target_compile_options(vdbclay PRIVATE -Wall -Wextra)

# Dense-array implementations of the three layers, written to be obviously right: the reference
# the tests check the sparse layers against, and the dense baseline of the benchmarks. Header-only
# and not installed (not part of the engine's API).
add_library(vdbclay_reference INTERFACE)
target_include_directories(vdbclay_reference INTERFACE $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/reference/include>)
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
