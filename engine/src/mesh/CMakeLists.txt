# mesh: surfaces out of the clay.
#   Meshing.cpp            Clay::mesh through OpenVDB volume-to-mesh
#   IncrementalMesher.cpp  re-meshes only the 32^3 chunks that changed (IncrementalMesher.h)
#   MeshMeasures.cpp       volume, area, closedness (CGAL; heavy, on its own)
#   MeshExport.cpp         OBJ, PLY, STL and GLB files
#   SurfaceDistance.cpp    distance from one surface to another (CGAL's AABB tree; on its own)
target_sources(vdbclay PRIVATE Meshing.cpp IncrementalMesher.cpp MeshMeasures.cpp MeshExport.cpp SurfaceDistance.cpp)
